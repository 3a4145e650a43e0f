"""Comparison pictures from result files: forest plots and paired differences.

A forest plot shows one headline metric for every model row with its 95 % interval, the
prior floor and the paper's number, so rows can be compared by eye. The paired-difference
plot shows each row minus the paper's model with the *paired* interval (the same resampled
sequences for both, from the replicates stored in the result files), which is what "A beats
B" needs: two overlapping marginal intervals can still be a clear paired difference.
Everything is drawn from result files, written byte-stable like the other plots.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib.lines import Line2D

from benchmark.constants import SPLIT_TITLE
from benchmark.metrics import PERCENT, metric_info
from benchmark.results import plots
from benchmark.results.plots import plt
from benchmark.results.replicates import (
    PAIRED_METRICS,
    interval_kind,
    paired_difference,
    pairing_problem,
    stored_replicates,
)
from benchmark.results.schema import SPLITS, ResultRecord

#: The forest plots, one per metric (file ``forest_<metric with @ as _>.png``).
FOREST_METRICS: tuple[str, ...] = ("col_acc", "f1@4", "f1@10", "kl", "col_auroc")
_POINT, _PAPER, _FLOOR, _WEAK = "tab:blue", "tab:red", "dimgray", "silver"


@dataclass(frozen=True, kw_only=True)
class PlotRow:
    """One model row: its label, results per split, and the paper's numbers (paper units: %, KL raw)."""

    label: str
    key: str
    results: Mapping[str, ResultRecord]
    paper: Mapping[tuple[str, str], float]
    prior: bool



def _arms(scale: float, value: float, low: float, high: float) -> list[list[float]]:
    """Error-bar arms of an interval around ``value``: never negative, since a zero-width interval
    stored in float32 can sit a rounding error inside its float64 point (matplotlib refuses that)."""
    return [[max(0.0, scale * (value - low))], [max(0.0, scale * (high - value))]]

def stem(metric: str) -> str:
    """File-name part of a metric: ``f1@4`` -> ``f1_4``."""
    return metric.replace("@", "_")


def _height(rows: int) -> float:
    return 1.6 + 0.34 * rows


def _note(ax: plt.Axes, y: float, text: str) -> None:
    """A placeholder where a row has no point (— no result, n/a undefined)."""
    ax.text(0.02, y, text, transform=ax.get_yaxis_transform(), va="center", ha="left", fontsize=8, color=_FLOOR)


def _forest(rows: Sequence[PlotRow], metric: str, path: Path) -> Path | None:
    shown = [r for r in rows if any(metric in rec.metrics for rec in r.results.values())]
    if not shown:
        return None
    info = metric_info(metric)
    scale, title = info.scale, info.title
    fig, axes = plt.subplots(1, len(SPLITS), figsize=(10, _height(len(shown))), dpi=100, sharex=True, sharey=True,
                             squeeze=False)
    for ax, split in zip(axes[0], SPLITS):
        floor = next((r.results[split].metrics.get(metric) for r in shown if r.prior and split in r.results), None)
        if floor is not None:
            ax.axvline(scale * floor.value, color=_FLOOR, linestyle="--", linewidth=1)
        for y, row in enumerate(shown):
            record = row.results.get(split)
            value = record.metrics.get(metric) if record else None
            if value is None:
                _note(ax, y, "—" if record is None or metric not in record.metrics else "n/a")
            else:
                color = _FLOOR if row.prior else _POINT
                lo, hi = value.ci_low, value.ci_high
                xerr = None if lo is None or hi is None else _arms(scale, value.value, lo, hi)
                ax.errorbar(scale * value.value, y, xerr=xerr, fmt="o", color=color, markersize=5, capsize=3)
            if (split, metric) in row.paper:
                ax.plot(row.paper[(split, metric)], y, marker="x", color=_PAPER, markersize=7, linestyle="none")
        ax.set(title=SPLIT_TITLE[split], xlabel=f"{title} ({info.unit})")
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(range(len(shown)), [r.label for r in shown], fontsize=8)
    axes[0][0].set_ylim(len(shown) - 0.5, -0.5)
    kind = interval_kind([rec for r in shown for rec in r.results.values()])
    handles = [Line2D([], [], color=_POINT, marker="o", label=f"measured, 95 % {kind}")]
    if any(metric == m for r in shown for _, m in r.paper):
        handles.append(Line2D([], [], color=_PAPER, marker="x", linestyle="none", label="paper (COPILOT, ICCV 2023)"))
    handles.append(Line2D([], [], color=_FLOOR, linestyle="--", label="prior floor"))
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"{title}: every model row", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return plots.save_png(fig, path)


def _paired(rows: Sequence[PlotRow], reference: PlotRow, split: str, path: Path) -> Path | None:
    base = reference.results.get(split)
    others = [r for r in rows if r is not reference and split in r.results]
    if base is None or not others:
        return None
    metrics = [m for m in PAIRED_METRICS if base.metrics.get(m) is not None]
    problems = {(r.key, m): pairing_problem(r.results[split], base, m) for r in others for m in metrics}
    if all(problems.values()):
        return None  # nothing pairs (e.g. results written before replicates were stored)
    fig, axes = plt.subplots(1, len(metrics), figsize=(2.8 * len(metrics) + 2.5, _height(len(others))), dpi=100,
                             sharey=True, squeeze=False)
    reasons: list[str] = []
    for ax, metric in zip(axes[0], metrics):
        info = metric_info(metric)
        scale = info.scale
        ax.axvline(0.0, color=_FLOOR, linewidth=1)
        for y, row in enumerate(others):
            problem = problems[(row.key, metric)]
            if problem is not None:
                _note(ax, y, "—")
                if problem not in reasons:
                    reasons.append(problem)
                continue
            d = paired_difference(row.results[split], base, metric)
            clear = d.ci_low > 0 or d.ci_high < 0
            ax.errorbar(scale * d.diff, y, xerr=_arms(scale, d.diff, d.ci_low, d.ci_high),
                        fmt="o", color=_POINT if clear else _WEAK, markersize=5, capsize=3)
        better = "higher is better" if info.higher_is_better else "lower is better"
        ax.set(title=info.title, xlabel=f"difference ({'points' if info.unit == PERCENT else info.unit}; {better})")
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(range(len(others)), [r.label for r in others], fontsize=8)
    axes[0][0].set_ylim(len(others) - 0.5, -0.5)
    notes = ["blue: the 95 % paired interval excludes 0; grey: it does not"]
    notes += [f"— = not paired: {reason}" for reason in reasons]
    fig.text(0.01, 0.01, "\n".join(notes), fontsize=7, color=_FLOOR, va="bottom")
    stored = stored_replicates(base)          # every pairing drawn shares its unit (pairing_problem)
    unit = stored.unit if stored is not None else "sequence"
    fig.suptitle(f"Row minus {reference.label}, {SPLIT_TITLE[split].lower()} (paired {unit} bootstrap)", fontsize=11)
    fig.tight_layout(rect=(0, 0.04 + 0.025 * len(notes), 1, 1))
    return plots.save_png(fig, path)


def write_comparisons(rows: Sequence[PlotRow], reference_key: str, folder: Path) -> list[Path]:
    """``forest_<metric>.png`` per headline metric and ``paired_<split>.png`` per split that pairs."""
    written = [p for m in FOREST_METRICS if (p := _forest(rows, m, folder / f"forest_{stem(m)}.png"))]
    reference = next((r for r in rows if r.key == reference_key), None)
    if reference is not None:
        written += [p for s in SPLITS if (p := _paired(rows, reference, s, folder / f"paired_{s}.png"))]
    return written
