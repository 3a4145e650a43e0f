"""Precision-recall curves and reliability diagrams of ``col``, from result files' stored curves.

Everything is drawn from ``ResultRecord.curves`` (written by scoring), so the plots rebuild
from committed result files without predictions or models.
"""
from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

from benchmark.atomic import atomic_write_bytes  # noqa: E402
from benchmark.constants import SPLIT_TITLE  # noqa: E402
from benchmark.results.schema import SPLITS, ResultRecord  # noqa: E402

#: PNG metadata without the matplotlib version, so regenerated files are byte-identical.
_METADATA = {"Software": None}


def row_label(record: ResultRecord) -> str:
    """``name (views, modality, map)``: how pictures name a model row."""
    m = record.model
    return f"{m.name} ({m.views_key}, {m.modality}, {'map' if m.map else 'no map'})"


def _ordered(records: Sequence[ResultRecord], split: str) -> list[ResultRecord]:
    return sorted((r for r in records if r.split.name == split), key=row_label)


def _pr_plot(records: list[ResultRecord], split: str, path: Path) -> Path | None:
    drawn = [r for r in records if r.curves.get("pr")]
    if not drawn:
        return None
    fig, ax = plt.subplots(figsize=(6, 5), dpi=100)
    for r in drawn:
        ap = r.metrics.get("col_ap")
        suffix = f", AP {100 * ap.value:.1f}" if ap is not None else ""
        ax.step(r.curves["pr"]["recall"], r.curves["pr"]["precision"], where="post", label=row_label(r) + suffix)
    ax.set(xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02),
           title=f"Collision prediction (col), {SPLIT_TITLE[split].lower()}")
    return _finish(fig, ax, path, legend_loc="lower left")


def _reliability_plot(records: list[ResultRecord], split: str, path: Path) -> Path | None:
    drawn = [r for r in records if r.curves.get("reliability")]
    if not drawn:
        return None
    fig, ax = plt.subplots(figsize=(6, 5), dpi=100)
    ax.plot([0, 1], [0, 1], color="gray", linestyle="--", linewidth=1, label="perfectly calibrated")
    for r in drawn:
        bins = r.curves["reliability"]
        points = [(c, f) for c, f in zip(bins["mean_confidence"], bins["fraction_positive"]) if c is not None]
        ece = r.metrics.get("col_ece")
        suffix = f", ECE {100 * ece.value:.1f}" if ece is not None else ""
        ax.plot([c for c, _ in points], [f for _, f in points], marker="o", markersize=3, label=row_label(r) + suffix)
    ax.set(xlabel="mean predicted probability (bin)", ylabel="fraction of positive windows", xlim=(0, 1), ylim=(0, 1),
           title=f"Reliability of col, {SPLIT_TITLE[split].lower()}")
    return _finish(fig, ax, path, legend_loc="upper left")


def _finish(fig: plt.Figure, ax: plt.Axes, path: Path, *, legend_loc: str) -> Path:
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc=legend_loc)
    fig.tight_layout()
    return save_png(fig, path)


def save_png(fig: plt.Figure, path: Path) -> Path:
    """A deterministic PNG (fixed metadata, so rebuilt files are byte-identical), written
    atomically so an interrupted rebuild leaves no half-written committed plot; closes ``fig``."""
    png = io.BytesIO()
    fig.savefig(png, format="png", metadata=_METADATA)
    plt.close(fig)
    atomic_write_bytes(path, png.getvalue())
    return path


def write_plots(records: Sequence[ResultRecord], folder: Path) -> list[Path]:
    """``pr_<split>.png`` and ``reliability_<split>.png`` per split that has results."""
    written = []
    for split in SPLITS:
        chosen = _ordered(records, split)
        for draw, stem in ((_pr_plot, "pr"), (_reliability_plot, "reliability")):
            path = draw(chosen, split, folder / f"{stem}_{split}.png")
            if path is not None:
                written.append(path)
    return written
