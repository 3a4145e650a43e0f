from __future__ import annotations

from pathlib import Path

import pytest
from PIL import Image

from benchmark.data.format import Dataset
from benchmark.data.show import height_class, show_sample
from benchmark.errors import BenchmarkError


def test_show_positive_sample(fake_dataset: Dataset, tmp_path: Path) -> None:
    w = fake_dataset.windows
    sid = w.loc[w["map_count"] > 0, "sample_id"].iat[0]
    paths = show_sample(fake_dataset, sid, tmp_path)
    assert [p.name for p in paths] == [f"{sid}_views.png", f"{sid}_plan.png"]
    for p in paths:
        with Image.open(p) as im:
            assert im.size[0] > 300 and im.size[1] > 300


def test_unknown_sample(fake_dataset: Dataset, tmp_path: Path) -> None:
    """Forty sample ids: the message lists 20 of them, says how many, and keeps the close matches."""
    with pytest.raises(BenchmarkError, match=r"unknown fake_tiny sample 'scene_0000_seq_000_w9'\. Did you mean one of "
                       r"'scene_0000_seq_000_w0\d'.*\? Valid \(40\): scene_0000_seq_000_w00, .* and 20 more$"):
        show_sample(fake_dataset, "scene_0000_seq_000_w9", tmp_path)


def test_height_classes() -> None:
    assert [height_class(0.2, 0.2), height_class(0.5, 0.5), height_class(1.0, 1.0), height_class(1.9, 0.1)] == [0, 1, 2, 3]
