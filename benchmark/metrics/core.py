"""Every metric of docs/spec.md §3 with sequence-resampled bootstrap intervals.

The metrics are the entries of :mod:`benchmark.metrics.table`; this module sums the statistics
they read per sequence and applies them to the totals and to every bootstrap replicate.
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

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from benchmark.constants import NUM_JOINTS
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.metrics import table
from benchmark.metrics.bootstrap import cluster_codes, percentile_interval, replicate_weights, sequence_codes
from benchmark.metrics.kl import KLTerms
from benchmark.metrics.table import (
    ECE_BINS,
    SCORE_STATISTICS,
    THRESHOLD,
    Metric,
    View,
    Windows,
    active_metrics,
    calibration_bins,
    metric_names,
)

RANK_BINS = 1000
#: At most this many points of the stored precision-recall curve.
PR_POINTS = 200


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
    """Ground truth per window: ``col`` [N] in {0,1}, ``joint`` [N, 10] in {0,1}, ``sequence`` [N] ids;
    ``cluster`` [N] scene ids when the bootstrap resamples scenes (None: sequences)."""

    col: np.ndarray
    joint: np.ndarray
    sequence: np.ndarray
    cluster: np.ndarray | None = None

    def clusters(self, codes: np.ndarray, n_seq: int) -> np.ndarray | None:
        """[S] scene code per sequence code (None when the bootstrap resamples sequences)."""
        if self.cluster is None:
            return None
        try:
            return cluster_codes(codes, n_seq, self.cluster)
        except ValueError as exc:
            raise BenchmarkError(f"cannot resample scenes: {exc}") from None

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


def _rank_bins(scores: np.ndarray) -> tuple[np.ndarray, int]:
    """Order-preserving score bins: the distinct values if few, else quantile bins."""
    distinct = np.unique(scores)
    if len(distinct) <= RANK_BINS:
        return np.searchsorted(distinct, scores), len(distinct)
    edges = np.unique(np.quantile(scores, np.linspace(0, 1, RANK_BINS + 1)[1:-1]))
    return np.searchsorted(edges, scores, side="right"), len(edges) + 1


def _statistics_read(metrics: Sequence[Metric]) -> set[str]:
    """The statistics ``metrics`` read; an unknown name, or a map statistic read by a metric not
    marked ``maps`` (it would be missing from predictions without maps), is an error naming both."""
    known = {s.name: s for s in table.STATISTICS}
    valid = [*known, *SCORE_STATISTICS]
    read: set[str] = set()
    for metric in metrics:
        for name in metric.statistics:
            if name not in valid:
                err = unknown_name("statistic", name, valid)
                raise BenchmarkError(f"metric {metric.name!r} reads {err}")
            if name in known and known[name].maps and not metric.maps:
                raise BenchmarkError(f"metric {metric.name!r} reads map statistic {name!r} but is not marked "
                                     "maps=True (it would be scored on predictions without maps)")
            read.add(name)
    return read


class _SequenceSums:
    """Per-sequence sums [S, m] of every statistic the active metrics read, plus score histograms."""

    def __init__(self, labels: WindowLabels, preds: WindowPredictions, codes: np.ndarray, n_seq: int) -> None:
        # Windows are put in sequence order once, so per-sequence sums are contiguous reductions.
        order = np.argsort(codes, kind="stable")
        self._codes, self._n_seq = codes[order], n_seq
        self._starts = np.flatnonzero(np.r_[True, self._codes[1:] != self._codes[:-1]])
        self._blocks: list[np.ndarray] = []
        self._slices: dict[str, tuple[slice, bool]] = {}
        y = labels.col[order].astype(bool)
        p = preds.col_prob[order].astype(np.float64)
        kl = None if preds.kl is None else KLTerms(sum=preds.kl.sum[order], count=preds.kl.count[order],
                                                   uniform=preds.kl.uniform[order])
        # A negative window scores no joint: its true joints are cleared, its predicted ones ignored.
        self.windows = Windows(col=y, prob=p, joint=labels.joint[order].astype(bool) & y[:, None],
                               joint_pred=preds.joint_prob[order] >= THRESHOLD, kl=kl)
        self.metrics = active_metrics(kl=kl is not None)
        read = _statistics_read(self.metrics)
        for statistic in table.STATISTICS:
            if statistic.name in read:
                self._add(statistic.name, statistic.per_window(self.windows))
        self._matrix = np.concatenate(self._blocks, axis=1)
        self._matrix32 = self._matrix.astype(np.float32)
        self.names = tuple(m.name for m in self.metrics)
        bins, k = _rank_bins(p)
        self._rank_k = k
        # [2K, S] in CSC form: the product walks sequences in order, reading weight rows sequentially.
        self._hist = sp.csr_matrix(
            (np.ones(len(y), dtype=np.float32), (self._codes, bins + k * y)), shape=(n_seq, 2 * k)
        ).T

    def _add(self, name: str, values: np.ndarray) -> None:
        sums = np.add.reduceat(values, self._starts, axis=0, dtype=np.float64)
        start = sum(b.shape[1] for b in self._blocks)
        self._slices[name] = (slice(start, start + (1 if values.ndim == 1 else sums.shape[1])), values.ndim == 1)
        self._blocks.append(sums[:, None] if values.ndim == 1 else sums)

    def _view(self, rows: np.ndarray, hist: np.ndarray) -> View:
        """Statistics by name over ``rows`` [B, m] of sums; the score histograms from ``hist`` [B, 2K]."""
        scores = {"score_neg": hist[:, : self._rank_k], "score_pos": hist[:, self._rank_k :]}

        def get(name: str) -> np.ndarray:
            if name in scores:
                return scores[name]
            cols, scalar = self._slices[name]
            return rows[:, cols.start] if scalar else rows[:, cols]

        return get

    def point(self) -> dict[str, float | None]:
        hist = np.asarray(self._hist.sum(axis=1), dtype=np.float64).T
        view = self._view(self._matrix.sum(axis=0, keepdims=True), hist)
        values = {m.name: m.exact(self.windows) if m.exact else float(m.function(view)[0]) for m in self.metrics}
        return {name: (None if np.isnan(v) else v) for name, v in values.items()}

    def replicates(self, weights: np.ndarray) -> dict[str, np.ndarray]:
        hist = np.asarray(self._hist @ np.ascontiguousarray(weights.T)).T.astype(np.float64)
        view = self._view((weights @ self._matrix32).astype(np.float64), hist)
        return {m.name: m.function(view) for m in self.metrics}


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
    sums: Sequence[_SequenceSums], n_seq: int, *, n_boot: int, seed: int, clusters: np.ndarray | None = None
) -> list[dict[str, np.ndarray]]:
    """Every metric's replicates for each prediction set, all from one stream of weights (paired)."""
    chunks: list[list[dict[str, np.ndarray]]] = [[] for _ in sums]
    with threadpool_limits(limits=1, user_api="blas"):
        for weights in replicate_weights(n_seq, n_boot=n_boot, seed=seed, clusters=clusters):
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
    return _replicate_all([_SequenceSums(labels, preds, codes, n_seq)], n_seq, n_boot=n_boot, seed=seed,
                          clusters=labels.clusters(codes, n_seq))[0]


def evaluate(labels: WindowLabels, preds: WindowPredictions, *, n_boot: int = 1000, seed: int = 0) -> Scores:
    """All metrics with 95 % bootstrap intervals, resampling sequences (or scenes, then sequences, when
    ``labels.cluster`` is set); ``n_boot=0``: point estimates only."""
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
    (reps,) = _replicate_all([sums], n_seq, n_boot=n_boot, seed=seed, clusters=labels.clusters(codes, n_seq))
    metrics: dict[str, MetricValue | None] = {}
    for name in metric_names(kl=has_kl):
        if point[name] is None:
            metrics[name] = None
            continue
        interval = percentile_interval(reps[name])  # None without replicates (n_boot=0)
        low, high = interval if interval else (None, None)
        metrics[name] = MetricValue(value=point[name], ci_low=low, ci_high=high)
    curves = _curves(labels.col.astype(bool), preds.col_prob, sums.windows.pr_curve)
    return Scores(metrics=metrics, counts=counts, curves=curves, replicates=reps if n_boot > 0 else {})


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
    reps_a, reps_b = _replicate_all(sums, n_seq, n_boot=n_boot, seed=seed, clusters=labels.clusters(codes, n_seq))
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
