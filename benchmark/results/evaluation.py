"""``evaluation.json``: a trained model scored on a dataset it may not have been trained on
(``copilot-bench evaluate``, docs/spec.md §6).

A run's ``result.json`` is one row of a board (its training and test subset belong to one
dataset and split); an evaluation names two datasets, the one the checkpoint was trained on (as
its ``model.pt`` records it) and the one it was scored on, so it is a record of its own, validated
as strictly, and never collected into a leaderboard.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from benchmark.atomic import write_once_bytes
from benchmark.errors import BenchmarkError
from benchmark.metrics import MetricValue
from benchmark.results.schema import DataInfo, ModelInfo, Provenance, build_record, check_counts, check_metrics

EVALUATION_SCHEMA_VERSION = 1
#: An evaluation folder's record (``<evaluations>/<data>/<row>-ckpt<sha8>/<subset>/evaluation.json``).
EVALUATION_FILE = "evaluation.json"


@dataclass(kw_only=True)
class CheckpointInfo:
    file: str
    sha256: str


@dataclass(kw_only=True)
class TrainedOn:
    """What the checkpoint records of its training (None where a hand-made checkpoint says nothing)."""
    dataset: str | None
    labels_hash: str | None
    split_sha256: str | None
    protocol: str | None


@dataclass(kw_only=True)
class SubsetInfo:
    """The scored windows: a subset of the dataset's split file, or ``all`` of it (no split file)."""
    name: str
    split_file: str | None
    split_sha256: str


@dataclass(kw_only=True)
class BootstrapInfo:
    replicates: int
    seed: int
    unit: str


@dataclass(kw_only=True)
class EvaluationRecord:
    schema_version: int
    created: str
    model: ModelInfo
    checkpoint: CheckpointInfo
    trained_on: TrainedOn
    data: DataInfo
    subset: SubsetInfo
    heatmap_sigma: float
    counts: dict[str, int]
    metrics: dict[str, MetricValue | None]
    bootstrap: BootstrapInfo
    provenance: Provenance
    eval_wall_s: float
    artifacts: dict[str, Any] = field(default_factory=dict)
    #: The joint decision applied (benchmark.eval.decision); empty in older records (0.5).
    decision: dict[str, Any] = field(default_factory=dict)
    #: The code that rebuilt the model from its checkpoint (``registry.adapter_code``); empty in older records.
    adapter_code: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True, allow_nan=False) + "\n"


def validate_evaluation(d: Any, *, source: str) -> EvaluationRecord:
    if not isinstance(d, dict):
        raise BenchmarkError(f"{source}: an evaluation must be a JSON object, got {type(d).__name__}")
    if d.get("schema_version") != EVALUATION_SCHEMA_VERSION:
        raise BenchmarkError(f"{source}: evaluation schema_version {d.get('schema_version')!r} is not supported; "
                             f"this copilot-bench reads version {EVALUATION_SCHEMA_VERSION}")
    record = build_record(EvaluationRecord, d, "", source)
    check_metrics(record.metrics, source)
    check_counts(record.counts, source)
    return record


def load_evaluation(path: Path) -> EvaluationRecord:
    try:
        text = path.read_text()
    except OSError as err:
        raise BenchmarkError(f"cannot read evaluation file {path}: {err.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise BenchmarkError(f"{path}: not valid JSON ({err})") from None
    return validate_evaluation(data, source=str(path))


def write_evaluation(record: EvaluationRecord, path: Path) -> Path:
    """Validate (round-trip) and write once: a finished evaluation is never replaced."""
    text = record.to_json()
    validate_evaluation(json.loads(text), source=str(path))
    write_once_bytes(path, text.encode())
    return path
