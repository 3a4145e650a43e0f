"""Opening datasets: missing, half-written and corrupt folders each name the bad file."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.data.format import Dataset, open_dataset, plan_from_json, plan_to_json
from benchmark.errors import BenchmarkError


@pytest.fixture()
def copy(fake_dataset: Dataset, tmp_path: Path) -> Path:
    return Path(shutil.copytree(fake_dataset.path, tmp_path / "copy"))


def test_open_fields(fake_dataset: Dataset) -> None:
    ds = fake_dataset
    v, t = 6, 5
    assert ds.rgb.dtype == np.uint8 and ds.rgb.shape[1:3] == (v, t) and ds.rgb.shape[-1] == 3
    assert ds.depth.dtype == np.uint16 and ds.depth.shape == ds.rgb.shape[:-1]
    assert isinstance(ds.rgb, np.memmap)
    assert set(ds.windows.columns) >= {"sample_id", "scene_id", "sequence_id", "window_index", "start_step",
                                       "col", "joint", "collision_step", "map_start", "map_count"}
    assert ds.windows["collision_step"].isna().any() and ds.windows["collision_step"].notna().any()
    assert (ds.windows.loc[ds.windows["col"] == 0, "map_count"] == 0).all()
    seq = ds.sequence_arrays(ds.sequences["sequence_id"].iat[0])
    assert seq["joints"].shape[1:] == (22, 3)
    assert sorted(ds.scene_plans()) == sorted(ds.sequences["scene_id"].unique())


def test_plan_roundtrip(fake_dataset: Dataset) -> None:
    plan = next(iter(fake_dataset.scene_plans().values()))
    again = plan_from_json(plan_to_json(plan))
    assert np.array_equal(again.floor_mask, plan.floor_mask) and again.items[1].kind == plan.items[1].kind


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match=f"dataset folder not found: {tmp_path / 'nope'}"):
        open_dataset(tmp_path / "nope")


def test_half_written(copy: Path) -> None:
    (copy / "dataset.json").unlink()
    with pytest.raises(BenchmarkError, match="half-written.*dataset.json is missing"):
        open_dataset(copy)


def test_leftover_tmp(copy: Path) -> None:
    (copy / "rgb.npy.tmp").write_bytes(b"x")
    with pytest.raises(BenchmarkError, match="unfinished temporary file .*rgb.npy.tmp"):
        open_dataset(copy)


def test_truncated_array(copy: Path) -> None:
    data = (copy / "depth.npy").read_bytes()
    (copy / "depth.npy").write_bytes(data[: len(data) // 2])
    with pytest.raises(BenchmarkError, match="corrupt dataset file .*depth.npy"):
        open_dataset(copy)


def test_missing_array(copy: Path) -> None:
    (copy / "map_pixels.npy").unlink()
    with pytest.raises(BenchmarkError, match="dataset file missing: .*map_pixels.npy"):
        open_dataset(copy)


def test_unreadable_parquet(copy: Path) -> None:
    (copy / "windows.parquet").write_bytes(b"not parquet")
    with pytest.raises(BenchmarkError, match="corrupt dataset file .*windows.parquet"):
        open_dataset(copy)


def test_corrupt_json(copy: Path) -> None:
    (copy / "dataset.json").write_text("{")
    with pytest.raises(BenchmarkError, match="corrupt dataset file .*dataset.json"):
        open_dataset(copy)


def test_hash_mismatch_only_with_verify(copy: Path) -> None:
    arr = np.load(copy / "rgb.npy", mmap_mode="r+")
    arr[0, 0, 0, 0, 0, 0] ^= 1
    arr.flush()
    del arr
    open_dataset(copy)  # cheap checks pass: sizes are right
    with pytest.raises(BenchmarkError, match="hash mismatch in .*rgb.npy"):
        open_dataset(copy, verify=True)


def test_map_pixel_hash_mismatch(copy: Path) -> None:
    arr = np.load(copy / "map_pixels.npy", mmap_mode="r+")
    arr[0, 2] += 1
    arr.flush()
    del arr
    with pytest.raises(BenchmarkError, match="hash mismatch in .*rgb.npy, depth.npy or map_pixels.npy"):
        open_dataset(copy, verify=True)


def test_label_hash_mismatch(copy: Path) -> None:
    import pandas as pd
    w = pd.read_parquet(copy / "windows.parquet")
    w.loc[0, "col"] = 1 - w.loc[0, "col"]
    w.to_parquet(copy / "windows.parquet", index=False)
    with pytest.raises(BenchmarkError, match="hash mismatch in .*windows.parquet: labels sha256"):
        open_dataset(copy, verify=True)


def test_unknown_sequence(fake_dataset: Dataset) -> None:
    with pytest.raises(BenchmarkError, match="unknown sequence 'scene_0000_seq_09'.*Did you mean"):
        fake_dataset.sequence_arrays("scene_0000_seq_09")


def test_unknown_sequence_lists_a_few(fake_dataset: Dataset, monkeypatch: pytest.MonkeyPatch) -> None:
    """A dataset's sequence ids are thousands: the error lists ID_LIST_LIMIT of them and the count."""
    monkeypatch.setattr("benchmark.data.format.ID_LIST_LIMIT", 5)
    with pytest.raises(BenchmarkError, match=r"Valid \(15\): scene_0000_seq_000, .* and 10 more$"):
        fake_dataset.sequence_arrays("scene_0000_seq_09")


def test_sequence_reader_reads_many(fake_dataset: Dataset) -> None:
    ids = list(fake_dataset.sequences["sequence_id"])
    with fake_dataset.sequence_reader() as read:
        for sid in ids:
            assert np.array_equal(read(sid)["trans"], fake_dataset.sequence_arrays(sid)["trans"])
        with pytest.raises(BenchmarkError, match="unknown sequence 'nope'"):
            read("nope")


def _edit_meta(copy: Path, **changes: object) -> None:
    meta = json.loads((copy / "dataset.json").read_text())
    (copy / "dataset.json").write_text(json.dumps({**meta, **changes}))


def test_other_format_version(copy: Path) -> None:
    _edit_meta(copy, format_version=99)
    with pytest.raises(BenchmarkError, match=r"dataset.json: format version 99, this code reads 1"):
        open_dataset(copy)


def test_map_offsets_beyond_pixels(copy: Path) -> None:
    w = pd.read_parquet(copy / "windows.parquet")
    w.loc[len(w) - 1, "map_count"] += 1_000_000
    w.to_parquet(copy / "windows.parquet", index=False)
    with pytest.raises(BenchmarkError, match="windows.parquet: map offsets beyond map_pixels.npy"):
        open_dataset(copy)
