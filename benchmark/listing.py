"""`copilot-bench ls <what>`: what is registered, shipped or already on disk."""
from __future__ import annotations

from omegaconf import DictConfig

from benchmark.conf import option_names
from benchmark.errors import unknown_name


def _datasets(cfg: DictConfig) -> str:
    """The shipped tiers (generated or not) and the imported datasets found under the data root."""
    from benchmark.data.paths import imported_names, resolve_data_root

    root = resolve_data_root(cfg.paths.data)
    lines = [f"data root: {root}"]
    for name in option_names("data"):
        state = "generated" if (root / name / "dataset.json").exists() else "not generated"
        lines.append(f"  {name:<14} {state}")
    lines += [f"  {name:<14} imported" for name in imported_names(root)]
    return "\n".join(lines)


def _splits(cfg: DictConfig) -> str:
    from benchmark.data.splits import load_split

    lines = []
    for name in option_names("data"):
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
        "protocols": lambda: "\n".join(option_names("protocol")),
        "experiments": lambda: "\n".join(option_names("experiment")),
    }
    if what not in handlers:
        raise unknown_name("listing", what, handlers)
    return handlers[what]()
