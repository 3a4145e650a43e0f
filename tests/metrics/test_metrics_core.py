"""Hand-computed metric values on tiny examples, cross-checks with scikit-learn, edge cases."""
from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.metrics import (
    average_precision_score,
    brier_score_loss,
    precision_recall_fscore_support,
    roc_auc_score,
)

from benchmark.errors import BenchmarkError
from benchmark.metrics import (
    KLTerms,
    WindowLabels,
    WindowPredictions,
    evaluate,
    group_any,
    kl_terms,
    metric_names,
)

HEAD, TORSO, L_HAND, R_HAND, L_FOOT = 5, 0, 3, 4, 8


def _joints(*members: int) -> list[int]:
    return [1 if j in members else 0 for j in range(10)]


def _probs(high: dict[int, float], low: float = 0.1) -> list[float]:
    return [high.get(j, low) for j in range(10)]


def tiny() -> tuple[WindowLabels, WindowPredictions]:
    """Four windows in three sequences (A, A, B, C).

    w0 A col=1 truth {head, left_hand}  pred col .9, joints {head .8, right_hand .7}
    w1 A col=1 truth {torso}            pred col .4, joints {torso .6, left_foot .9}
    w2 B col=0                          pred col .2, every joint .9 (ignored: negative window)
    w3 C col=0                          pred col .7, every joint 0
    """
    labels = WindowLabels(
        col=np.array([1, 1, 0, 0]),
        joint=np.array([_joints(HEAD, L_HAND), _joints(TORSO), _joints(), _joints()]),
        sequence=np.array(["A", "A", "B", "C"]),
    )
    preds = WindowPredictions(
        col_prob=np.array([0.9, 0.4, 0.2, 0.7]),
        joint_prob=np.array(
            [_probs({HEAD: 0.8, R_HAND: 0.7}), _probs({TORSO: 0.6, L_FOOT: 0.9}), [0.9] * 10, [0.0] * 10]
        ),
    )
    return labels, preds


def test_metric_names_cover_every_family() -> None:
    names = metric_names(kl=True)
    assert names[0] == "col_acc" and names[-2:] == ("kl", "gated_kl")
    assert {"f1@4", "prec@6_micro", "rec@10_macro", "col_auroc", "col_ap", "col_ece", "col_brier"} <= set(names)
    assert {f"gated_{k}@{n}" for k in ("prec", "rec", "f1") for n in (4, 6, 10)} <= set(names)
    assert "kl" not in metric_names(kl=False) and "gated_kl" not in metric_names(kl=False)


def test_hand_computed_values() -> None:
    labels, preds = tiny()
    m = {k: v.value for k, v in evaluate(labels, preds, n_boot=0).metrics.items() if v is not None}
    expected = {
        # decisions 1,0,0,1 vs truth 1,1,0,0: w0 and w2 right -> 2/4
        "col_acc": 0.5,
        # @10: w0 tp1 (head) fp1 (right_hand) fn1 (left_hand) -> P=R=F=.5
        #      w1 tp1 (torso) fp1 (left_foot) fn0 -> P=.5 R=1 F=2/3
        "prec@10": 0.5, "rec@10": 0.75, "f1@10": (0.5 + 2 / 3) / 2,
        # micro @10: TP2 FP2 FN1
        "prec@10_micro": 0.5, "rec@10_micro": 2 / 3, "f1@10_micro": 4 / 7,
        # macro @10: torso and head perfect, every other joint 0 -> 2/10
        "prec@10_macro": 0.2, "rec@10_macro": 0.2, "f1@10_macro": 0.2,
        # @6: left_hand -> [left_hand, left_elbow], right_hand -> [right_hand, right_elbow]: same counts as @10
        "prec@6": 0.5, "rec@6": 0.75, "f1@6": (0.5 + 2 / 3) / 2,
        "prec@6_micro": 0.5, "rec@6_micro": 2 / 3, "f1@6_micro": 4 / 7,
        # macro @6: head, torso perfect; right arm fp, left arm fn, left leg fp, right leg empty -> 2/6
        "prec@6_macro": 1 / 3, "rec@6_macro": 1 / 3, "f1@6_macro": 1 / 3,
        # @4: both hands fall into [arms] -> w0 tp2 fp0 fn0 (P=R=F=1); w1 torso tp, legs fp (P=.5 R=1 F=2/3)
        "prec@4": 0.75, "rec@4": 1.0, "f1@4": (1 + 2 / 3) / 2,
        "prec@4_micro": 0.75, "rec@4_micro": 1.0, "f1@4_micro": 6 / 7,
        # macro @4: head, torso, arms perfect; legs fp -> 3/4
        "prec@4_macro": 0.75, "rec@4_macro": 0.75, "f1@4_macro": 0.75,
        # Brier: (.01 + .36 + .04 + .49) / 4
        "col_brier": 0.225,
        # ECE: one window per bin; |1-.9| + |1-.4| + |0-.2| + |0-.7| = 1.6, / 4
        "col_ece": 0.4,
        # AUROC: pairs (.9>.2, .9>.7, .4>.2, .4<.7) -> 3/4
        "col_auroc": 0.75,
        # AP: ranking .9+ .7- .4+ .2-: precisions at the positives 1 and 2/3
        "col_ap": 5 / 6,
        # gated: w0 fires (.9) and keeps its values, w1 (.4) predicts no joint: P = R = F1 = 0
        "gated_prec@10": 0.25, "gated_rec@10": 0.25, "gated_f1@10": 0.25,
        "gated_prec@6": 0.25, "gated_rec@6": 0.25, "gated_f1@6": 0.25,
        "gated_prec@4": 0.5, "gated_rec@4": 0.5, "gated_f1@4": 0.5,
    }
    assert set(m) == set(expected)
    for name, value in expected.items():
        assert m[name] == pytest.approx(value, abs=1e-12), name


