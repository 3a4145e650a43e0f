"""Experiments: named lists of runs (e.g. everything the paper's Table 1 needs).

``copilot-bench run experiment=paper_table1`` runs each (model variant, split) in turn;
finished trainings and evaluations are reused, so re-running an experiment only does
what is missing.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

#: Keys an experiment entry may set on the model config.
ENTRY_KEYS = ("model", "views", "modality", "map")


def entry_overrides(entry: Mapping[str, Any]) -> list[str]:
    from benchmark.errors import BenchmarkError

    unknown = sorted(set(entry) - set(ENTRY_KEYS))
    if unknown or "model" not in entry:
        raise BenchmarkError(f"experiment entry {dict(entry)} has unknown keys {unknown} or no model; "
                             f"valid keys: {', '.join(ENTRY_KEYS)}")
    overrides = [f"model={entry['model']}"]
    for key in ("views", "modality", "map"):
        if key in entry:
            value = entry[key]
            overrides.append(f"model.{key}={str(value).lower() if isinstance(value, bool) else value}")
    return overrides


def _user_overrides() -> list[str]:
    from hydra.core.hydra_config import HydraConfig

    dropped = ("experiment=", "model=", "model.", "split=")
    return [o for o in HydraConfig.get().overrides.task if not o.startswith(dropped)]


def run_command(cfg: DictConfig) -> Iterator[Path]:
    from benchmark.train.runner import run

    experiment = cfg.get("experiment")
    if not experiment:
        yield run(cfg)
        return
    from hydra import compose

    base = _user_overrides()
    for entry in experiment.runs:
        for split in experiment.splits:
            sub = compose(config_name="config", overrides=[*base, *entry_overrides(entry), f"split={split}"])
            folder = run(sub)
            print(f"[{experiment.name}] {folder}")
            yield folder
