"""A trained model's joint decision, fitted once on val and kept beside its weights.

``joint_decision=val`` (the default): the first evaluation of a training predicts its **val** subset,
fits one threshold per joint there (:func:`benchmark.metrics.decision.fit_thresholds`) and writes
``decision.json`` beside ``model.pt``, naming the checkpoint's sha256 and the val subset it saw;
every evaluation of that checkpoint (both splits, ``evaluate`` on other datasets, the board's
published ``<row>.decision.json``) applies the same thresholds to the joint probabilities it writes.
``joint_decision=fixed`` keeps the metric's 0.5 (how boards made before the decision existed were
scored). The test subsets are never read here.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmark.errors import BenchmarkError, unknown_name
from benchmark.metrics.decision import apply_thresholds, fit_thresholds, mean_f1
from benchmark.metrics.table import THRESHOLD

#: ``joint_decision``: ``val`` fits per-joint thresholds on the val subset, ``fixed`` keeps 0.5.
JOINT_DECISIONS: tuple[str, ...] = ("val", "fixed")
#: What a config written before the setting existed was scored with.
LEGACY_DECISION = "fixed"


@dataclass(frozen=True, kw_only=True)
class JointDecision:
    """Per-joint thresholds and where they came from (``decision.json``, and a result's ``decision``)."""

    rule: str
    thresholds: tuple[float, ...]
    #: The checkpoint the thresholds were fitted for (None for ``fixed``).
    checkpoint_sha256: str | None = None
    #: The val subset they were fitted on: dataset, split sha256, windows and positives.
    fitted_on: dict[str, Any] | None = None
    #: Mean F1@4/6/10 on those val positives at 0.5 and at the fitted thresholds (None without one).
    val_mean_f1: dict[str, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["thresholds"] = list(self.thresholds)
        return out

    def apply_joint(self, joint_prob: np.ndarray) -> np.ndarray:
        """Joint probabilities ``[N, 10]`` moved so that each joint's threshold sits at 0.5."""
        return joint_prob if self.rule == "fixed" else apply_thresholds(joint_prob, self.thresholds)

    def apply(self, predictions: pd.DataFrame) -> pd.DataFrame:
        """``predictions`` with :meth:`apply_joint` applied to their ``joint_prob``."""
        if self.rule == "fixed":
            return predictions
        joint = np.stack(predictions["joint_prob"].to_numpy()) if len(predictions) else np.zeros((0, 10))
        return predictions.assign(joint_prob=list(self.apply_joint(joint)))


FIXED = JointDecision(rule="fixed", thresholds=(THRESHOLD,) * 10)


def decision_setting(value: Any) -> str:
    """The ``joint_decision`` setting, checked (None: a config written before it existed)."""
    rule = LEGACY_DECISION if value is None else str(value)
    if rule not in JOINT_DECISIONS:
        raise unknown_name("joint_decision", rule, JOINT_DECISIONS)
    return rule


def fit_decision(val_predictions: pd.DataFrame, val_labels: pd.DataFrame, *, checkpoint_sha256: str,
                 fitted_on: Mapping[str, Any]) -> JointDecision:
    """Fit the thresholds on the positive val windows (``val_labels`` in the predictions' row order)."""
    if list(val_predictions["sample_id"]) != list(val_labels["sample_id"]):
        raise BenchmarkError("fit_decision: val predictions and labels are not in the same window order")
    positive = val_labels["col"].to_numpy() > 0.5
    prob = np.stack(val_predictions["joint_prob"].to_numpy())[positive]
    truth = np.stack(val_labels["joint"].to_numpy())[positive].astype(bool)
    thresholds = fit_thresholds(prob, truth)
    scores = None if not positive.any() else {"fixed": round(mean_f1(truth, prob >= THRESHOLD), 6),
                                              "fitted": round(mean_f1(truth, prob >= np.asarray(thresholds)), 6)}
    return JointDecision(rule="val", thresholds=thresholds, checkpoint_sha256=checkpoint_sha256,
                         fitted_on={**fitted_on, "windows": int(len(val_labels)), "positives": int(positive.sum())},
                         val_mean_f1=scores)


def read_decision(file: Path, *, checkpoint_sha256: str) -> JointDecision:
    """A ``decision.json``, checked: its fields, its thresholds, and that it was fitted for this checkpoint."""
    from benchmark.atomic import read_json

    data = read_json(file, what="joint decision")
    names = {"rule", "thresholds", "checkpoint_sha256", "fitted_on", "val_mean_f1"}
    if not isinstance(data, dict) or set(data) - names or "thresholds" not in data or data.get("rule") != "val":
        raise BenchmarkError(f"{file} is not a joint decision file (expected an object with rule 'val', "
                             f"thresholds and {', '.join(sorted(names - {'rule', 'thresholds'}))})")
    thresholds = data["thresholds"]
    if (not isinstance(thresholds, list) or len(thresholds) != 10
            or not all(isinstance(t, float) and 0 < t < 1 for t in thresholds)):
        raise BenchmarkError(f"{file}: thresholds must be 10 numbers in (0, 1), got {thresholds!r}"[:300])
    if data.get("checkpoint_sha256") != checkpoint_sha256:
        raise BenchmarkError(f"{file} was fitted for checkpoint sha256 {str(data.get('checkpoint_sha256'))[:12]}…, "
                             f"not this one ({checkpoint_sha256[:12]}…); delete it to fit it again")
    return JointDecision(rule="val", thresholds=tuple(thresholds), checkpoint_sha256=checkpoint_sha256,
                         fitted_on=data.get("fitted_on"), val_mean_f1=data.get("val_mean_f1"))


def write_decision(decision: JointDecision, file: Path) -> None:
    import json

    from benchmark.atomic import atomic_write_bytes

    text = json.dumps(decision.to_dict(), indent=2, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(file, text.encode())


def decision_for_checkpoint(checkpoint: Path, *, checkpoint_sha256: str) -> JointDecision:
    """The decision that travels with a checkpoint (``benchmark.results.runs.decision_beside``), or 0.5
    where none was fitted."""
    from benchmark.results.runs import decision_beside

    file = decision_beside(checkpoint)
    return read_decision(file, checkpoint_sha256=checkpoint_sha256) if file.is_file() else FIXED
