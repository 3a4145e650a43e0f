"""Every metric of docs/spec.md §3 with sequence-resampled bootstrap intervals.

Each metric is a function of *per-sequence sums* of per-window quantities (correct
decisions, per-window P/R/F1 on positives, per-group TP/FP/FN, squared errors, calibration
gaps, KL sums, score histograms). The point estimate applies the function to the total
sums; a bootstrap replicate applies the same function to ``weights @ sums``. One code path
for both keeps them consistent, and no replicate touches individual windows.

Conventions (also in docs/metrics.md):

- Metrics "over positives" (P/R/F1@N in all averages) are ``None`` when the split has no
  positive window; inside a computable metric a 0/0 is 0 (scikit-learn's
  ``zero_division=0``).
- Gated metrics (``gated_prec@N`` … ``gated_kl``) score what a deployment shows: a window
  whose ``col_prob`` is below the threshold predicts no joint and no map. Over the same
  windows and maps as their headline versions; a gated-off map scores the uniform map's KL.
- ECE: 15 equal-width bins of ``col_prob`` (bin ``min(floor(15 p), 14)``),
  ``Σ_b n_b/N · |mean(col)_b − mean(col_prob)_b|`` (positive-class reliability, the binary
  form of the reliability diagram).
- AUROC/AP point estimates are scikit-learn's on the raw scores (AP as scikit-learn's step
  integral of the one precision-recall curve that is also stored for plots). Their replicates use
  per-sequence score histograms: exact when the scores take at most ``RANK_BINS`` distinct
  values, otherwise over ``RANK_BINS`` quantile bins (pairs inside one bin count as ties), a
  resolution far finer than any interval width.
- The replicate products are skinny, memory-bound matrix products: they run on one BLAS
  thread, because multi-threaded OpenBLAS spin-waits and slows ~10x on a busy machine.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import cached_property, partial
from typing import Any

import numpy as np
import scipy.sparse as sp
from sklearn.metrics import precision_recall_curve, roc_auc_score
from threadpoolctl import threadpool_limits

from benchmark.constants import GROUPS, NUM_JOINTS
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.metrics.bootstrap import percentile_interval, replicate_weights, sequence_codes
from benchmark.metrics.kl import KLTerms

THRESHOLD = 0.5
ECE_BINS = 15
RANK_BINS = 1000
RESOLUTIONS: tuple[int, ...] = (4, 6, 10)
#: At most this many points of the stored precision-recall curve.
PR_POINTS = 200
#: Name prefix of the secondary metrics gated by the predicted collision.
GATED = "gated_"


@dataclass(frozen=True, kw_only=True)
class MetricValue:
    """A point estimate with its 95 % bootstrap interval (None when no replicate was drawn)."""

    value: float
    ci_low: float | None = None
    ci_high: float | None = None

    def to_dict(self) -> dict[str, float | None]:
        return asdict(self)


@dataclass(frozen=True, kw_only=True)
class WindowLabels:
    """Ground truth per window: ``col`` [N] in {0,1}, ``joint`` [N, 10] in {0,1}, ``sequence`` [N] ids."""

    col: np.ndarray
    joint: np.ndarray
    sequence: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.col)
        if self.col.ndim != 1 or self.joint.shape != (n, NUM_JOINTS) or self.sequence.shape != (n,):
            raise BenchmarkError(
                f"labels need col [N], joint [N, {NUM_JOINTS}], sequence [N]; got "
                f"{self.col.shape}, {self.joint.shape}, {self.sequence.shape}"
            )


@dataclass(frozen=True, kw_only=True)
class WindowPredictions:
    """Predictions per window, in the labels' order; ``kl`` from :func:`kl_terms` when maps were scored."""

    col_prob: np.ndarray
    joint_prob: np.ndarray
    kl: KLTerms | None = None

    def check_against(self, labels: WindowLabels) -> None:
        n = len(labels.col)
        if self.col_prob.shape != (n,) or self.joint_prob.shape != (n, NUM_JOINTS):
            raise BenchmarkError(
                f"predictions need col_prob [{n}] and joint_prob [{n}, {NUM_JOINTS}] to match the labels; "
                f"got {self.col_prob.shape} and {self.joint_prob.shape}"
            )
        if self.kl is not None and len(self.kl) != n:
            raise BenchmarkError(f"KL terms cover {len(self.kl)} windows, labels have {n}")


