"""Run identity, written once: the row key a table groups by, the run folder's name and layout, and the
names of the files in it. Runner, evaluation, checkpoints, reuse, figures, tables and scripts read
them from here (writes go through benchmark.atomic).

Layout (one training serves both splits, because their train and val subsets are the same file;
only the test subset differs)::

    <runs>/<data>/<protocol>/<model-key>[-init<sha8>]-seed<k>/   the training (RunPaths.train_dir)
        model.pt  train.json  config.yaml  checkpoints/{best,last}.ckpt  logs/  curves.png
        decision.json                                             the joint thresholds fitted on val
        <split>/                                                  one evaluation (RunPaths.eval_dir)
            config.yaml  predictions.parquet  maps.npy  result.json (written last)
"""
from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The portable checkpoint of a finished training (benchmark.eval.checkpoint).
CHECKPOINT_NAME = "model.pt"
#: The checkpoint as a ``result.json`` names it: relative to its evaluation folder, one level below.
CHECKPOINT_FROM_EVAL = f"../{CHECKPOINT_NAME}"
#: The model's joint decision (per-joint thresholds fitted on val, benchmark.eval.decision), beside model.pt.
DECISION_NAME = "decision.json"
#: Published name of each artifact beside ``<row-key>__<split>.json`` on a board (the model and its
#: decision are per training, so both splits of a row share one file).
ARTIFACT_NAMES = {"predictions": "{row}__{split}.predictions.parquet", "model": "{row}.model.pt",
                  "decision": "{row}.decision.json", "kl_terms": "{row}__{split}.predictions.kl_terms.parquet"}
#: A training's record; written last, so its presence marks the training finished.
TRAIN_RECORD = "train.json"
#: The resolved config beside a training and beside each evaluation.
CONFIG_FILE = "config.yaml"
#: Lightning checkpoints: ``best`` (the protocol's monitor) and ``last`` (the latest epoch, for resume).
CHECKPOINTS_DIR = "checkpoints"
BEST_CHECKPOINT, LAST_CHECKPOINT = "best", "last"


def row_key(name: str, views: str, modality: str, map_on: bool) -> str:
    """The key of one table row, e.g. ``copilot_4d_stv_full-all-rgb-map`` (``views``: root, all or a+b)."""
    return f"{name}-{views}-{modality}-{'map' if map_on else 'nomap'}"


def views_key(views: str | list[str] | tuple[str, ...]) -> str:
    return views if isinstance(views, str) else "+".join(views)


def model_row_key(model: Mapping[str, Any]) -> str:
    """The row key of a model config or a record's ``model`` section (``name`` or ``_target_``, views,
    modality, map)."""
    return row_key(str(model.get("name") or model.get("_target_")), views_key(model["views"]),
                   str(model["modality"]), bool(model["map"]))


def model_key(model: Mapping[str, Any], *, size: str) -> str:
    """A readable folder name for one model variant: the row key, the size and a digest of the options,
    e.g. ``copilot_4d_stv_full-all-rgb-map-cpu``."""
    parts = [model_row_key(model), size]
    options = dict(model.get("options") or {})
    if options:
        digest = hashlib.sha256(json.dumps(options, sort_keys=True).encode()).hexdigest()[:8]
        parts.append(f"opt{digest}")
    return "-".join(parts).replace("/", "_")


@dataclass(frozen=True)
class RunPaths:
    """One run's folders and the files in them."""

    train_dir: Path
    eval_dir: Path

    @staticmethod
    def of(runs: Path, *, data: str, protocol: str, key: str, seed: int, split: str) -> RunPaths:
        train_dir = Path(runs) / data / protocol / f"{key}-seed{seed}"
        return RunPaths(train_dir=train_dir, eval_dir=train_dir / split)

    @property
    def result(self) -> Path:
        from benchmark.results.schema import RESULT_FILE

        return self.eval_dir / RESULT_FILE

    @property
    def checkpoint(self) -> Path:
        return self.train_dir / CHECKPOINT_NAME

    @property
    def decision(self) -> Path:
        return self.train_dir / DECISION_NAME

    @property
    def train_record(self) -> Path:
        return self.train_dir / TRAIN_RECORD

    @property
    def checkpoints(self) -> Path:
        return self.train_dir / CHECKPOINTS_DIR

    @property
    def last_checkpoint(self) -> Path:
        return self.checkpoints / f"{LAST_CHECKPOINT}.ckpt"


def decision_beside(checkpoint: Path) -> Path:
    """Where a checkpoint's decision file lives: ``decision.json`` beside a run's ``model.pt``, or
    ``<row>.decision.json`` beside a published ``<row>.model.pt``."""
    published_model = ARTIFACT_NAMES["model"].format(row="")
    if checkpoint.name != CHECKPOINT_NAME and checkpoint.name.endswith(published_model):
        row = checkpoint.name[: -len(published_model)]
        return checkpoint.with_name(ARTIFACT_NAMES["decision"].format(row=row))
    return checkpoint.with_name(DECISION_NAME)


def published_result_of(predictions: Path) -> Path | None:
    """The published result a board's ``<row>__<split>.predictions.parquet`` belongs to
    (``<row>__<split>.json`` beside it), or None for a file not named so."""
    suffix = ARTIFACT_NAMES["predictions"].format(row="", split="").removeprefix("__")
    if not predictions.name.endswith(suffix) or "__" not in predictions.name:
        return None
    return predictions.with_name(predictions.name[: -len(suffix)] + ".json")
