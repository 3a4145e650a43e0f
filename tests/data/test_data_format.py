"""Opening datasets: missing, half-written and corrupt folders each name the bad file."""
from __future__ import annotations

import json
import os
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


def test_missing_plain_file(copy: Path) -> None:
    (copy / "scenes.json").unlink()
    with pytest.raises(BenchmarkError, match="dataset file missing: .*scenes.json"):
        open_dataset(copy)


def test_unreadable_parquet(copy: Path) -> None:
    (copy / "windows.parquet").write_bytes(b"not parquet")
    with pytest.raises(BenchmarkError, match="corrupt dataset file .*windows.parquet"):
        open_dataset(copy)


def test_corrupt_json(copy: Path) -> None:
    (copy / "dataset.json").write_text("{")
    with pytest.raises(BenchmarkError, match="corrupt dataset file .*dataset.json"):
        open_dataset(copy)


def _flip(path: Path, index: tuple[int, ...]) -> None:
    arr = np.load(path, mmap_mode="r+")
    arr.view(np.uint8 if arr.dtype.itemsize == 1 else f"u{arr.dtype.itemsize}")[index] ^= 1
    arr.flush()
    del arr


def test_flipped_frame_byte_is_caught_on_open(copy: Path) -> None:
    """Issue 11.1: an edited frame array is caught by a plain open (its stamp changed), naming the file."""
    open_dataset(copy)
    _flip(copy / "rgb.npy", (0, 0, 0, 0, 0, 0))
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*copy/rgb.npy: sha256 .* recorded"):
        open_dataset(copy)


def test_edit_with_restored_mtime_is_caught(copy: Path) -> None:
    """Restoring the mtime does not hide an edit: the ctime (which no user call can set back) changed."""
    open_dataset(copy)
    st = (copy / "depth.npy").stat()
    _flip(copy / "depth.npy", (0, 0, 0, 0, 0))
    os.utime(copy / "depth.npy", ns=(st.st_atime_ns, st.st_mtime_ns))
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*/depth.npy: sha256"):
        open_dataset(copy)


def test_unchanged_files_are_not_rehashed(copy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The frames are hashed only when a file's stamp changed: an unchanged open costs a few stats."""
    import benchmark.data.integrity as integrity

    open_dataset(copy)  # the copy has new ctimes: checked once, recorded

    def no_hashing(*args: object, **kwargs: object) -> None:
        raise AssertionError("hashed an unchanged file")

    monkeypatch.setattr(integrity, "_hash_array", no_hashing)
    monkeypatch.setattr(integrity, "file_sha256", no_hashing)
    ds = open_dataset(copy)
    assert ds.frames_sha256 == ds.meta["sha256"]["frames"]


def test_touched_but_unchanged_file_is_accepted_and_recorded(copy: Path) -> None:
    open_dataset(copy)
    before = json.loads((copy / "verified.json").read_text())["files"]["rgb"]
    os.utime(copy / "rgb.npy")
    open_dataset(copy)
    after = json.loads((copy / "verified.json").read_text())["files"]["rgb"]
    assert after["sha256"] == before["sha256"] and after["stamp"] != before["stamp"]


def test_dataset_without_a_record_is_checked_in_full(copy: Path) -> None:
    """A folder made before verified.json existed (or whose record was deleted) is checked against dataset.json."""
    (copy / "verified.json").unlink()
    _flip(copy / "map_pixels.npy", (0, 2))
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*: rgb.npy, depth.npy, map_pixels.npy or the "
                                             r"map offsets in windows.parquet: frames sha256"):
        open_dataset(copy)


def test_edited_pose_file_is_caught(copy: Path) -> None:
    """Files without a hash in dataset.json are checked against the digest recorded at generation."""
    open_dataset(copy)
    _flip(copy / "cam_pos.npy", (0, 0, 0, 0))
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*cam_pos.npy: sha256 .* recorded"):
        open_dataset(copy)


def test_edited_sequences_table_is_caught(copy: Path) -> None:
    open_dataset(copy)
    seq = pd.read_parquet(copy / "sequences.parquet")
    seq.loc[0, "num_steps"] += 1
    seq.to_parquet(copy / "sequences.parquet", index=False)
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*sequences.parquet: sha256"):
        open_dataset(copy)


