"""The metric table: every metric of docs/spec.md §3 as one entry, and the per-window statistics they read.

One entry says everything the harness needs about a metric: its name, the per-sequence sums it
is a function of, that function, whether higher is better, its unit and its table title. Scoring
(:mod:`benchmark.metrics.core`), the result schema's range check, the tables' titles and
``compare``'s direction all read this table at call time, so adding a metric is one entry of
:data:`METRICS` (plus, for a new per-window quantity, one entry of :data:`STATISTICS`) and its test.

A metric's ``function`` maps a view of summed statistics to values; it is vectorised over a
leading replicate axis, so the point estimate (the sums over all windows) and every bootstrap
replicate (``weights @ sums``) run the same code. NaN marks an undefined value.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property, partial

import numpy as np

from benchmark.constants import GROUPS
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.metrics.kl import KLTerms

THRESHOLD = 0.5
ECE_BINS = 15
RESOLUTIONS: tuple[int, ...] = (4, 6, 10)
#: Name prefix of the secondary metrics gated by the predicted collision.
GATED = "gated_"
#: Units: a fraction in [0, 1] that tables show in percent, or raw nats.
PERCENT, NATS = "%", "nats"
UNITS: tuple[str, ...] = (PERCENT, NATS)
#: Statistics the scoring core provides itself: per-sequence histograms of ``col_prob`` over
#: ascending score bins, for negative and positive windows (what rank metrics are functions of).
SCORE_STATISTICS: tuple[str, ...] = ("score_neg", "score_pos")

#: A view of summed statistics: name -> [B] (one column) or [B, k] sums, B = replicates (1 for the point).
View = Callable[[str], np.ndarray]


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


def prf(kind: str, tp: np.ndarray, fp: np.ndarray, fn: np.ndarray) -> np.ndarray:
    """Precision, recall or F1 from counts, 0 on 0/0 (``zero_division=0``)."""
    if kind == "prec":
        return _div(tp, tp + fp, zero=0.0)
    if kind == "rec":
        return _div(tp, tp + fn, zero=0.0)
    return _div(2 * tp, 2 * tp + fp + fn, zero=0.0)


@dataclass(frozen=True, kw_only=True)
class Windows:
    """The scored windows in sequence order: what every per-window statistic is computed from.

    Group counts and per-window P/R/F1 are cached, so statistics that share them compute them once.
    """

    col: np.ndarray  # [N] bool
    prob: np.ndarray  # [N] float64, col_prob
    joint: np.ndarray  # [N, 10] bool, true joints of positive windows
    joint_pred: np.ndarray  # [N, 10] bool, thresholded joint_prob
    kl: KLTerms | None = None
    _cache: dict[tuple[object, ...], np.ndarray] = field(default_factory=dict, repr=False, compare=False)

    @property
    def gate_open(self) -> np.ndarray:
        """Positive windows whose predicted collision opens the gate (what the gated metrics keep)."""
        return self.col & (self.prob >= THRESHOLD)

    def counts(self, n: int, which: str) -> np.ndarray:
        """[N, G] booleans of the groups at resolution ``n`` that are ``tp``, ``fp`` or ``fn`` per
        window; only positive windows predict groups (a negative window scores no joint)."""
        key = ("counts", n, which)
        if key not in self._cache:
            truth, guess = group_any(self.joint, n), group_any(self.joint_pred, n) & self.col[:, None]
            for name, block in (("tp", truth & guess), ("fp", guess & ~truth), ("fn", truth & ~guess)):
                self._cache[("counts", n, name)] = block
        return self._cache[key]

    def prf(self, n: int, kind: str) -> np.ndarray:
        """[N] precision, recall or F1 of each window's groups at resolution ``n``."""
        key = ("prf", n, kind)
        if key not in self._cache:
            tp, fp, fn = (self.counts(n, c).sum(axis=1).astype(np.float64) for c in ("tp", "fp", "fn"))
            self._cache[key] = prf(kind, tp, fp, fn)
        return self._cache[key]

    @cached_property
    def pr_curve(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(precision, recall) of col over all thresholds, None without a positive window.

        Computed once: it gives both the AP point estimate and the curve stored for plots.
        Window order does not matter (scikit-learn sums exact 0/1 counts per distinct score).
        """
        from sklearn.metrics import precision_recall_curve

        if not self.col.any():
            return None
        precision, recall, _ = precision_recall_curve(self.col, self.prob)
        return precision, recall


@dataclass(frozen=True, kw_only=True)
class Statistic:
    """A per-window quantity ([N] or [N, k]), summed per sequence for the metrics that read it."""

    name: str
    per_window: Callable[[Windows], np.ndarray]
    #: Computed from the heatmaps' KL terms (only metrics marked ``maps`` may read it).
    maps: bool = False


@dataclass(frozen=True, kw_only=True)
class Metric:
    """One metric: what result.json, the schema, the tables and ``compare`` need to know about it."""

    name: str
    #: The column title in tables and plots.
    title: str
    #: ``PERCENT`` (stored as a fraction in [0, 1], shown x100) or ``NATS`` (stored and shown raw, >= 0).
    unit: str
    higher_is_better: bool
    #: Names of the per-sequence sums ``function`` reads (:data:`STATISTICS` or :data:`SCORE_STATISTICS`).
    statistics: tuple[str, ...]
    function: Callable[[View], np.ndarray]
    #: The point estimate from the windows themselves, where ``function`` of the sums only
    #: approximates it (rank metrics over quantile score bins); NaN = undefined.
    exact: Callable[[Windows], float] | None = None
    #: Defined only when heatmaps were scored.
    maps: bool = False

    def __post_init__(self) -> None:
        if self.unit not in UNITS:
            raise BenchmarkError(f"metric {self.name!r} has unit {self.unit!r}; valid: {', '.join(UNITS)}")

    @property
    def scale(self) -> float:
        """Stored value -> displayed value (percent points or nats)."""
        return 100.0 if self.unit == PERCENT else 1.0


def _ece_gap(w: Windows) -> np.ndarray:
    """[N, ECE_BINS]: ``col − col_prob`` in the column of the window's calibration bin."""
    bins = calibration_bins(w.prob)
    return np.where(bins[:, None] == np.arange(ECE_BINS), (w.col - w.prob)[:, None], 0.0)


def _group_statistics(n: int) -> tuple[Statistic, ...]:
    counts = tuple(Statistic(name=f"{c}@{n}", per_window=partial(Windows.counts, n=n, which=c))
                   for c in ("tp", "fp", "fn"))
    scores = tuple(
        Statistic(name=f"{prefix}{kind}@{n}", per_window=lambda w, kind=kind, keep=keep: w.prf(n, kind) * keep(w))
        for kind in ("prec", "rec", "f1")
        for prefix, keep in (("", lambda w: w.col), (GATED, lambda w: w.gate_open))
    )
    return counts + scores


def _kl(w: Windows) -> KLTerms:
    assert w.kl is not None, "map statistics are computed only when maps were scored"
    return w.kl


#: Every per-window statistic, in the column order of the summed matrix.
STATISTICS: tuple[Statistic, ...] = (
    Statistic(name="n", per_window=lambda w: np.ones(len(w.col))),
    Statistic(name="pos", per_window=lambda w: w.col.astype(np.float64)),
    Statistic(name="correct", per_window=lambda w: ((w.prob >= THRESHOLD) == w.col).astype(np.float64)),
    Statistic(name="sq_err", per_window=lambda w: (w.prob - w.col) ** 2),
    Statistic(name="ece_gap", per_window=_ece_gap),
    *(s for n in RESOLUTIONS for s in _group_statistics(n)),
    Statistic(name="kl_sum", per_window=lambda w: _kl(w).sum, maps=True),
    Statistic(name="kl_count", per_window=lambda w: _kl(w).count, maps=True),
    Statistic(name="gated_kl_sum", per_window=lambda w: np.where(w.prob >= THRESHOLD, _kl(w).sum, _kl(w).uniform),
              maps=True),
)


def _samples(view: View, *, n: int, kind: str, prefix: str = "") -> np.ndarray:
    return _div(view(f"{prefix}{kind}@{n}"), view("pos"))


def _micro(view: View, *, n: int, kind: str) -> np.ndarray:
    tp, fp, fn = (view(f"{c}@{n}").sum(axis=-1) for c in ("tp", "fp", "fn"))
    return np.where(view("pos") > 0, prf(kind, tp, fp, fn), np.nan)


def _macro(view: View, *, n: int, kind: str) -> np.ndarray:
    tp, fp, fn = (view(f"{c}@{n}") for c in ("tp", "fp", "fn"))
    return np.where(view("pos") > 0, prf(kind, tp, fp, fn).mean(axis=-1), np.nan)


def _auroc_from_hist(view: View) -> np.ndarray:
    """Mann-Whitney AUROC from [B, K] class histograms over ascending score bins (ties = ½)."""
    pos, neg = view("score_pos"), view("score_neg")
    below = np.cumsum(neg, axis=-1) - neg
    return _div((pos * (below + 0.5 * neg)).sum(axis=-1), pos.sum(axis=-1) * neg.sum(axis=-1))


def _ap_from_hist(view: View) -> np.ndarray:
    """Step-wise average precision (scikit-learn's definition) from [B, K] class histograms."""
    pos, neg = view("score_pos"), view("score_neg")
    pos_desc, neg_desc = pos[..., ::-1], neg[..., ::-1]
    tp, fp = np.cumsum(pos_desc, axis=-1), np.cumsum(neg_desc, axis=-1)
    return _div((pos_desc * _div(tp, tp + fp, zero=0.0)).sum(axis=-1), pos.sum(axis=-1))


def _exact_auroc(w: Windows) -> float:
    from sklearn.metrics import roc_auc_score

    return float(roc_auc_score(w.col, w.prob)) if 0 < w.col.sum() < len(w.col) else np.nan


def step_ap(precision: np.ndarray, recall: np.ndarray) -> float:
    """``average_precision_score`` from its own curve: the step integral, -0.0 clipped as it does."""
    return float(max(0.0, -np.sum(np.diff(recall) * precision[:-1])))


def _exact_ap(w: Windows) -> float:
    return np.nan if w.pr_curve is None else step_ap(*w.pr_curve)


_KIND_TITLE = {"prec": "Prec", "rec": "Rec", "f1": "F1"}


def _grouped(n: int, kind: str, average: str) -> Metric:
    """P/R/F1@n: over windows (samples, the headline), or micro/macro over groups."""
    function = {"": partial(_samples, n=n, kind=kind), "_micro": partial(_micro, n=n, kind=kind),
                "_macro": partial(_macro, n=n, kind=kind)}[average]
    statistics = (f"{kind}@{n}", "pos") if not average else (f"tp@{n}", f"fp@{n}", f"fn@{n}", "pos")
    return Metric(name=f"{kind}@{n}{average}", title=f"{_KIND_TITLE[kind]}@{n}{average.replace('_', ' ')}",
                  unit=PERCENT, higher_is_better=True, statistics=statistics, function=function)


def _gated(n: int, kind: str) -> Metric:
    return Metric(name=f"{GATED}{kind}@{n}", title=f"g{_KIND_TITLE[kind]}@{n}", unit=PERCENT, higher_is_better=True,
                  statistics=(f"{GATED}{kind}@{n}", "pos"), function=partial(_samples, n=n, kind=kind, prefix=GATED))


#: Every metric, in report order.
METRICS: tuple[Metric, ...] = (
    Metric(name="col_acc", title="Col", unit=PERCENT, higher_is_better=True, statistics=("correct", "n"),
           function=lambda v: _div(v("correct"), v("n"))),
    *(_grouped(n, kind, average) for average in ("", "_micro", "_macro") for n in RESOLUTIONS
      for kind in ("prec", "rec", "f1")),
    Metric(name="col_auroc", title="col AUROC", unit=PERCENT, higher_is_better=True, statistics=SCORE_STATISTICS,
           function=_auroc_from_hist, exact=_exact_auroc),
    Metric(name="col_ap", title="col AP", unit=PERCENT, higher_is_better=True, statistics=SCORE_STATISTICS,
           function=_ap_from_hist, exact=_exact_ap),
    Metric(name="col_ece", title="col ECE", unit=PERCENT, higher_is_better=False, statistics=("ece_gap", "n"),
           function=lambda v: _div(np.abs(v("ece_gap")).sum(axis=-1), v("n"))),
    Metric(name="col_brier", title="col Brier", unit=PERCENT, higher_is_better=False, statistics=("sq_err", "n"),
           function=lambda v: _div(v("sq_err"), v("n"))),
    *(_gated(n, kind) for n in RESOLUTIONS for kind in ("prec", "rec", "f1")),
    Metric(name="kl", title="KL", unit=NATS, higher_is_better=False, statistics=("kl_sum", "kl_count"),
           function=lambda v: _div(v("kl_sum"), v("kl_count")), maps=True),
    Metric(name=f"{GATED}kl", title="gKL", unit=NATS, higher_is_better=False, statistics=("gated_kl_sum", "kl_count"),
           function=lambda v: _div(v("gated_kl_sum"), v("kl_count")), maps=True),
)


def active_metrics(*, kl: bool) -> tuple[Metric, ...]:
    """The metrics scored on a prediction set (the map metrics only when heatmaps were scored)."""
    return tuple(m for m in METRICS if kl or not m.maps)


def metric_names(*, kl: bool) -> tuple[str, ...]:
    """All metric names in report order (``kl`` and ``gated_kl`` only when heatmaps were scored)."""
    return tuple(m.name for m in active_metrics(kl=kl))


def metric_info(name: str) -> Metric:
    """The table entry of ``name``; an unknown name lists the valid ones."""
    for m in METRICS:
        if m.name == name:
            return m
    raise unknown_name("metric", name, [m.name for m in METRICS])
