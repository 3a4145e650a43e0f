"""Bootstrap replicates kept in ``result.json``, so paired differences need result files only.

Replicate weights depend only on (number of sequences, replicates, seed)
(:func:`benchmark.metrics.bootstrap.replicate_weights`), so two results scored on the same
split file with the same bootstrap settings resampled the same sequences in every replicate.
The difference of their stored replicates is then the paired bootstrap that ``compare`` runs
on their predictions, equal to it up to the float32 storage (~1e-7).

Stored under ``curves["bootstrap"]``: ``{encoding, n_boot, seed, sequences, metrics}`` and, for a
scene bootstrap, ``unit: "scene"`` (absent: sequences were resampled); each metric a base64 string of
``n_boot`` little-endian float32 values (NaN = undefined in that replicate) — 5.3 kB per metric
instead of ~25 kB as a JSON list.
"""
from __future__ import annotations

import base64
import binascii
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmark.constants import SPLIT_SHORT
from benchmark.errors import BenchmarkError
from benchmark.metrics import Scores, paired_summary
from benchmark.results.schema import SPLITS, ResultRecord

#: The metrics whose replicates a result keeps: the headline metrics the comparison pictures show.
PAIRED_METRICS: tuple[str, ...] = ("col_acc", "f1@4", "f1@10", "kl", "col_auroc")
CURVE_KEY = "bootstrap"
ENCODING = "float32-le-base64"
_FIELDS = frozenset({"encoding", "n_boot", "seed", "sequences", "metrics"})
#: Optional: what was resampled when it was not sequences alone.
_OPTIONAL = frozenset({"unit"})


def encode(scores: Scores, *, seed: int, unit: str = "sequence") -> dict[str, Any] | None:
    """The ``curves["bootstrap"]`` entry for ``scores`` (None when no replicate was drawn)."""
    if not scores.replicates:
        return None
    n_boot = len(next(iter(scores.replicates.values())))
    metrics = {
        name: base64.b64encode(np.asarray(scores.replicates[name], dtype="<f4").tobytes()).decode("ascii")
        for name in PAIRED_METRICS
        if scores.metrics.get(name) is not None
    }
    return {"encoding": ENCODING, "n_boot": n_boot, "seed": seed, "sequences": scores.counts["sequences"],
            "metrics": metrics, **({"unit": unit} if unit != "sequence" else {})}


@dataclass(frozen=True, kw_only=True)
class StoredReplicates:
    """One result's replicates and the bootstrap settings that drew them."""

    n_boot: int
    seed: int
    sequences: int
    metrics: dict[str, np.ndarray]
    unit: str = "sequence"


def _integer(raw: dict[str, Any], name: str, source: str) -> int:
    value = raw.get(name)
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise BenchmarkError(f"{source}: curves.bootstrap.{name} must be a non-negative integer, got {value!r}")
    return value


def stored_replicates(record: ResultRecord) -> StoredReplicates | None:
    """Decode a result's replicates; None for results written without them (older files)."""
    raw = record.curves.get(CURVE_KEY)
    if raw is None:
        return None
    source = record.source
    if not isinstance(raw, dict) or not _FIELDS <= set(raw) <= _FIELDS | _OPTIONAL:
        keys = sorted(raw) if isinstance(raw, dict) else type(raw).__name__
        raise BenchmarkError(f"{source}: curves.bootstrap must hold {', '.join(sorted(_FIELDS))}; got {keys}")
    if raw["encoding"] != ENCODING:
        raise BenchmarkError(f"{source}: curves.bootstrap.encoding {raw['encoding']!r} is not supported; "
                             f"this copilot-bench reads {ENCODING!r}")
    n_boot = _integer(raw, "n_boot", source)
    if not isinstance(raw["metrics"], dict):
        raise BenchmarkError(f"{source}: curves.bootstrap.metrics must be an object")
    metrics: dict[str, np.ndarray] = {}
    for name, text in sorted(raw["metrics"].items()):
        try:
            values = np.frombuffer(base64.b64decode(str(text), validate=True), dtype="<f4")
        except (binascii.Error, ValueError):
            raise BenchmarkError(f"{source}: curves.bootstrap.metrics.{name} is not {ENCODING}") from None
        if len(values) != n_boot:
            raise BenchmarkError(f"{source}: curves.bootstrap.metrics.{name} holds {len(values)} replicates, "
                                 f"n_boot says {n_boot}")
        metrics[name] = values.astype(np.float64)
    unit = raw.get("unit", "sequence")
    if unit not in ("sequence", "scene"):
        raise BenchmarkError(f"{source}: curves.bootstrap.unit {unit!r} is not one of sequence, scene")
    return StoredReplicates(n_boot=n_boot, seed=_integer(raw, "seed", source),
                            sequences=_integer(raw, "sequences", source), metrics=metrics, unit=unit)


