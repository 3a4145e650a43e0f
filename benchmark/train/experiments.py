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

#: Keys an experiment entry may set on the model config: ``model`` first, the rest are ``model.<key>`` overrides.
ENTRY_KEYS = ("model", "views", "modality", "map")


def entry_overrides(entry: Mapping[str, Any]) -> list[str]:
    """The Hydra overrides of one experiment entry: ``model=...`` then its ``model.<key>=...`` settings."""
    from benchmark.errors import BenchmarkError

    unknown = sorted(set(entry) - set(ENTRY_KEYS))
    if unknown:
        raise BenchmarkError(f"experiment entry {dict(entry)} has unknown keys {unknown}; "
                             f"valid keys: {', '.join(ENTRY_KEYS)}")
    if "model" not in entry:
        raise BenchmarkError(f"experiment entry {dict(entry)} has no 'model'; every entry names one "
                             f"(valid keys: {', '.join(ENTRY_KEYS)})")
    overrides = [f"model={entry['model']}"]
    for key in ENTRY_KEYS[1:]:
        if key in entry:
            value = entry[key]
            overrides.append(f"model.{key}={str(value).lower() if isinstance(value, bool) else value}")
    return overrides


def carried_overrides(task_overrides: list[str]) -> list[str]:
    """The user's overrides that apply to every run of an experiment.

    An entry sets the model, its views/modality/map and the split; everything else the user
    gave (data, protocol, paths, model.options, ...) is kept.
    """
    dropped = ("experiment=", "model=", "split=", *(f"model.{key}=" for key in ENTRY_KEYS[1:]))
    return [o for o in task_overrides if not o.startswith(dropped)]


def run_command(cfg: DictConfig) -> Iterator[Path]:
    from benchmark.train.runner import run

    experiment = cfg.get("experiment")
    if not experiment:
        yield run(cfg)
        return
    from hydra import compose
    from hydra.core.hydra_config import HydraConfig

    base = carried_overrides(list(HydraConfig.get().overrides.task))
    for entry in experiment.runs:
        for split in experiment.splits:
            sub = compose(config_name="config", overrides=[*base, *entry_overrides(entry), f"split={split}"])
            folder = run(sub)
            print(f"[{experiment.name}] {folder}")
            yield folder
