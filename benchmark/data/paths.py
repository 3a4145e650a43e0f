"""Where datasets live and which tiers exist (the tier configs ship in benchmark/conf/data/)."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from benchmark.conf import compose_option, default_path, option_names
from benchmark.errors import BenchmarkError, unknown_name


def resolve_data_root(override: str | None) -> Path:
    """The data folder: ``paths.data`` as given, else (unset or empty) its shipped default,
    ``paths/default.yaml`` with its environment fallback."""
    return Path(override).expanduser() if override else default_path("data")


def tier_names() -> list[str]:
    return option_names("data")


def imported_names(root: Path) -> list[str]:
    """Datasets under ``root`` that are no shipped tier (imported with ``import-official``): folders with a
    dataset.json."""
    if not root.is_dir():
        return []
    tiers = set(tier_names())
    return sorted(p.name for p in root.iterdir() if p.name not in tiers and (p / "dataset.json").is_file())


def benchmark_tiers() -> list[str]:
    """The tiers a split is made for: every shipped one but the pretraining corpora (``corpus: true``)."""
    return [n for n in tier_names() if not compose_option("data", n).get("corpus")]


def check_not_corpus(data: Mapping[str, Any]) -> None:
    """A tier without a split (``corpus: true``: a pretraining corpus, the probe tier) has no subsets to
    train on or score by split: refuse it before a command generates it. ``evaluate ... subset=all``
    reads such a tier whole."""
    if data.get("corpus"):
        raise BenchmarkError(f"data={data.get('name')} has no split (corpus: true: a pretraining corpus or the probe "
                             "tier) to train or score by split on; "
                             f"`evaluate MODEL data={data.get('name')} subset=all` "
                             f"scores a model on all of it; valid: {', '.join(benchmark_tiers())}")


def load_tier_config(name: str) -> dict[str, Any]:
    """``benchmark/conf/data/<name>.yaml`` as a command composes it (its base included); an unknown
    tier lists the valid ones."""
    names = tier_names()
    if name not in names:
        raise unknown_name("dataset", name, names)
    cfg = compose_option("data", name)
    if "generator" not in cfg:
        raise BenchmarkError(f"benchmark/conf/data/{name}.yaml has no 'generator' section")
    return cfg
