"""A model's joint decision: per-joint thresholds fitted on val, part of the model, not of the metric.

F1@N names a joint when its probability reaches ``THRESHOLD`` (0.5, docs/spec.md §3, unchanged).
A joint head trained with BCE on joints that collide in a third of the positive windows or fewer
rarely crosses 0.5, so at 0.5 it names almost nothing and scores below an input-blind predictor
that always names the hands. How a model turns its probabilities into a decision is the model's
business: :func:`fit_thresholds` picks one threshold per joint on the **val** positives (the mean of
F1@4, F1@6 and F1@10, the metric's own code), and :func:`apply_thresholds` maps each joint's
probability monotonically so that its threshold lands on 0.5,
``p' = sigmoid(logit(p) - logit(t))``. Rankings per joint (and so any AUROC of a joint) are
unchanged; only which joints cross 0.5 moves. Nothing here reads a test subset.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from benchmark.constants import NUM_JOINTS
from benchmark.errors import BenchmarkError
from benchmark.metrics.table import RESOLUTIONS, THRESHOLD, group_any, prf

#: The thresholds a fit tries per joint: 0.02 ... 0.98, plus the metric's own 0.5.
CANDIDATES: np.ndarray = np.round(np.arange(1, 50) / 50, 2)
#: Coordinate-ascent sweeps over the joints (a sweep that changes nothing ends the fit early).
SWEEPS = 3


def mean_f1(joint: np.ndarray, named: np.ndarray) -> float:
    """Mean over N of F1@N (per window, averaged over windows) of ``named`` [W, 10] against ``joint``."""
    scores = []
    for n in RESOLUTIONS:
        truth, guess = group_any(joint, n), group_any(named, n)
        tp = (truth & guess).sum(1).astype(np.float64)
        scores.append(prf("f1", tp, guess.sum(1) - tp, truth.sum(1) - tp).mean())
    return float(np.mean(scores))


def fit_thresholds(joint_prob: np.ndarray, joint: np.ndarray) -> tuple[float, ...]:
    """One threshold per joint maximising :func:`mean_f1` on the given (val, positive) windows.

    Coordinate ascent from 0.5; a tie keeps the threshold nearer 0.5, so a joint the fit cannot
    improve stays at the metric's own threshold. With no window every threshold is 0.5."""
    prob, truth = np.asarray(joint_prob, dtype=np.float64), np.asarray(joint, dtype=bool)
    if prob.ndim != 2 or prob.shape[1] != NUM_JOINTS or prob.shape != truth.shape:
        raise BenchmarkError(f"fit_thresholds needs [W, {NUM_JOINTS}] probabilities and labels of one shape, "
                             f"got {prob.shape} and {truth.shape}")
    thresholds = np.full(NUM_JOINTS, THRESHOLD)
    if not len(prob):
        return tuple(float(t) for t in thresholds)
    order = np.argsort(np.abs(CANDIDATES - THRESHOLD), kind="stable")  # nearest 0.5 first wins ties
    for _ in range(SWEEPS):
        changed = False
        for j in range(NUM_JOINTS):
            named = prob >= thresholds
            scores = []
            for t in CANDIDATES[order]:
                named[:, j] = prob[:, j] >= t
                scores.append(mean_f1(truth, named))
            best = float(CANDIDATES[order][int(np.argmax(scores))])
            changed |= best != thresholds[j]
            thresholds[j] = best
        if not changed:
            break
    return tuple(float(t) for t in thresholds)


def apply_thresholds(joint_prob: np.ndarray, thresholds: Sequence[float]) -> np.ndarray:
    """``joint_prob`` [N, 10] mapped per joint so that ``p >= t`` exactly when ``p' >= 0.5``."""
    t = np.asarray(thresholds, dtype=np.float64)
    if t.shape != (NUM_JOINTS,) or not np.all((t > 0) & (t < 1)):
        raise BenchmarkError(f"joint thresholds must be {NUM_JOINTS} values in (0, 1), got {list(thresholds)}")
    p = np.asarray(joint_prob, dtype=np.float64)
    with np.errstate(divide="ignore"):
        shifted = np.log(p) - np.log1p(-p) - (np.log(t) - np.log1p(-t))
    out = 1.0 / (1.0 + np.exp(-shifted))
    # The exact crossing, whatever the rounding of the logits: the decision is p >= t.
    out = np.where(p >= t, np.maximum(out, THRESHOLD), np.minimum(out, np.nextafter(THRESHOLD, 0)))
    return out
