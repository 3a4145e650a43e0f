"""The input-blind joint reference computes F1@N exactly as the scoring does."""
import numpy as np
import pytest

from benchmark.metrics import WindowLabels, WindowPredictions, evaluate
from benchmark.metrics.reference import CANDIDATES, best_constant, constant_f1


def test_constant_f1_matches_the_scored_f1_for_every_candidate_checked():
    rng = np.random.default_rng(0)
    joint = (rng.random((40, 10)) < [0.1, 0.1, 0.1, 0.35, 0.35, 0.1, 0.15, 0.15, 0.05, 0.05]).astype(np.int64)
    joint[0] = 0  # a positive window without a colliding joint scores 0 whatever is named
    labels = WindowLabels(col=np.ones(40, np.int64), joint=joint, sequence=np.arange(40) // 4)
    fast = constant_f1(joint)
    for c in (0, 1, 11, 200, 511, len(CANDIDATES) - 1):
        prob = np.repeat(CANDIDATES[c][None].astype(np.float64), 40, axis=0)
        metrics = evaluate(labels, WindowPredictions(col_prob=np.ones(40), joint_prob=prob), n_boot=0).metrics
        for n in (4, 6, 10):
            assert fast[n][c] == pytest.approx(metrics[f"f1@{n}"].value, abs=1e-12)


def test_best_constant_prefers_the_smaller_set_and_names_nothing_without_windows():
    joint = np.zeros((3, 10), np.int64)
    joint[:, 3] = 1
    assert best_constant(joint) == (3,)
    assert best_constant(joint, 4) == (1,)  # at N = 4 any member names the group: the first smallest set wins
    assert best_constant(np.zeros((0, 10), np.int64)) == ()
    assert len(CANDIDATES) == 2 ** 10 and not CANDIDATES[0].any()