def test_verify_rehashes_what_stamps_miss(copy: Path) -> None:
    """An edit whose stamps look unchanged (a coarse-mtime file system) passes an open; verify re-hashes every byte."""
    open_dataset(copy)
    _flip(copy / "rgb.npy", (1, 0, 0, 0, 0, 0))
    record = json.loads((copy / "verified.json").read_text())
    st = (copy / "rgb.npy").stat()
    record["files"]["rgb"]["stamp"] = [st.st_size, st.st_mtime_ns, st.st_ctime_ns]
    (copy / "verified.json").write_text(json.dumps(record))
    open_dataset(copy)
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*: rgb.npy: frames sha256"):
        open_dataset(copy, verify=True)


def test_map_pixel_hash_mismatch(copy: Path) -> None:
    open_dataset(copy)
    _flip(copy / "map_pixels.npy", (0, 2))
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*/map_pixels.npy: sha256"):
        open_dataset(copy)


def test_label_hash_mismatch_on_every_open(copy: Path) -> None:
    """Issue 11.1: a flipped label is refused by a plain open, so no command uses it."""
    w = pd.read_parquet(copy / "windows.parquet")
    w.loc[0, "col"] = 1 - w.loc[0, "col"]
    w.to_parquet(copy / "windows.parquet", index=False)
    with pytest.raises(BenchmarkError, match="hash mismatch in .*windows.parquet: labels sha256"):
        open_dataset(copy)


def test_resorted_windows_are_refused(copy: Path) -> None:
    """Re-sorted rows would pair every window with another window's frames."""
    w = pd.read_parquet(copy / "windows.parquet")
    w.iloc[::-1].to_parquet(copy / "windows.parquet", index=False)
    with pytest.raises(BenchmarkError, match=r"windows.parquet: labels sha256 .*row order changed"):
        open_dataset(copy)


def test_edited_map_offsets_are_caught(copy: Path) -> None:
    """map_start/map_count are outside the labels hash; the frames hash covers them."""
    open_dataset(copy)
    w = pd.read_parquet(copy / "windows.parquet")
    row = int(np.flatnonzero(w["map_count"].to_numpy() > 1)[0])
    w.loc[row, "map_count"] -= 1
    w.to_parquet(copy / "windows.parquet", index=False)
    with pytest.raises(BenchmarkError, match=r"hash mismatch in .*: rgb.npy, depth.npy, map_pixels.npy or the map "
                                             r"offsets in windows.parquet"):
        open_dataset(copy)


def test_dropped_window_row_names_windows_parquet(copy: Path) -> None:
    """Issue 11.11: a dropped row is blamed on windows.parquet, not on rgb.npy's length."""
    w = pd.read_parquet(copy / "windows.parquet")
    w.iloc[1:].to_parquet(copy / "windows.parquet", index=False)
    with pytest.raises(BenchmarkError, match=rf"corrupt dataset file .*windows.parquet: {len(w) - 1} rows, "
                                             rf"dataset.json counts {len(w)} windows"):
        open_dataset(copy)


def test_missing_column_and_meta_field_are_named(copy: Path) -> None:
    w = pd.read_parquet(copy / "windows.parquet")
    w.drop(columns="col").to_parquet(copy / "windows.parquet", index=False)
    with pytest.raises(BenchmarkError, match=r"windows.parquet: missing column\(s\) col"):
        open_dataset(copy)
    meta = json.loads((copy / "dataset.json").read_text())
    del meta["sha256"]["frames"]
    (copy / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(BenchmarkError, match=r"corrupt dataset file .*dataset.json: missing sha256.frames"):
        open_dataset(copy)


def test_read_only_dataset_is_checked_without_a_record(copy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A folder the user cannot write keeps no record: it opens (checked in full), and the next open checks again."""
    import benchmark.data.integrity as integrity

    def read_only(path: Path, *args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(path))

    (copy / "verified.json").unlink()
    monkeypatch.setattr(integrity, "atomic_write_json", read_only)
    ds = open_dataset(copy)
    assert ds.labels_sha256 == ds.meta["sha256"]["labels"] and not (copy / "verified.json").exists()
    _flip(copy / "rgb.npy", (0, 0, 0, 0, 0, 0))
    with pytest.raises(BenchmarkError, match="hash mismatch"):
        open_dataset(copy)


def test_result_provenance_is_the_checked_hashes(copy: Path) -> None:
    """result.json records what the open recomputed, not dataset.json's copy."""
    from benchmark.data.integrity import labels_sha256
    from benchmark.eval.evaluate import data_provenance

    ds = open_dataset(copy)
    ds.meta["sha256"] = {"labels": "stale", "frames": "stale", "dataset": "stale"}
    provenance = data_provenance(ds)
    assert provenance["labels_hash"] == labels_sha256(ds.windows) and "stale" not in provenance.values()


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