@dataclass(frozen=True, kw_only=True)
class Scores:
    """What result.json stores: metrics (None = undefined on this split), counts and curves."""

    metrics: dict[str, MetricValue | None]
    counts: dict[str, int]
    curves: dict[str, Any] = field(default_factory=dict)
    #: Each metric's bootstrap replicates ([n_boot], NaN = undefined there); empty without replicates.
    replicates: dict[str, np.ndarray] = field(default_factory=dict)


def metric_names(*, kl: bool) -> tuple[str, ...]:
    """All metric names in report order (``kl`` and ``gated_kl`` only when heatmaps were scored)."""
    names = ["col_acc"]
    for average in ("", "_micro", "_macro"):
        names += [f"{kind}@{n}{average}" for n in RESOLUTIONS for kind in ("prec", "rec", "f1")]
    names += ["col_auroc", "col_ap", "col_ece", "col_brier"]
    names += [f"{GATED}{kind}@{n}" for n in RESOLUTIONS for kind in ("prec", "rec", "f1")]
    return tuple(names + ["kl", f"{GATED}kl"] if kl else names)


def group_any(joint: np.ndarray, n_groups: int) -> np.ndarray:
    """[N, 10] booleans -> [N, G]: a group is positive when any member joint is."""
    columns = np.ascontiguousarray(joint.T)
    return np.stack([np.logical_or.reduce(columns[list(members)], axis=0) for members in GROUPS[n_groups]], axis=1)


def calibration_bins(prob: np.ndarray) -> np.ndarray:
    """Equal-width bin of each probability; 1.0 falls into the last bin."""
    return np.minimum((prob * ECE_BINS).astype(np.intp), ECE_BINS - 1)


def _div(num: np.ndarray, den: np.ndarray, *, zero: float = np.nan) -> np.ndarray:
    """num/den, with ``zero`` where den == 0 (NaN marks an undefined replicate)."""
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), zero)


def _prf(kind: str, tp: np.ndarray, fp: np.ndarray, fn: np.ndarray) -> np.ndarray:
    """Precision, recall or F1 from counts, 0 on 0/0 (``zero_division=0``)."""
    if kind == "prec":
        return _div(tp, tp + fp, zero=0.0)
    if kind == "rec":
        return _div(tp, tp + fn, zero=0.0)
    return _div(2 * tp, 2 * tp + fp + fn, zero=0.0)


View = Callable[[str], np.ndarray]


def _samples(view: View, *, n: int, kind: str, prefix: str = "") -> np.ndarray:
    return _div(view(f"{prefix}{kind}@{n}"), view("pos"))


def _micro(view: View, *, n: int, kind: str) -> np.ndarray:
    tp, fp, fn = (view(f"{c}@{n}").sum(axis=-1) for c in ("tp", "fp", "fn"))
    return np.where(view("pos") > 0, _prf(kind, tp, fp, fn), np.nan)


def _macro(view: View, *, n: int, kind: str) -> np.ndarray:
    tp, fp, fn = (view(f"{c}@{n}") for c in ("tp", "fp", "fn"))
    return np.where(view("pos") > 0, _prf(kind, tp, fp, fn).mean(axis=-1), np.nan)


def _statistics(*, kl: bool) -> dict[str, Callable[[View], np.ndarray]]:
    """Metric name -> function of (resampled) sums; vectorised over a leading replicate axis."""
    stats: dict[str, Callable[[View], np.ndarray]] = {
        "col_acc": lambda v: _div(v("correct"), v("n")),
        "col_ece": lambda v: _div(np.abs(v("ece_gap")).sum(axis=-1), v("n")),
        "col_brier": lambda v: _div(v("sq_err"), v("n")),
    }
    for n in RESOLUTIONS:
        for kind in ("prec", "rec", "f1"):
            stats[f"{kind}@{n}"] = partial(_samples, n=n, kind=kind)
            stats[f"{kind}@{n}_micro"] = partial(_micro, n=n, kind=kind)
            stats[f"{kind}@{n}_macro"] = partial(_macro, n=n, kind=kind)
            stats[f"{GATED}{kind}@{n}"] = partial(_samples, n=n, kind=kind, prefix=GATED)
    if kl:
        stats["kl"] = lambda v: _div(v("kl_sum"), v("kl_count"))
        stats[f"{GATED}kl"] = lambda v: _div(v("gated_kl_sum"), v("kl_count"))
    return stats


