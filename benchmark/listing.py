"""`copilot-bench ls <what>`: what is registered, shipped or already on disk."""
from __future__ import annotations

from omegaconf import DictConfig

from benchmark.conf import option_names
from benchmark.errors import unknown_name


def describe(group: str, name: str) -> str:
    """The first sentence of an option's YAML comment header: what ``ls`` shows beside its name."""
    from importlib import resources

    text = (resources.files("benchmark") / "conf" / group / f"{name}.yaml").read_text()
    words = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        if not line.startswith("# @package"):
            words.append(line.lstrip("# ").strip())
    import re

    sentence = re.split(r"(?<!Sec)\. (?=[A-Z])", " ".join(words))[0].rstrip(".")
    return sentence if len(sentence) <= 110 else sentence[:107].rstrip() + "..."


def _options(cfg: DictConfig, group: str) -> str:
    default = cfg.get(group, {}).get("name") if group != "experiment" else None
    return "\n".join(f"  {name:<14} {describe(group, name)}{' (the default)' if name == default else ''}"
                     for name in option_names(group))


def _datasets(cfg: DictConfig) -> str:
    """The shipped tiers (generated or not) and the imported datasets found under the data root."""
    from benchmark.conf import compose_option
    from benchmark.data.paths import imported_names, resolve_data_root

    root = resolve_data_root(cfg.paths.data)
    lines = [f"data root: {root}"]
    for name in option_names("data"):
        state = "generated" if (root / name / "dataset.json").exists() else "not generated"
        default = " (the default)" if name == cfg.data.name else ""
        tier = compose_option("data", name)
        g = tier["generator"]
        role = "no split" if tier.get("corpus") else f"split v{tier.get('split_version', 1)}"
        took = f"; {tier['expected']}" if tier.get("expected") else ""
        lines.append(f"  {name:<14} {state:<13} {g['num_scenes']} scenes x {g['sequences_per_scene']} walks, seed "
                     f"{g['seed']}, {role}{took}{default}")
    lines += [f"  {name:<14} imported" for name in imported_names(root)]
    return "\n".join(lines)


def _splits(cfg: DictConfig) -> str:
    from benchmark.conf import compose_option
    from benchmark.data.splits import load_split

    lines = []
    for name in option_names("data"):
        if compose_option("data", name).get("corpus"):
            lines.append(f"  {name:<14} no split (corpus: true: nothing trains on it; evaluate ... subset=all)")
            continue
        try:
            split = load_split(name)
        except Exception as exc:  # noqa: BLE001 - listing shows what is broken instead of failing
            lines.append(f"  {name:<14} {exc}")
            continue
        sizes = ", ".join(f"{k}={len(v)}" for k, v in split.subsets.items())
        lines.append(f"  {name:<14} {split.path.name}  sha256={split.sha256[:12]}  sequences: {sizes}")
    return "\n".join(lines)


def listing(what: str, cfg: DictConfig) -> str:
    from benchmark.registry import format_adapter_table

    handlers = {
        "adapters": lambda: format_adapter_table(),
        "datasets": lambda: _datasets(cfg),
        "splits": lambda: _splits(cfg),
        "protocols": lambda: _options(cfg, "protocol"),
        "experiments": lambda: _options(cfg, "experiment"),
    }
    if what not in handlers:
        raise unknown_name("listing", what, handlers)
    return handlers[what]()