@dataclass(frozen=True, kw_only=True)
class PairedDifference:
    """``a − b`` of one metric with the paired 95 % interval and two-sided p-value (as ``compare``)."""

    diff: float
    ci_low: float
    ci_high: float
    p_value: float


def pairing_problem(a: ResultRecord, b: ResultRecord, metric: str) -> str | None:
    """Why ``a`` and ``b`` cannot be paired on ``metric`` (None when they can)."""
    if a.split.sha256 != b.split.sha256 or a.data.labels_hash != b.data.labels_hash:
        return "different split file or labels"
    ra, rb = stored_replicates(a), stored_replicates(b)
    if ra is None or rb is None:
        return "no stored bootstrap replicates"
    if (ra.n_boot, ra.seed, ra.sequences, ra.unit) != (rb.n_boot, rb.seed, rb.sequences, rb.unit):
        return (f"different bootstrap (n_boot, seed, sequences, unit): {(ra.n_boot, ra.seed, ra.sequences, ra.unit)} "
                f"vs {(rb.n_boot, rb.seed, rb.sequences, rb.unit)}")
    if metric not in ra.metrics or metric not in rb.metrics or a.metrics.get(metric) is None \
            or b.metrics.get(metric) is None:
        return f"{metric} undefined or not stored"
    return None


def paired_difference(a: ResultRecord, b: ResultRecord, metric: str) -> PairedDifference:
    """``a − b`` from stored replicates, summarised exactly as ``compare`` does."""
    problem = pairing_problem(a, b, metric)
    if problem is not None:
        raise BenchmarkError(f"cannot pair {a.source} with {b.source} on {metric}: {problem}")
    ma, mb, ra, rb = a.metrics[metric], b.metrics[metric], stored_replicates(a), stored_replicates(b)
    assert ma is not None and mb is not None and ra is not None and rb is not None  # pairing_problem checked
    summary = paired_summary(ma.value - mb.value, ra.metrics[metric] - rb.metrics[metric])
    if summary is None:
        raise BenchmarkError(f"cannot pair {a.source} with {b.source} on {metric}: undefined in every replicate")
    return PairedDifference(**summary)


def interval_kind(records: Sequence[ResultRecord]) -> str:
    """What the intervals of ``records`` resampled, for a table's note or a picture's legend:
    "sequence-bootstrap interval" where every result resampled sequences, else the unit per split."""
    units = {}
    for r in records:
        stored = stored_replicates(r)
        units.setdefault(r.split.name, set()).add("sequence" if stored is None else stored.unit)
    if all(u == {"sequence"} for u in units.values()):
        return "sequence-bootstrap interval"
    named = {"sequence": "sequences", "scene": "scenes, then sequences within them"}
    return "bootstrap interval; resampled: " + ", ".join(
        f"{SPLIT_SHORT[s]} {' / '.join(named[u] for u in sorted(units[s]))}" for s in SPLITS if s in units)