def test_groups_are_unions_of_members() -> None:
    joint = np.array([_joints(L_HAND), _joints(9), _joints()], dtype=bool)
    assert group_any(joint, 4).tolist() == [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]]
    assert group_any(joint, 6).tolist() == [[0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0], [0] * 6]
    assert group_any(joint, 10).tolist() == joint.tolist()


def test_kl_terms_hand_computed() -> None:
    """w0: map0 target [1,0,0,0] vs [.5,.5,0,0] -> log 2; map1 empty target, not counted.
    w1: map0 identical maps -> ~0; map1 invalid, not counted."""
    target = np.zeros((2, 1, 2, 2, 2))
    pred = np.full((2, 1, 2, 2, 2), 0.25)
    target[0, 0, 0] = [[1, 0], [0, 0]]
    pred[0, 0, 0] = [[0.5, 0.5], [0, 0]]
    target[1, 0, 0] = [[0.5, 0.5], [0, 0]]
    pred[1, 0, 0] = [[0.5, 0.5], [0, 0]]
    target[1, 0, 1] = [[0, 0], [0, 1]]
    valid = np.array([[[True, True]], [[True, False]]])
    terms = kl_terms(target, pred, valid)
    assert terms.count.tolist() == [1, 1]
    assert terms.sum == pytest.approx([math.log(2), 0.0], abs=1e-6)
    # the uniform map (1/4 per pixel) on the same maps: [1,0,0,0] -> log 4; [.5,.5,0,0] -> log 2
    assert terms.uniform == pytest.approx([math.log(4), math.log(2)], abs=1e-6)
    labels, preds = tiny()
    with_kl = WindowPredictions(
        col_prob=preds.col_prob[:2], joint_prob=preds.joint_prob[:2], kl=terms
    )
    small = WindowLabels(col=labels.col[:2], joint=labels.joint[:2], sequence=labels.sequence[:2])
    scores = evaluate(small, with_kl, n_boot=0)
    assert scores.metrics["kl"].value == pytest.approx(math.log(2) / 2, abs=1e-6)
    # gated: w0 fires (col .9) and keeps log 2; w1 (col .4) shows no map and scores the uniform map's log 2
    assert scores.metrics["gated_kl"].value == pytest.approx(math.log(2), abs=1e-6)
    assert scores.counts["valid_maps"] == 2