def _auroc_from_hist(pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
    """Mann-Whitney AUROC from [B, K] class histograms over ascending score bins (ties = ½)."""
    below = np.cumsum(neg, axis=-1) - neg
    return _div((pos * (below + 0.5 * neg)).sum(axis=-1), pos.sum(axis=-1) * neg.sum(axis=-1))


def _ap_from_hist(pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
    """Step-wise average precision (scikit-learn's definition) from [B, K] class histograms."""
    pos_desc, neg_desc = pos[..., ::-1], neg[..., ::-1]
    tp, fp = np.cumsum(pos_desc, axis=-1), np.cumsum(neg_desc, axis=-1)
    return _div((pos_desc * _div(tp, tp + fp, zero=0.0)).sum(axis=-1), pos.sum(axis=-1))


def _rank_bins(scores: np.ndarray) -> tuple[np.ndarray, int]:
    """Order-preserving score bins: the distinct values if few, else quantile bins."""
    distinct = np.unique(scores)
    if len(distinct) <= RANK_BINS:
        return np.searchsorted(distinct, scores), len(distinct)
    edges = np.unique(np.quantile(scores, np.linspace(0, 1, RANK_BINS + 1)[1:-1]))
    return np.searchsorted(edges, scores, side="right"), len(edges) + 1


class _SequenceSums:
    """Per-sequence sums [S, m] of everything the metrics need, plus score histograms."""

    def __init__(self, labels: WindowLabels, preds: WindowPredictions, codes: np.ndarray, n_seq: int) -> None:
        # Windows are put in sequence order once, so per-sequence sums are contiguous reductions.
        order = np.argsort(codes, kind="stable")
        self._codes, self._n_seq = codes[order], n_seq
        self._starts = np.flatnonzero(np.r_[True, self._codes[1:] != self._codes[:-1]])
        self._blocks: list[np.ndarray] = []
        self._slices: dict[str, tuple[slice, bool]] = {}
        y = labels.col[order].astype(bool)
        p = preds.col_prob[order].astype(np.float64)
        n = len(y)
        codes = self._codes
        self._add("n", np.ones(n))
        self._add("pos", y.astype(np.float64))
        self._add("correct", ((p >= THRESHOLD) == y).astype(np.float64))
        self._add("sq_err", (p - y) ** 2)
        self._add_binned("ece_gap", calibration_bins(p), ECE_BINS, y - p)
        joint_true = labels.joint[order].astype(bool) & y[:, None]
        joint_pred = preds.joint_prob[order] >= THRESHOLD
        # A positive window whose gate stays closed predicts no group: tp = fp = 0, so its
        # P, R and F1 are 0 (0/0 = 0); an open gate leaves them as they are.
        gate_open = y & (p >= THRESHOLD)
        for res in RESOLUTIONS:
            truth, guess = group_any(joint_true, res), group_any(joint_pred, res) & y[:, None]
            tp, fp, fn = truth & guess, guess & ~truth, truth & ~guess
            for name, block in (("tp", tp), ("fp", fp), ("fn", fn)):
                self._add(f"{name}@{res}", block)
            counts = [c.sum(axis=1).astype(np.float64) for c in (tp, fp, fn)]
            for kind in ("prec", "rec", "f1"):
                per_window = _prf(kind, *counts)
                self._add(f"{kind}@{res}", per_window * y)
                self._add(f"{GATED}{kind}@{res}", per_window * gate_open)
        self.has_kl = preds.kl is not None
        if preds.kl is not None:
            kl_sum = preds.kl.sum[order]
            self._add("kl_sum", kl_sum)
            self._add("kl_count", preds.kl.count[order])
            self._add("gated_kl_sum", np.where(p >= THRESHOLD, kl_sum, preds.kl.uniform[order]))
        self._matrix = np.concatenate(self._blocks, axis=1)
        self._matrix32 = self._matrix.astype(np.float32)
        self._stats = _statistics(kl=self.has_kl)
        self.names = metric_names(kl=self.has_kl)
        self._y, self._p = y, p
        bins, k = _rank_bins(p)
        self._rank_k = k
        # [2K, S] in CSC form: the product walks sequences in order, reading weight rows sequentially.
        self._hist = sp.csr_matrix(
            (np.ones(n, dtype=np.float32), (codes, bins + k * y)), shape=(n_seq, 2 * k)
        ).T

    def _add(self, name: str, values: np.ndarray) -> None:
        sums = np.add.reduceat(values, self._starts, axis=0, dtype=np.float64)
        self._register(name, sums[:, None] if values.ndim == 1 else sums, scalar=values.ndim == 1)

    def _add_binned(self, name: str, bins: np.ndarray, n_bins: int, values: np.ndarray) -> None:
        flat = np.bincount(self._codes * n_bins + bins, weights=values, minlength=self._n_seq * n_bins)
        self._register(name, flat.reshape(self._n_seq, n_bins), scalar=False)

    def _register(self, name: str, sums: np.ndarray, *, scalar: bool) -> None:
        start = sum(b.shape[1] for b in self._blocks)
        self._slices[name] = (slice(start, start + sums.shape[1]), scalar)
        self._blocks.append(sums)

    def _view(self, rows: np.ndarray) -> View:
        def get(name: str) -> np.ndarray:
            cols, scalar = self._slices[name]
            return rows[:, cols.start] if scalar else rows[:, cols]

        return get

    @cached_property
    def pr_curve(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(precision, recall) of col over all thresholds, None without a positive window.

        Computed once: it gives both the AP point estimate and the stored curve. Window order
        does not matter (scikit-learn sums exact 0/1 counts per distinct score).
        """
        if not self._y.any():
            return None
        precision, recall, _ = precision_recall_curve(self._y, self._p)
        return precision, recall

    def point(self) -> dict[str, float | None]:
        view = self._view(self._matrix.sum(axis=0, keepdims=True))
        values = {name: float(fn(view)[0]) for name, fn in self._stats.items()}
        both = 0 < self._y.sum() < len(self._y)
        values["col_auroc"] = float(roc_auc_score(self._y, self._p)) if both else np.nan
        values["col_ap"] = np.nan if self.pr_curve is None else _step_ap(*self.pr_curve)
        return {name: (None if np.isnan(v) else v) for name, v in values.items()}

    def replicates(self, weights: np.ndarray) -> dict[str, np.ndarray]:
        view = self._view((weights @ self._matrix32).astype(np.float64))
        out = {name: fn(view) for name, fn in self._stats.items()}
        hist = np.asarray(self._hist @ np.ascontiguousarray(weights.T)).T.astype(np.float64)
        neg, pos = hist[:, : self._rank_k], hist[:, self._rank_k :]
        out["col_auroc"], out["col_ap"] = _auroc_from_hist(pos, neg), _ap_from_hist(pos, neg)
        return out


def _step_ap(precision: np.ndarray, recall: np.ndarray) -> float:
    """``average_precision_score`` from its own curve: the step integral, -0.0 clipped as it does."""
    return float(max(0.0, -np.sum(np.diff(recall) * precision[:-1])))


def _curves(y: np.ndarray, p: np.ndarray, pr_curve: tuple[np.ndarray, np.ndarray] | None) -> dict[str, Any]:
    """PR curve of col (≤ PR_POINTS points) and reliability bins, stored in result.json for plots."""
    bins = calibration_bins(p)
    count = np.bincount(bins, minlength=ECE_BINS)
    conf = np.bincount(bins, weights=p, minlength=ECE_BINS)
    hits = np.bincount(bins, weights=y.astype(np.float64), minlength=ECE_BINS)
    edges = np.linspace(0.0, 1.0, ECE_BINS + 1)
    reliability = {
        "bin_lower": edges[:-1].round(6).tolist(),
        "bin_upper": edges[1:].round(6).tolist(),
        "count": count.tolist(),
        "mean_confidence": [float(c / k) if k else None for c, k in zip(conf, count)],
        "fraction_positive": [float(h / k) if k else None for h, k in zip(hits, count)],
    }
    pr = None
    if pr_curve is not None:
        precision, recall = pr_curve
        keep = np.unique(np.linspace(0, len(precision) - 1, PR_POINTS).round().astype(np.intp))
        pr = {"precision": precision[keep].tolist(), "recall": recall[keep].tolist()}
    return {"pr": pr, "reliability": reliability}


def _replicate_all(
    sums: Sequence[_SequenceSums], n_seq: int, *, n_boot: int, seed: int
) -> list[dict[str, np.ndarray]]:
    """Every metric's replicates for each prediction set, all from one stream of weights (paired)."""
    chunks: list[list[dict[str, np.ndarray]]] = [[] for _ in sums]
    with threadpool_limits(limits=1, user_api="blas"):
        for weights in replicate_weights(n_seq, n_boot=n_boot, seed=seed):
            for out, s in zip(chunks, sums):
                out.append(s.replicates(weights))
    return [
        {name: np.concatenate([c[name] for c in parts]) if parts else np.zeros(0) for name in s.names}
        for parts, s in zip(chunks, sums)
    ]


def bootstrap_replicates(
    labels: WindowLabels, preds: WindowPredictions, *, n_boot: int = 1000, seed: int = 0
) -> dict[str, np.ndarray]:
    """Every metric on each sequence-bootstrap replicate ([n_boot] each, NaN = undefined there)."""
    preds.check_against(labels)
    if len(labels.col) == 0:
        raise BenchmarkError("cannot bootstrap an empty prediction set (0 windows)")
    codes, n_seq = sequence_codes(labels.sequence)
    return _replicate_all([_SequenceSums(labels, preds, codes, n_seq)], n_seq, n_boot=n_boot, seed=seed)[0]


def evaluate(labels: WindowLabels, preds: WindowPredictions, *, n_boot: int = 1000, seed: int = 0) -> Scores:
    """All metrics with 95 % sequence-bootstrap intervals (``n_boot=0``: point estimates only)."""
    preds.check_against(labels)
    has_kl = preds.kl is not None
    n = len(labels.col)
    counts = {
        "windows": n,
        "positive_windows": int(labels.col.astype(bool).sum()),
        "sequences": 0,
        "valid_maps": int(preds.kl.count.sum()) if has_kl else 0,
    }
    if n == 0:
        return Scores(metrics=dict.fromkeys(metric_names(kl=has_kl)), counts=counts, curves={})
    codes, n_seq = sequence_codes(labels.sequence)
    counts["sequences"] = n_seq
    sums = _SequenceSums(labels, preds, codes, n_seq)
    point = sums.point()
    (reps,) = _replicate_all([sums], n_seq, n_boot=n_boot, seed=seed)
    metrics: dict[str, MetricValue | None] = {}
    for name in metric_names(kl=has_kl):
        if point[name] is None:
            metrics[name] = None
            continue
        interval = percentile_interval(reps[name])  # None without replicates (n_boot=0)
        low, high = interval if interval else (None, None)
        metrics[name] = MetricValue(value=point[name], ci_low=low, ci_high=high)
    return Scores(metrics=metrics, counts=counts, curves=_curves(labels.col.astype(bool), preds.col_prob, sums.pr_curve),
                  replicates=reps if n_boot > 0 else {})


def paired_bootstrap(
    labels: WindowLabels,
    preds_a: WindowPredictions,
    preds_b: WindowPredictions,
    *,
    metrics: str | Sequence[str],
    n_boot: int = 1000,
    seed: int = 0,
) -> dict[str, dict[str, float]]:
    """Differences a − b of ``metrics`` on the same windows, with the same resampled sequences.

    One pass serves every metric: each prediction set is summed once and replicated once per
    weight chunk; each metric is summarised by :func:`paired_summary`.
    """
    metrics = (metrics,) if isinstance(metrics, str) else tuple(metrics)  # one name, not its characters
    valid = metric_names(kl=preds_a.kl is not None and preds_b.kl is not None)
    for metric in metrics:
        if metric not in valid:
            raise unknown_name("metric", metric, valid)
    if n_boot < 1:
        raise BenchmarkError(f"paired bootstrap needs n_boot >= 1, got {n_boot}")
    preds_a.check_against(labels)
    preds_b.check_against(labels)
    if len(labels.col) == 0:
        raise BenchmarkError(f"metric(s) {', '.join(map(repr, metrics))} are undefined: there are no windows")
    codes, n_seq = sequence_codes(labels.sequence)
    sums = [_SequenceSums(labels, p, codes, n_seq) for p in (preds_a, preds_b)]
    point_a, point_b = (s.point() for s in sums)
    for metric in metrics:
        if point_a[metric] is None or point_b[metric] is None:
            raise BenchmarkError(f"metric {metric!r} is undefined on these windows (no positive or no negative window)")
    reps_a, reps_b = _replicate_all(sums, n_seq, n_boot=n_boot, seed=seed)
    results: dict[str, dict[str, float]] = {}
    for metric in metrics:
        summary = paired_summary(point_a[metric] - point_b[metric], reps_a[metric] - reps_b[metric])
        if summary is None:
            raise BenchmarkError(f"metric {metric!r} is undefined in every bootstrap replicate")
        results[metric] = summary
    return results


def paired_summary(diff: float, replicate_diffs: np.ndarray) -> dict[str, float] | None:
    """``{diff, ci_low, ci_high, p_value}`` from a point difference and its paired replicate
    differences (NaN = undefined there, dropped); None when no replicate is defined.

    ``p_value`` is two-sided from the centred bootstrap distribution:
    ``(1 + #{|d_b − d| ≥ |d|}) / (B + 1)`` over defined replicates.
    """
    reps = replicate_diffs[np.isfinite(replicate_diffs)]
    interval = percentile_interval(reps)
    if interval is None:
        return None
    extreme = int((np.abs(reps - diff) >= abs(diff) - 1e-12).sum())
    return {"diff": diff, "ci_low": interval[0], "ci_high": interval[1], "p_value": (1 + extreme) / (len(reps) + 1)}
