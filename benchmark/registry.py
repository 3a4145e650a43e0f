"""Adapter registry: shipped adapters by name (imported lazily), third-party ones through the
``copilot_bench.adapters`` entry-point group or a ``_target_`` in a model config.

Listing never imports torch-heavy modules: shipped adapters live in a name -> "module:attr"
table and entry points are only read from package metadata, so ``copilot-bench ls``
stays fast and a broken third-party package fails only when it is used.
"""
from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Mapping, Sequence
from importlib import metadata
from typing import Any

from benchmark.constants import MODALITIES
from benchmark.errors import BenchmarkError, exception_line, unknown_name
from benchmark.views import canonical_views

ENTRY_POINT_GROUP = "copilot_bench.adapters"
SIZES: tuple[str, ...] = ("tiny", "cpu", "paper")
#: ``init`` (a pretrained file) is read by the runner when it trains (benchmark.train.pretrained),
#: never here: an adapter rebuilt from a finished training's model.pt must not reload it.
CONFIG_KEYS: tuple[str, ...] = ("name", "_target_", "views", "modality", "map", "size", "options", "init")

#: Shipped adapters, imported on first use.
_BUILTIN: dict[str, str] = {
    "copilot_4d_stv_full": "baselines.copilot_4d:Copilot4DFull",
    "copilot_4d_stv_div": "baselines.copilot_4d:Copilot4DDivided",
    "copilot_3d_st": "baselines.copilot_3d:Copilot3DSpaceTime",
    "time2col": "baselines.time2col:Time2Col",
    "prior": "baselines.prior:Prior",
}
#: Name -> adapter class or factory, filled by ``register_adapter``.
_REGISTRY: dict[str, Callable[..., Any]] = {}


def _qualified(obj: object) -> str:
    return f"{getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', repr(obj))}"