def test_kl_absent_without_valid_maps_and_shape_errors() -> None:
    labels, preds = tiny()
    empty = KLTerms(sum=np.zeros(4), count=np.zeros(4, dtype=np.int64), uniform=np.zeros(4))
    scores = evaluate(labels, WindowPredictions(col_prob=preds.col_prob, joint_prob=preds.joint_prob, kl=empty),
                      n_boot=0)
    assert scores.metrics["kl"] is None and scores.metrics["gated_kl"] is None
    with pytest.raises(BenchmarkError, match=r"\[N, V, T, H, W\]"):
        kl_terms(np.zeros((1, 1, 1, 2, 2)), np.zeros((1, 1, 1, 2, 3)), np.ones((1, 1, 1)))
    with pytest.raises(BenchmarkError, match="valid mask"):
        kl_terms(np.zeros((1, 1, 1, 2, 2)), np.zeros((1, 1, 1, 2, 2)), np.ones((1, 2)))
    with pytest.raises(BenchmarkError, match="KLTerms need 1-D sum, count and uniform of equal length"):
        KLTerms(sum=np.zeros(2), count=np.zeros(3), uniform=np.zeros(2))
    with pytest.raises(BenchmarkError, match="KLTerms need"):
        KLTerms(sum=np.zeros(2), count=np.zeros(2), uniform=np.zeros(3))
    with pytest.raises(BenchmarkError, match="KL terms cover 1 windows"):
        evaluate(labels, WindowPredictions(col_prob=preds.col_prob, joint_prob=preds.joint_prob,
                                           kl=KLTerms(sum=empty.sum[:1], count=empty.count[:1],
                                                      uniform=empty.uniform[:1])))


def test_all_negative_split_leaves_positive_metrics_absent() -> None:
    labels, preds = tiny()
    neg = WindowLabels(col=np.zeros(4, dtype=int), joint=np.zeros((4, 10), dtype=int), sequence=labels.sequence)
    metrics = evaluate(neg, preds, n_boot=20).metrics
    for name in metric_names(kl=False):
        if "@" in name or name in ("col_auroc", "col_ap"):
            assert metrics[name] is None, name
    # decisions 1,0,0,1 against all-negative truth -> 2/4
    assert metrics["col_acc"].value == 0.5
    assert metrics["col_brier"].value == pytest.approx((0.81 + 0.16 + 0.04 + 0.49) / 4)


def test_empty_predictions() -> None:
    labels = WindowLabels(col=np.zeros(0), joint=np.zeros((0, 10)), sequence=np.array([], dtype=str))
    preds = WindowPredictions(col_prob=np.zeros(0), joint_prob=np.zeros((0, 10)))
    scores = evaluate(labels, preds)
    assert all(v is None for v in scores.metrics.values())
    assert scores.counts == {"windows": 0, "positive_windows": 0, "sequences": 0, "valid_maps": 0}


def test_shape_errors() -> None:
    labels, preds = tiny()
    with pytest.raises(BenchmarkError, match="labels need"):
        WindowLabels(col=np.zeros(2), joint=np.zeros((2, 9)), sequence=np.zeros(2))
    with pytest.raises(BenchmarkError, match="predictions need"):
        evaluate(labels, WindowPredictions(col_prob=np.zeros(3), joint_prob=np.zeros((3, 10))))


def random_case(n: int, seed: int, *, distinct: bool = False) -> tuple[WindowLabels, WindowPredictions]:
    rng = np.random.default_rng(seed)
    col = (rng.random(n) < 0.4).astype(int)
    joint = ((rng.random((n, 10)) < 0.25) & col[:, None].astype(bool)).astype(int)
    raw = np.clip(0.35 * col + 0.65 * rng.random(n), 0, 1)
    col_prob = raw if distinct else raw.round(2)
    joint_prob = np.clip(0.3 * joint + 0.7 * rng.random((n, 10)), 0, 1)
    sequence = np.repeat(np.arange(n), rng.integers(1, 5, size=n))[:n].astype(str)
    return (WindowLabels(col=col, joint=joint, sequence=sequence),
            WindowPredictions(col_prob=col_prob, joint_prob=joint_prob))


