"""WindowDataset: shapes, heatmaps, views, modalities, collate, errors."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from benchmark.data.format import Dataset
from benchmark.data.loader import WindowDataset, gaussian_matrix
from benchmark.data.splits import Split
from benchmark.errors import BenchmarkError


def test_item_shapes_and_values(fake_dataset: Dataset, fake_split: Split) -> None:
    ds = WindowDataset(fake_dataset, fake_split, "train")
    assert len(ds) == len(ds.labels_frame()) > 0
    item = ds[0]
    h, w = fake_dataset.image_size
    assert item["frames"].shape == (6, 5, 3, h, w) and item["frames"].dtype == torch.float32
    assert 0 <= item["frames"].min() and item["frames"].max() <= 1
    assert item["map"].shape == (6, 5, h, w) and item["map_valid"].shape == (6, 5)
    assert item["joint"].shape == (10,) and item["col"].shape == ()
    assert item["sample_id"] == ds.labels_frame()["sample_id"].iat[0]


def test_maps_sum_to_one_where_visible(fake_dataset: Dataset, fake_split: Split) -> None:
    rows = fake_dataset.windows
    subset = next(n for n, ids in fake_split.subsets.items()
                  if (rows[rows["sequence_id"].isin(ids)]["map_count"] > 0).any())
    ds = WindowDataset(fake_dataset, fake_split, subset, heatmap_sigma=1.5)
    seen_pos = False
    for i in range(len(ds)):
        item = ds[i]
        sums = item["map"].flatten(2).sum(-1)
        assert torch.allclose(sums[item["map_valid"]], torch.ones(()), atol=1e-5)
        assert (sums[~item["map_valid"]] == 0).all()
        if item["col"] == 0:
            assert not item["map_valid"].any() and item["joint"].sum() == 0
        else:
            assert item["collision_step"] >= 0
        pix = fake_dataset.window_pixels(int(np.flatnonzero(rows["sample_id"] == item["sample_id"])[0]))
        for v, f, y, x in pix:  # the stored pixel is the peak of its map
            seen_pos = True
            assert item["map"][v, f, y, x] > 0
    assert seen_pos


def test_gaussian_matrix() -> None:
    assert np.array_equal(gaussian_matrix(4, 0), np.eye(4))
    g = gaussian_matrix(9, 0.9)  # truncated beyond 4 sigma = 3.6 pixels
    assert g[4, 4] == 1 and g[4, 0] == 0 and g[4, 1] > 0 and np.isclose(g[4, 5], np.exp(-0.5 / 0.81))


def test_root_view_depth(fake_dataset: Dataset, fake_split: Split) -> None:
    ds = WindowDataset(fake_dataset, fake_split, "train", views="root", modality="depth")
    item = ds[0]
    assert item["frames"].shape[:3] == (1, 5, 1)
    r = int(np.flatnonzero(fake_dataset.windows["sample_id"] == item["sample_id"])[0])
    assert torch.allclose(item["frames"][0, :, 0], torch.from_numpy(fake_dataset.depth[r, 0] / 1000.0).float())


def test_view_subset_keeps_order_and_maps(fake_dataset: Dataset, fake_split: Split) -> None:
    full = WindowDataset(fake_dataset, fake_split, "train")
    part = WindowDataset(fake_dataset, fake_split, "train", views=["right_knee", "head"])
    for i in range(len(full)):
        a, b = full[i], part[i]
        assert torch.equal(b["frames"], a["frames"][[5, 1]])
        assert torch.allclose(b["map"], a["map"][[5, 1]])


def test_collate(fake_dataset: Dataset, fake_split: Split) -> None:
    batch = next(iter(DataLoader(WindowDataset(fake_dataset, fake_split, "train"), batch_size=3)))
    assert batch["frames"].shape[:3] == (3, 6, 5) and len(batch["sample_id"]) == 3
    t = WindowDataset(fake_dataset, fake_split, "train").targets()
    assert t["col"].shape == (len(t["joint"]),)


@pytest.mark.parametrize("kw, msg", [
    ({"views": ["pelvis", "nose"]}, "unknown view 'nose'.*Valid: head, left_knee"),
    ({"views": []}, r"views \[\] must be a non-empty list without repeats of pelvis"),
    ({"modality": "flow"}, "unknown modality 'flow'.*Valid: depth, rgb"),
    ({"heatmap_sigma": -1.0}, "heatmap_sigma must be >= 0, got -1.0"),
])
def test_bad_arguments(fake_dataset: Dataset, fake_split: Split, kw: dict, msg: str) -> None:
    with pytest.raises(BenchmarkError, match=msg):
        WindowDataset(fake_dataset, fake_split, "train", **kw)


def test_unknown_subset_and_index(fake_dataset: Dataset, fake_split: Split) -> None:
    with pytest.raises(BenchmarkError, match="unknown subset 'test'"):
        WindowDataset(fake_dataset, fake_split, "test")
    ds = WindowDataset(fake_dataset, fake_split, "val")
    with pytest.raises(IndexError):
        ds[len(ds)]


def test_pickles_by_path(fake_dataset: Dataset, fake_split: Split) -> None:
    import pickle
    ds = WindowDataset(fake_dataset, fake_split, "train", views="root")
    blob = pickle.dumps(ds)
    assert len(blob) < fake_dataset.rgb.nbytes / 4
    again = pickle.loads(blob)
    assert torch.equal(again[0]["frames"], ds[0]["frames"]) and again[0]["sample_id"] == ds[0]["sample_id"]
