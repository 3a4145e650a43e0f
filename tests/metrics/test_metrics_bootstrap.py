"""Sequence bootstrap: determinism, coverage of the point estimate, resampling unit, paired test."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import average_precision_score, f1_score, roc_auc_score

from benchmark.errors import BenchmarkError
from benchmark.metrics import (
    WindowLabels,
    WindowPredictions,
    bootstrap_replicates,
    evaluate,
    group_any,
    paired_bootstrap,
)
from benchmark.metrics.bootstrap import percentile_interval, replicate_weights, sequence_codes
from tests.metrics.test_metrics_core import random_case, tiny


def test_fixed_seed_is_deterministic_and_seed_matters() -> None:
    labels, preds = random_case(200, seed=1)
    a = evaluate(labels, preds, n_boot=100, seed=7).metrics
    b = evaluate(labels, preds, n_boot=100, seed=7).metrics
    c = evaluate(labels, preds, n_boot=100, seed=8).metrics
    assert a == b
    assert a["f1@10"] != c["f1@10"]


def test_intervals_contain_the_point_estimate() -> None:
    labels, preds = random_case(400, seed=2)
    metrics = evaluate(labels, preds, n_boot=300, seed=0).metrics
    for name, metric in metrics.items():
        if name == "col_ece":  # ECE is biased upward under resampling; its interval may sit above it
            continue
        assert metric.ci_low <= metric.value <= metric.ci_high, name
        assert metric.ci_low < metric.ci_high, name


def test_weights_are_multinomial_counts_per_sequence() -> None:
    chunks = list(replicate_weights(5, n_boot=70, seed=0))
    weights = np.concatenate(chunks)
    assert weights.shape == (70, 5) and len(chunks) == 2
    assert (weights.sum(axis=1) == 5).all()
    assert np.array_equal(weights, np.round(weights))


def test_windows_of_a_sequence_move_together() -> None:
    """Sequence A: one right window; B: three wrong windows. A resample holds (A,A), (A,B) or (B,B):
    accuracy 1, 1/4 or 0 — never a window-level mixture such as 1/2 or 2/3."""
    labels = WindowLabels(col=np.ones(4, dtype=int), joint=np.zeros((4, 10), dtype=int),
                          sequence=np.array(["A", "B", "B", "B"]))
    preds = WindowPredictions(col_prob=np.array([0.9, 0.1, 0.1, 0.1]), joint_prob=np.zeros((4, 10)))
    reps = bootstrap_replicates(labels, preds, n_boot=200, seed=0)["col_acc"]
    assert set(np.round(reps, 12)) == {0.0, 0.25, 1.0}


def test_sequence_codes_ignore_row_order() -> None:
    codes, n = sequence_codes(np.array(["b", "a", "b", "c"]))
    assert n == 3 and codes.tolist() == [1, 0, 1, 2]


def _expanded(labels: WindowLabels, preds: WindowPredictions, weights: np.ndarray) -> np.ndarray:
    codes, _ = sequence_codes(labels.sequence)
    return np.repeat(np.arange(len(labels.col)), weights[codes].astype(int))


@pytest.mark.parametrize("distinct", [False, True])
def test_replicates_equal_sklearn_on_the_resampled_windows(distinct: bool) -> None:
    """Replicate b == the metric on the windows of replicate b's sequences, repeated by their counts.
    With ≤1000 distinct scores the rank metrics are exact; beyond that, quantile bins (tolerance)."""
    labels, preds = random_case(1500 if distinct else 300, seed=4, distinct=distinct)
    reps = bootstrap_replicates(labels, preds, n_boot=3, seed=5)
    weights = next(replicate_weights(len(np.unique(labels.sequence)), n_boot=3, seed=5))
    tol = 2e-3 if distinct else 1e-9
    for b in range(3):
        rows = _expanded(labels, preds, weights[b])
        y, p = labels.col[rows], preds.col_prob[rows]
        assert reps["col_auroc"][b] == pytest.approx(roc_auc_score(y, p), abs=tol)
        assert reps["col_ap"][b] == pytest.approx(average_precision_score(y, p), abs=tol)
        assert reps["col_acc"][b] == pytest.approx(np.mean((p >= 0.5) == y), abs=1e-6)
        pos = y == 1
        truth = group_any(labels.joint[rows][pos].astype(bool), 6)
        guess = group_any(preds.joint_prob[rows][pos] >= 0.5, 6)
        assert reps["f1@6"][b] == pytest.approx(f1_score(truth, guess, average="samples", zero_division=0), abs=1e-6)
        assert reps["f1@6_macro"][b] == pytest.approx(f1_score(truth, guess, average="macro", zero_division=0),
                                                      abs=1e-6)


def test_undefined_replicates_are_dropped() -> None:
    assert percentile_interval(np.array([np.nan, np.nan])) is None
    assert percentile_interval(np.array([np.nan, 0.5, 0.5])) == (0.5, 0.5)


def test_paired_bootstrap() -> None:
    labels, preds = random_case(400, seed=6)
    same = paired_bootstrap(labels, preds, preds, metrics=["f1@10"], n_boot=100, seed=0)["f1@10"]
    assert same == {"diff": 0.0, "ci_low": 0.0, "ci_high": 0.0, "p_value": 1.0}
    worse = WindowPredictions(col_prob=1 - preds.col_prob, joint_prob=preds.joint_prob)
    result = paired_bootstrap(labels, preds, worse, metrics=["col_auroc"], n_boot=200, seed=0)["col_auroc"]
    assert result["diff"] > 0.2
    assert result["ci_low"] <= result["diff"] <= result["ci_high"] and result["ci_low"] > 0
    assert result["p_value"] == pytest.approx(1 / 201)


def test_paired_bootstrap_errors() -> None:
    labels, preds = tiny()
    with pytest.raises(BenchmarkError, match="unknown metric 'f1@11'.*Did you mean 'f1@10'"):
        paired_bootstrap(labels, preds, preds, metrics=["f1@4", "f1@11"])
    with pytest.raises(BenchmarkError, match="n_boot >= 1, got 0"):
        paired_bootstrap(labels, preds, preds, metrics=["f1@4"], n_boot=0)
    neg = WindowLabels(col=np.zeros(4, dtype=int), joint=labels.joint * 0, sequence=labels.sequence)
    with pytest.raises(BenchmarkError, match="'f1@4' is undefined on these windows"):
        paired_bootstrap(neg, preds, preds, metrics=["col_acc", "f1@4"], n_boot=10)
    empty = WindowLabels(col=np.zeros(0), joint=np.zeros((0, 10)), sequence=np.array([], dtype=str))
    nothing = WindowPredictions(col_prob=np.zeros(0), joint_prob=np.zeros((0, 10)))
    with pytest.raises(BenchmarkError, match="no windows"):
        paired_bootstrap(empty, nothing, nothing, metrics=["col_acc"], n_boot=10)
    with pytest.raises(BenchmarkError, match="empty prediction set"):
        bootstrap_replicates(empty, nothing)


def test_paired_bootstrap_undefined_in_every_replicate() -> None:
    """Sequence A holds the positive, B the negative; seed 0's single replicate draws B twice,
    which has no positive window, so AUROC is undefined there."""
    labels = WindowLabels(col=np.array([1, 0]), joint=np.zeros((2, 10), dtype=int), sequence=np.array(["A", "B"]))
    preds = WindowPredictions(col_prob=np.array([0.8, 0.3]), joint_prob=np.zeros((2, 10)))
    assert next(replicate_weights(2, n_boot=1, seed=0)).tolist() == [[0.0, 2.0]]
    with pytest.raises(BenchmarkError, match="undefined in every bootstrap replicate"):
        paired_bootstrap(labels, preds, preds, metrics=["col_auroc"], n_boot=1, seed=0)


def test_paired_bootstrap_of_several_metrics_equals_one_at_a_time() -> None:
    """One pass over one weight stream gives exactly what a call per metric gives."""
    labels, preds = random_case(300, seed=8)
    other = WindowPredictions(col_prob=np.clip(preds.col_prob + 0.1, 0, 1), joint_prob=preds.joint_prob[::-1].copy())
    names = ["col_acc", "f1@4", "f1@6", "f1@10", "col_auroc"]
    together = paired_bootstrap(labels, preds, other, metrics=names, n_boot=70, seed=3)
    assert list(together) == names
    for name in names:
        assert together[name] == paired_bootstrap(labels, preds, other, metrics=[name], n_boot=70, seed=3)[name]
    assert (paired_bootstrap(labels, preds, other, metrics="col_acc", n_boot=70, seed=3)
            == {"col_acc": together["col_acc"]})


def test_scene_bootstrap_draws_whole_scenes_then_sequences_within_them() -> None:
    """unit=scene: every replicate's weights come from drawn scenes; a scene not drawn weighs 0 in all
    its sequences, and each drawn copy of a scene brings as many sequence draws as it has sequences."""
    from benchmark.metrics.bootstrap import replicate_weights

    clusters = np.array([0, 0, 0, 1, 1, 2])               # 3 scenes holding 3, 2 and 1 sequences
    for chunk in replicate_weights(6, n_boot=200, seed=3, clusters=clusters):
        for row in chunk:
            per_scene = np.array([row[clusters == c].sum() for c in range(3)])
            sizes = np.array([3, 2, 1])
            assert np.allclose(per_scene % sizes, 0)      # whole multiples of a scene's size
            copies = per_scene / sizes
            assert copies.sum() == 3                       # as many scene draws as scenes
    sequence_stream = next(replicate_weights(6, n_boot=4, seed=3))
    assert not np.array_equal(sequence_stream, next(replicate_weights(6, n_boot=4, seed=3, clusters=clusters)))


def test_scene_intervals_are_wider_when_scenes_differ() -> None:
    """Sequences of one scene alike, scenes unlike: resampling sequences as if independent understates
    the spread that a new set of scenes would show."""
    from benchmark.metrics import WindowLabels, WindowPredictions, evaluate

    rng = np.random.default_rng(0)
    scenes, per_scene = 8, 20
    scene = np.repeat(np.arange(scenes), per_scene)
    hard = np.repeat(rng.random(scenes) < 0.5, per_scene)            # half the scenes fool the model
    col = rng.integers(0, 2, size=scene.size)
    prob = np.where(hard, 1 - col, col) * 0.8 + 0.1
    joint = np.zeros((scene.size, 10), dtype=np.int64)
    base = {"col": col, "joint": joint, "sequence": np.array([f"s{i:03d}" for i in range(scene.size)])}
    preds = WindowPredictions(col_prob=prob, joint_prob=np.full((scene.size, 10), 0.1))
    by_sequence = evaluate(WindowLabels(**base), preds, n_boot=400, seed=0).metrics["col_acc"]
    by_scene = evaluate(WindowLabels(**base, cluster=scene.astype(str)), preds, n_boot=400, seed=0).metrics["col_acc"]
    assert by_scene.value == by_sequence.value
    assert (by_scene.ci_high - by_scene.ci_low) > 2 * (by_sequence.ci_high - by_sequence.ci_low)


def test_ratio_interval_drops_replicates_with_an_empty_denominator():
    from benchmark.metrics.bootstrap import ratio_interval

    # replicate 1 draws only sequence 1 (denominator 0: undefined), replicate 2 only sequence 0
    weights = [np.array([[0.0, 2.0], [2.0, 0.0]], np.float32)]
    assert ratio_interval(weights, np.array([1.0, 0.0]), np.array([1.0, 0.0])) == (1.0, 1.0)
    assert ratio_interval([np.array([[0.0, 2.0]], np.float32)], np.array([1.0, 0.0]), np.array([1.0, 0.0])) is None
    assert ratio_interval([], np.array([1.0]), np.array([1.0])) is None
