"""The Hydra config tree, shipped inside the package, and the one way code outside a composed command
reads it: an option composed by Hydra (so a tier or model extending a base reads as the command sees it)."""
from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from benchmark.errors import BenchmarkError, unknown_name

#: The resolver ``paths/default.yaml`` reads its environment fallbacks with.
ENV_RESOLVER = "env_or"


def _env_or(name: str, default: str) -> str:
    """``$name``, or ``default`` when it is unset or empty: ``COPILOT_BENCH_DATA=`` means the shipped
    folder, not the working directory (Hydra's ``oc.env`` would hand back the empty string)."""
    import os

    return os.environ.get(name) or default


def _register_resolvers() -> None:
    from omegaconf import OmegaConf

    OmegaConf.register_new_resolver(ENV_RESOLVER, _env_or, replace=True)


_register_resolvers()


def conf_dir() -> Path:
    return Path(str(resources.files("benchmark.conf")))


def option_names(group: str, searchpath: tuple[str, ...] = ()) -> list[str]:
    """The options of a config group: its YAML files (shared bases live in a subfolder and are not
    options), in the shipped tree and in the user's own config folders (``searchpath``:
    ``hydra.searchpath`` entries, ``file://`` folders)."""
    folders = [conf_dir() / group, *(Path(entry[len("file://"):]) / group for entry in searchpath
                                      if entry.startswith("file://"))]
    return sorted({p.name[: -len(".yaml")] for folder in folders if folder.is_dir()
                   for p in folder.iterdir() if p.name.endswith(".yaml")})


def searchpath_of(args: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The ``hydra.searchpath=[...]`` entries of a command line (its own config folders)."""
    for arg in args:
        key, _, value = arg.partition("=")
        if key.lstrip("+") == "hydra.searchpath":
            return tuple(v.strip().strip("'\"") for v in value.strip("[]").split(",") if v.strip())
    return ()


def compose_option(group: str, name: str) -> dict[str, Any]:
    """``<group>/<name>.yaml`` as Hydra composes it into ``cfg.<group>`` (its defaults list applied),
    values unresolved.

    Inside a running command Hydra already reads this tree, so its instance composes; elsewhere
    (scripts, tests, ``ls``) a temporary one does. A ``???`` a base leaves for the option to set
    and that it does not set is an error naming the key.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import MissingMandatoryValue, OmegaConf

    if GlobalHydra.instance().is_initialized():
        cfg = compose(config_name=f"{group}/{name}")
    else:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            cfg = compose(config_name=f"{group}/{name}")
    try:
        tree = OmegaConf.to_container(cfg, resolve=False, throw_on_missing=True)
    except MissingMandatoryValue as exc:
        raise BenchmarkError(f"benchmark/conf/{group}/{name}.yaml does not set {exc.full_key} "
                             "(its base leaves it ???); set it in that file") from None
    assert isinstance(tree, dict)
    return dict(tree.get(group) or {})


def default_path(key: str) -> Path:
    """A folder's shipped default, ``paths/default.yaml``'s ``key`` (``data``, ``runs``, ``leaderboards``,
    ``pretrained``) resolved as a command resolves it, its environment fallbacks included: code that
    composes no command config (scripts, research drivers) reads the project's folders from here."""
    from omegaconf import OmegaConf

    paths = compose_option("paths", "default")
    if key not in paths:
        raise unknown_name("paths key", key, sorted(paths))
    return Path(str(OmegaConf.create(paths)[key])).expanduser()