def test_point_estimates_match_sklearn() -> None:
    labels, preds = random_case(300, seed=3)
    m = evaluate(labels, preds, n_boot=0).metrics
    pos = labels.col == 1
    for n in (4, 6, 10):
        truth = group_any(labels.joint[pos].astype(bool), n)
        guess = group_any(preds.joint_prob[pos] >= 0.5, n)
        for average, suffix in (("samples", ""), ("micro", "_micro"), ("macro", "_macro")):
            p, r, f, _ = precision_recall_fscore_support(truth, guess, average=average, zero_division=0)
            assert m[f"prec@{n}{suffix}"].value == pytest.approx(p)
            assert m[f"rec@{n}{suffix}"].value == pytest.approx(r)
            assert m[f"f1@{n}{suffix}"].value == pytest.approx(f)
    assert m["col_auroc"].value == pytest.approx(roc_auc_score(labels.col, preds.col_prob))
    assert m["col_ap"].value == pytest.approx(average_precision_score(labels.col, preds.col_prob))
    assert m["col_brier"].value == pytest.approx(brier_score_loss(labels.col, preds.col_prob))
    assert m["col_acc"].value == pytest.approx(np.mean((preds.col_prob >= 0.5) == labels.col))


def test_gated_point_estimates_match_sklearn_on_gated_predictions() -> None:
    """Gated P/R/F1 = scikit-learn's samples average over positives after zeroing the joints of
    every window whose col_prob is below 0.5 (the deployment reading)."""
    labels, preds = random_case(400, seed=11)
    m = evaluate(labels, preds, n_boot=0).metrics
    pos = labels.col == 1
    fired = preds.col_prob[pos] >= 0.5
    assert 0 < fired.sum() < pos.sum()  # both kinds of positive window occur
    for n in (4, 6, 10):
        truth = group_any(labels.joint[pos].astype(bool), n)
        guess = group_any(preds.joint_prob[pos] >= 0.5, n) & fired[:, None]
        p, r, f, _ = precision_recall_fscore_support(truth, guess, average="samples", zero_division=0)
        assert m[f"gated_prec@{n}"].value == pytest.approx(p)
        assert m[f"gated_rec@{n}"].value == pytest.approx(r)
        assert m[f"gated_f1@{n}"].value == pytest.approx(f)
        for kind in ("prec", "rec", "f1"):
            assert m[f"gated_{kind}@{n}"].value <= m[f"{kind}@{n}"].value


def _with_kl(preds: WindowPredictions, labels: WindowLabels, col_prob: np.ndarray) -> WindowPredictions:
    rng = np.random.default_rng(0)
    n = len(labels.col)
    count = labels.col * 2
    return WindowPredictions(col_prob=col_prob, joint_prob=preds.joint_prob,
                             kl=KLTerms(sum=rng.random(n) * count, count=count, uniform=3.0 * count))


def test_gated_kl_between_never_and_always_firing() -> None:
    """A model that always fires is scored as ungated; one that never fires scores the uniform map's KL
    (3 nats per map here) and 0 on every gated P/R/F1; intervals are drawn for the gated metrics too."""
    labels, preds = random_case(300, seed=5)
    always = evaluate(labels, _with_kl(preds, labels, np.ones(300)), n_boot=50).metrics
    assert always["gated_kl"] == always["kl"]
    for n in (4, 6, 10):
        assert always[f"gated_f1@{n}"].value == pytest.approx(always[f"f1@{n}"].value)
    never = evaluate(labels, _with_kl(preds, labels, np.zeros(300)), n_boot=50).metrics
    assert never["gated_kl"].value == pytest.approx(3.0) and never["kl"].value < 1.0
    assert never["gated_f1@4"].value == 0.0 and never["gated_prec@10"].ci_high == 0.0
    mixed = evaluate(labels, _with_kl(preds, labels, preds.col_prob), n_boot=50).metrics["gated_kl"]
    assert never["kl"].value < mixed.value < 3.0 and mixed.ci_low <= mixed.value <= mixed.ci_high


@pytest.mark.parametrize("seed", range(6))
def test_ap_from_the_stored_curve_is_sklearns_bit_for_bit(seed: int) -> None:
    """AP comes from the one PR curve evaluate also stores; it must equal sklearn's exactly (ties too)."""
    labels, preds = random_case(50 + 150 * seed, seed=seed, distinct=seed % 2 == 1)
    assert (evaluate(labels, preds, n_boot=0).metrics["col_ap"].value
            == average_precision_score(labels.col, preds.col_prob))
    every = WindowLabels(col=np.ones(5, dtype=int), joint=np.zeros((5, 10), dtype=int),
                         sequence=np.array(list("aabbc")))
    flat = WindowPredictions(col_prob=np.full(5, 0.3), joint_prob=np.zeros((5, 10)))
    assert evaluate(every, flat, n_boot=0).metrics["col_ap"].value == average_precision_score(every.col, flat.col_prob)
