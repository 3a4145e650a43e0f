"""Build valid result dicts for the schema and table tests."""
from __future__ import annotations

import copy
from typing import Any

from benchmark.metrics import metric_names
from benchmark.results.schema import SCHEMA_VERSION


def result_dict(
    *,
    model: str = "copilot_4d_stv_full",
    views: Any = "all",
    modality: str = "rgb",
    map_on: bool = True,
    split: str = "unseen_motions",
    value: float = 0.5,
    run_id: str | None = None,
    split_hash: str = "s" * 64,
    labels_hash: str = "l" * 64,
    dataset: str = "synth-tiny",
    protocol: str = "cpu",
    kl: float | None = 0.8,
) -> dict[str, Any]:
    """A complete result; every fraction metric = ``value`` with interval ±0.05."""
    metrics: dict[str, Any] = {
        name: {"value": value, "ci_low": value - 0.05, "ci_high": value + 0.05} for name in metric_names(kl=False)
    }
    metrics["kl"] = None if kl is None else {"value": kl, "ci_low": kl - 0.1, "ci_high": kl + 0.1}
    return copy.deepcopy(
        {
            "schema_version": SCHEMA_VERSION,
            "run_id": run_id or f"{model}-{views}-{modality}-{map_on}-{split}",
            "status": "complete",
            "created": "2026-12-13T22:00:00+00:00",
            "model": {"name": model, "views": views, "modality": modality, "map": map_on, "size": "tiny",
                      "num_parameters": 1234},
            "protocol": protocol,
            "data": {"name": dataset, "version": "1", "dataset_hash": "d" * 64, "labels_hash": labels_hash,
                     "frames_hash": "f" * 64},
            "split": {"name": split, "subset": f"test_{split}", "file": f"splits/{dataset}.json", "sha256": split_hash},
            "counts": {"windows": 100, "positive_windows": 40, "sequences": 30, "valid_maps": 200},
            "metrics": metrics,
            "curves": {
                "pr": {"precision": [0.4, 0.6, 1.0], "recall": [1.0, 0.5, 0.0]},
                "reliability": {
                    "bin_lower": [0.0, 0.5], "bin_upper": [0.5, 1.0], "count": [60, 40],
                    "mean_confidence": [0.2, 0.8], "fraction_positive": [0.25, 0.7],
                },
            },
            "seeds": {"seed": 0, "bootstrap_seed": 0},
            "provenance": {
                "git_revision": "abc123", "git_dirty": False, "packages": {"numpy": "2.4.6"},
                "hardware": {"cpu": "test", "gpus": []}, "python": "3.11.14",
            },
            "timing": {"train_wall_s": 10.0, "eval_wall_s": 2.5, "total_wall_s": 12.5},
        }
    )