def register_adapter(name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Class/factory decorator: ``factory(views=, modality=, map=, image_size=, size=, **options)``."""

    def decorate(factory: Callable[..., Any]) -> Callable[..., Any]:
        claimed = _REGISTRY.get(name)
        builtin = _BUILTIN.get(name)
        if (claimed is not None and claimed is not factory) or (builtin and builtin != _qualified(factory)):
            owner = _qualified(claimed) if claimed is not None else builtin
            raise BenchmarkError(f"adapter name {name!r} is already registered by {owner}")
        _REGISTRY[name] = factory
        return factory

    return decorate


def _entry_points() -> dict[str, list[metadata.EntryPoint]]:
    """Entry-point name -> the distinct entry points that claim it (several: a conflict)."""
    claims: dict[str, list[metadata.EntryPoint]] = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if all(other.value != ep.value for other in claims.get(ep.name, [])):
            claims.setdefault(ep.name, []).append(ep)
    return claims


def _owner(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return f"{ep.value!r}" + (f" of {dist.name} {dist.version}" if dist is not None else "")


def _check_unclaimed(name: str, claims: list[metadata.EntryPoint]) -> None:
    """A name is one adapter: refuse one that two packages, or a package and the shipped table, claim,
    rather than pick one by the order package metadata happens to be listed in."""
    owners = ([f"the shipped {_BUILTIN[name]!r}"] if name in _BUILTIN else []) + [_owner(ep) for ep in claims]
    if len(owners) > 1:
        raise BenchmarkError(f"adapter name {name!r} is claimed by {' and by '.join(owners)} "
                             f"(entry-point group {ENTRY_POINT_GROUP}); rename or uninstall all but one")


def list_adapters() -> list[str]:
    """Every adapter name usable as ``model=<name>``, without importing any adapter module."""
    return sorted(set(_BUILTIN) | set(_REGISTRY) | set(_entry_points()))


def get_adapter_factory(name: str) -> Callable[..., Any]:
    """Resolve a name: already registered, then the shipped table, then entry points."""
    claims = _entry_points().get(name, [])
    _check_unclaimed(name, claims)
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name in _BUILTIN:
        module, _, attr = _BUILTIN[name].partition(":")
        return register_adapter(name)(getattr(importlib.import_module(module), attr))
    if not claims:
        raise unknown_name("adapter", name, list_adapters())
    entry = claims[0]
    try:
        factory = entry.load()
    except Exception as exc:  # a broken third-party package: say which one
        raise BenchmarkError(f"adapter {name!r}: cannot load entry point {entry.value!r}: {exc}") from exc
    _check_callable(factory, f"adapter {name!r}: entry point {entry.value!r}")
    return _REGISTRY.get(name) or register_adapter(name)(factory)


def _check_callable(factory: object, what: str) -> None:
    if not callable(factory):
        raise BenchmarkError(f"{what} names a value of type {type(factory).__name__}, not a class or factory "
                             "(docs/adapters.md)")


def _check_choice(kind: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise BenchmarkError(f"unknown {kind} {value!r}. Valid: {', '.join(choices)}")


def _build(
    factory: Callable[..., Any],
    label: str,
    *,
    views: str | Sequence[str],
    modality: str,
    map: bool,
    image_size: int,
    size: str,
    options: Mapping[str, Any],
) -> Any:
    _check_choice("modality", modality, MODALITIES)
    _check_choice("size", size, SIZES)
    if not isinstance(map, bool):
        raise BenchmarkError(f"map must be true or false, got {map!r}")
    from torch import nn

    wanted = canonical_views(views)
    try:
        model = factory(views=wanted, modality=modality, map=map, image_size=image_size, size=size, **dict(options))
    except BenchmarkError:
        raise
    except Exception as exc:  # noqa: BLE001 - a third-party constructor may raise anything: say whose
        raise BenchmarkError(f"adapter {label!r} could not be built ({exception_line(exc)}); "
                             f"options given: {dict(options) or 'none'}") from exc
    if not isinstance(model, nn.Module):
        raise BenchmarkError(f"adapter {label!r} built a {type(model).__name__}, not a torch.nn.Module "
                             "(see docs/adapters.md)")
    missing = [a for a in ("views", "modality", "predicts_map") if not hasattr(model, a)]
    if missing:
        raise BenchmarkError(f"adapter {label!r} built an object without {', '.join(missing)} (see docs/adapters.md)")
    _check_declared(model, label, views=wanted, modality=modality, map=map)
    return model


def _check_declared(model: Any, label: str, *, views: tuple[str, ...], modality: str, map: bool) -> None:
    """An adapter reads and predicts what it was built for: the loader feeds it ``model.views`` and
    ``model.modality`` while its result, folder and row are named after the config, so a difference
    would label one model's numbers as another's."""
    try:
        declared = canonical_views(model.views if isinstance(model.views, str) else tuple(model.views))
    except BenchmarkError as exc:
        raise BenchmarkError(f"adapter {label!r} declares views {model.views!r}: {exc}") from None
    have = {"views": declared, "modality": model.modality, "predicts_map": bool(model.predicts_map)}
    want = {"views": views, "modality": modality, "predicts_map": map}
    differ = [f"{key} {have[key]!r}" for key in have if have[key] != want[key]]
    if differ:
        raise BenchmarkError(f"adapter {label!r} was built for views {list(views)}, modality {modality!r}, "
                             f"map={str(map).lower()} but declares {'; '.join(differ)}; an adapter keeps the "
                             "views, modality and map it is given (docs/adapters.md)")


def build_adapter(
    name: str,
    *,
    views: str | Sequence[str] = "all",
    modality: str = "rgb",
    map: bool = True,
    image_size: int = 64,
    size: str = "cpu",
    **size_options: Any,
) -> Any:
    """Build a registered adapter; ``size_options`` override fields of the size preset (e.g. ``dim=64``)."""
    return _build(
        get_adapter_factory(name), name, views=views, modality=modality, map=map, image_size=image_size,
        size=size, options=size_options,
    )


def _import_target(target: str) -> Callable[..., Any]:
    module, _, attr = target.rpartition(".")
    try:
        factory = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise BenchmarkError(f"cannot import _target_ {target!r}: {exc}") from exc
    _check_callable(factory, f"_target_ {target!r}")
    return factory  # type: ignore[no-any-return]


def factory_for(model_cfg: Mapping[str, Any]) -> tuple[Callable[..., Any], str]:
    """The class or factory a ``conf/model/*.yaml`` mapping names, and its label for messages."""
    unknown = sorted(set(model_cfg) - set(CONFIG_KEYS))
    if unknown:
        raise BenchmarkError(f"unknown model config key(s) {', '.join(unknown)}. Valid: {', '.join(CONFIG_KEYS)}")
    has_name, has_target = model_cfg.get("name") is not None, model_cfg.get("_target_") is not None
    if has_name == has_target:
        raise BenchmarkError("model config needs exactly one of 'name' (a registered adapter) or '_target_'")
    if has_target:
        label = str(model_cfg["_target_"])
        return _import_target(label), label
    label = str(model_cfg["name"])
    return get_adapter_factory(label), label


@functools.lru_cache(maxsize=1)
def _distributions() -> Mapping[str, list[str]]:
    """Top-level import names -> installed distributions (a scan of every installed package: once)."""
    return metadata.packages_distributions()


def source_sha256(module: str) -> str | None:
    """One sha256 over the source of ``module``'s whole top-level package: every ``.py`` file under it,
    by relative path and content (a lone module: its file). A base class, a layer or a helper in another
    file of the package changes the model as much as the adapter's own file does. None when the code
    has no source files (a module built in or loaded from an archive)."""
    import hashlib
    from pathlib import Path

    from benchmark.atomic import sha256_file

    try:
        top = importlib.import_module(module.split(".")[0])
    except ImportError:
        return None
    roots = [Path(p) for p in getattr(top, "__path__", [])]
    if roots:
        files = sorted({(str(f.relative_to(root)), f) for root in roots for f in root.rglob("*.py") if f.is_file()})
    else:
        file = getattr(top, "__file__", None)
        files = [(Path(file).name, Path(file))] if file and Path(file).is_file() else []
    if not files:
        return None
    digest = hashlib.sha256()
    for name, path in files:
        digest.update(f"{name}\0{sha256_file(path)}\n".encode())
    return digest.hexdigest()


def adapter_code(model_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Which code builds ``model_cfg``: the factory's module, the sha256 of its package's source
    (:func:`source_sha256`), and the installed distribution (name and version) it comes from, None where
    it comes from none. Every result and evaluation records it and it is part of a training's identity,
    so an edited adapter (shipped or a plug-in) is never silently reused."""
    factory, label = factory_for(model_cfg)
    module = str(getattr(factory, "__module__", "") or "")
    dists = _distributions().get(module.split(".")[0], [])
    name = dists[0] if dists else None
    try:
        version = metadata.version(name) if name else None
    except metadata.PackageNotFoundError:
        version = None
    return {"adapter": label, "module": module or None, "distribution": name, "version": version,
            "source_sha256": source_sha256(module) if module else None}


def build_from_config(model_cfg: Mapping[str, Any], *, image_size: int) -> Any:
    """Build from a ``conf/model/*.yaml`` mapping: ``name`` (registered) or ``_target_`` (dotted path)."""
    factory, label = factory_for(model_cfg)
    views = model_cfg.get("views", "all")
    return _build(
        factory,
        label,
        views=views if isinstance(views, str) else list(views),
        modality=model_cfg.get("modality", "rgb"),
        map=model_cfg.get("map", True),
        image_size=image_size,
        size=model_cfg.get("size") or "cpu",  # null: the protocol's size, "cpu" when built directly
        options=dict(model_cfg.get("options") or {}),
    )


def default_config(name: str) -> dict[str, Any]:
    """The shipped ``conf/model/<name>.yaml`` as composed (its base included), or the
    ``build_adapter`` defaults for other adapters."""
    from benchmark.conf import compose_option, option_names

    if name in option_names("model"):
        return compose_option("model", name)
    return {"name": name, "views": "all", "modality": "rgb", "map": True, "size": "cpu", "options": {}}


def describe_adapters(*, image_size: int = 64) -> list[dict[str, Any]]:
    """One row per adapter at its default config: name, views, modality, map, parameter count.

    An adapter that fails to build (e.g. a broken plugin) gets ``params=None`` and its error,
    so one bad package does not hide the others."""
    rows = []
    for name in list_adapters():
        cfg = default_config(name)
        views = cfg.get("views", "all")
        row: dict[str, Any] = {
            "name": name,
            "views": views if isinstance(views, str) else ",".join(views),
            "modality": cfg.get("modality", "rgb"),
            "map": bool(cfg.get("map", True)),
            "params": None,
        }
        try:
            model = build_from_config(cfg, image_size=image_size)
        except Exception as exc:  # noqa: BLE001 - a third-party constructor may raise anything
            row["error"] = str(exc) if isinstance(exc, BenchmarkError) else f"{type(exc).__name__}: {exc}"
        else:
            row["params"] = sum(p.numel() for p in model.parameters())
        rows.append(row)
    return rows


def format_adapter_table(rows: list[dict[str, Any]] | None = None) -> str:
    """Printable text for ``copilot-bench ls adapters``."""
    rows = describe_adapters() if rows is None else rows
    header = ("name", "views", "modality", "map", "params")
    table = [header] + [
        (r["name"], str(r["views"]), r["modality"], "yes" if r["map"] else "no",
         "unavailable" if r["params"] is None else f"{r['params']:,}")
        for r in rows
    ]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in table]
    lines += [f"{r['name']}: {r['error']}" for r in rows if r.get("error")]   # why it is unavailable
    return "\n".join(lines)
