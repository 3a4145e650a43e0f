"""Label statistics of a dataset (docs/spec.md §8 asks for them per tier): computed from labels only."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from benchmark.constants import JOINTS, NUM_FRAMES, VIEWS

if TYPE_CHECKING:
    from benchmark.data.format import Dataset
    from benchmark.data.splits import Split


def _subset_stats(windows: pd.DataFrame, map_pixels: np.ndarray, rows: np.ndarray) -> dict[str, Any]:
    w = windows.iloc[rows]
    col = w["col"].to_numpy().astype(bool)
    joints = np.stack(w["joint"].to_numpy()) if len(w) else np.zeros((0, len(JOINTS)), int)
    pos_rows = rows[col]
    visible = np.zeros((len(pos_rows), len(VIEWS), NUM_FRAMES), bool)
    starts = windows["map_start"].to_numpy()
    counts = windows["map_count"].to_numpy()
    for k, r in enumerate(pos_rows):
        pix = np.asarray(map_pixels[starts[r]: starts[r] + counts[r]])
        visible[k, pix[:, 0], pix[:, 1]] = True
    n_pos = int(col.sum())
    return {
        "windows": int(len(w)),
        "sequences": int(w["sequence_id"].nunique()),
        "positive": n_pos,
        "positive_rate": float(col.mean()) if len(w) else 0.0,
        "positive_per_joint": {j: int(joints[col, i].sum()) for i, j in enumerate(JOINTS)},
        "map_visible_share": {v: float(visible[:, i].any(-1).mean()) if n_pos else 0.0 for i, v in enumerate(VIEWS)},
        "map_visible_frame_share": {v: float(visible[:, i].mean()) if n_pos else 0.0 for i, v in enumerate(VIEWS)},
    }


def label_statistics(dataset: "Dataset", split: "Split | None") -> dict[str, Any]:
    """Windows, positive rate, positives per joint class and per-view map visibility, per subset.

    Visibility per view: the share of positive windows with a visible map pixel in any input
    frame (``map_visible_share``) and the share of their (window, frame) maps that are non-empty
    (``map_visible_frame_share``).

    Without a split the whole dataset is one subset, ``all`` (what dataset.json records).
    """
    if split is None:
        return whole_statistics(dataset.windows, dataset.map_pixels)
    seq = dataset.windows["sequence_id"].to_numpy()
    return {name: _subset_stats(dataset.windows, dataset.map_pixels, np.flatnonzero(np.isin(seq, ids)))
            for name, ids in split.subsets.items()}


def whole_statistics(windows: pd.DataFrame, map_pixels: np.ndarray) -> dict[str, Any]:
    """``label_statistics(dataset, None)`` from the tables themselves: assembly records them in
    dataset.json, which must exist before the dataset can be opened."""
    return {"all": _subset_stats(windows, map_pixels, np.arange(len(windows)))}


def format_statistics(stats: dict[str, Any], *, title: str) -> str:
    """A compact text table for the generator's final printout."""
    lines = [title]
    for name, s in stats.items():
        joints = " ".join(f"{j}={n}" for j, n in s["positive_per_joint"].items())
        vis = " ".join(f"{v}={x:.2f}/{s['map_visible_frame_share'][v]:.2f}" for v, x in s["map_visible_share"].items())
        lines.append(f"  {name}: {s['windows']} windows, {s['sequences']} sequences, "
                     f"positive {s['positive']} ({s['positive_rate']:.1%})")
        lines.append(f"    positives per joint: {joints}")
        lines.append(f"    map visible, share of positive windows (any frame / per frame): {vis}")
    return "\n".join(lines)
