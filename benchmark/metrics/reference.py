"""The input-blind joint reference: the constant joint set with the best F1@N on given labels.

F1@N (docs/metrics.md) names a group when a member's probability reaches ``THRESHOLD``. A predictor
that ignores its input can still always name the same joints, and where one group collides in most
positive windows (the hands on synth_small) that scores far above the 0 of naming nothing. The
``prior`` floor row predicts this set, and ``scripts/joint_reference.py`` reports it per N.
"""
from __future__ import annotations

import itertools

import numpy as np

from benchmark.constants import NUM_JOINTS
from benchmark.metrics.table import RESOLUTIONS, group_any, prf

#: Every constant joint set, smallest first: [2^10, 10] booleans (ties in a search keep the smallest).
CANDIDATES: np.ndarray = np.array(
    [[j in c for j in range(NUM_JOINTS)]
     for r in range(NUM_JOINTS + 1) for c in itertools.combinations(range(NUM_JOINTS), r)]
)


def constant_f1(joint: np.ndarray) -> dict[int, np.ndarray]:
    """F1@N (per window, averaged over windows) of always naming each of ``CANDIDATES``: N -> [C].

    ``joint`` [W, 10] holds the labels of the positive windows, the windows F1@N scores."""
    out = {}
    for n in RESOLUTIONS:
        truth = group_any(joint.astype(bool), n).astype(np.float64)   # [W, G]
        named = group_any(CANDIDATES, n).astype(np.float64)           # [C, G]
        tp = truth @ named.T                                          # [W, C]
        f1 = prf("f1", tp, named.sum(1)[None, :] - tp, truth.sum(1)[:, None] - tp)
        out[n] = f1.mean(0) if len(joint) else np.zeros(len(CANDIDATES))
    return out


def best_constant(joint: np.ndarray, n: int | None = None) -> tuple[int, ...]:
    """The joints of the constant set with the best F1@n (``None``: the mean over every N);
    no joint when ``joint`` has no window."""
    scores = constant_f1(joint)
    score = np.mean([scores[k] for k in RESOLUTIONS], axis=0) if n is None else scores[n]
    return tuple(int(j) for j in np.flatnonzero(CANDIDATES[int(np.argmax(score))]))
