from __future__ import annotations

import numpy as np

from benchmark.constants import JOINTS, SUBSETS, VIEWS
from benchmark.data.format import Dataset
from benchmark.data.splits import Split
from benchmark.data.stats import format_statistics, label_statistics


def test_statistics_by_subset(fake_dataset: Dataset, fake_split: Split) -> None:
    stats = label_statistics(fake_dataset, fake_split)
    assert list(stats) == list(SUBSETS)
    assert sum(s["windows"] for s in stats.values()) == len(fake_dataset.windows)
    w = fake_dataset.windows
    everything = label_statistics(fake_dataset, None)["all"]
    assert everything["positive"] == int(w["col"].sum())
    assert np.isclose(everything["positive_rate"], w["col"].mean())
    joints = np.stack(w.loc[w["col"] == 1, "joint"])
    assert [everything["positive_per_joint"][j] for j in JOINTS] == joints.sum(0).tolist()
    for v, view in enumerate(VIEWS):  # any-frame share from first principles
        pos = np.flatnonzero(w["col"] == 1)
        hit = [v in fake_dataset.window_pixels(r)[:, 0] for r in pos]
        assert np.isclose(everything["map_visible_share"][view], np.mean(hit))
        assert everything["map_visible_frame_share"][view] <= everything["map_visible_share"][view]
    assert fake_dataset.meta["statistics"]["all"] == everything
    assert "positive" in format_statistics(stats, title="t")
