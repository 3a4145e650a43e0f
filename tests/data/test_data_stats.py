"""Label statistics against values counted directly from the window table and the stored map pixels."""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from benchmark.constants import JOINTS, NUM_FRAMES, SUBSETS, VIEWS
from benchmark.data.format import Dataset
from benchmark.data.splits import Split
from benchmark.data.stats import format_statistics, label_statistics


def _counted(dataset: Dataset, rows: np.ndarray) -> dict[str, Any]:
    """The statistics of the windows at table ``rows``, counted one window and one pixel at a time."""
    w = dataset.windows.iloc[rows]
    positive = [int(r) for r, col in zip(rows, w["col"]) if col == 1]
    seen = [{(int(v), int(f)) for v, f in dataset.window_pixels(r)[:, :2]} for r in positive]
    n = max(len(positive), 1)
    return {
        "windows": len(rows),
        "sequences": len(set(w["sequence_id"])),
        "positive": len(positive),
        "positive_rate": len(positive) / len(rows) if len(rows) else 0.0,
        "positive_per_joint": {j: sum(int(dataset.windows["joint"].iat[r][i]) for r in positive)
                               for i, j in enumerate(JOINTS)},
        "map_visible_share": {view: sum(any(pv == v for pv, _ in s) for s in seen) / n for v, view in enumerate(VIEWS)},
        "map_visible_frame_share": {view: sum(sum(pv == v for pv, _ in s) for s in seen) / (n * NUM_FRAMES)
                                    for v, view in enumerate(VIEWS)},
    }


def _approx(stats: dict[str, Any]) -> dict[str, Any]:
    return {k: pytest.approx(v) if isinstance(v, float) else
            ({kk: pytest.approx(vv) for kk, vv in v.items()} if isinstance(v, dict) else v) for k, v in stats.items()}


def test_statistics_per_subset_are_the_counted_ones(fake_dataset: Dataset, fake_split: Split) -> None:
    stats = label_statistics(fake_dataset, fake_split)
    assert list(stats) == list(SUBSETS)
    sequence = fake_dataset.windows["sequence_id"]
    for name in SUBSETS:
        rows = np.flatnonzero(sequence.isin(fake_split.subsets[name]).to_numpy())
        assert stats[name] == _approx(_counted(fake_dataset, rows)), name
    assert sum(s["windows"] for s in stats.values()) == len(fake_dataset.windows)


def test_whole_dataset_statistics_and_dataset_json_are_the_counted_ones(fake_dataset: Dataset) -> None:
    expected = _approx(_counted(fake_dataset, np.arange(len(fake_dataset.windows))))
    assert label_statistics(fake_dataset, None) == {"all": expected}
    assert fake_dataset.meta["statistics"] == {"all": expected}  # what assembly recorded
    # the fixture exercises every rule: some positives, a view seen in some frames but not all
    counted = expected["positive"], fake_dataset.meta["statistics"]["all"]["map_visible_frame_share"]
    assert counted[0] > 0 and any(0 < share < 1 for share in counted[1].values())


def test_format_statistics_prints_the_numbers(fake_dataset: Dataset, fake_split: Split) -> None:
    stats = label_statistics(fake_dataset, fake_split)
    text = format_statistics(stats, title="fake")
    train = stats["train"]
    assert text.splitlines()[0] == "fake"
    assert (f"  train: {train['windows']} windows, {train['sequences']} sequences, positive {train['positive']} "
            f"({train['positive_rate']:.1%})") in text.splitlines()
    joints = " ".join(f"{j}={n}" for j, n in train["positive_per_joint"].items())
    assert f"    positives per joint: {joints}" in text.splitlines()
    view = VIEWS[0]
    assert f"{view}={train['map_visible_share'][view]:.2f}/{train['map_visible_frame_share'][view]:.2f}" in text


def test_empty_subset_counts_zero(fake_dataset: Dataset, fake_split: Split) -> None:
    stats = label_statistics(fake_dataset, dataclasses.replace(fake_split, subsets={"train": []}))
    assert stats == {"train": _counted(fake_dataset, np.zeros(0, dtype=int))}
