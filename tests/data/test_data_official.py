"""Official release layout: the round trip keeps every label; bad folders name the bad file."""
from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from benchmark.data.format import Dataset, open_dataset
from benchmark.data.official import export_official, import_official
from benchmark.data.splits import check_split_matches, split_for_dataset
from benchmark.errors import BenchmarkError


@pytest.fixture(scope="module")
def exported(fake_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_official(fake_dataset, tmp_path_factory.mktemp("official") / "release")


def test_layout(exported: Path, fake_dataset: Dataset) -> None:
    seq = fake_dataset.sequences.iloc[0]
    d = exported / seq["scene_id"] / seq["sequence_id"]
    assert sorted(p.name for p in (d / "observations").iterdir()) == sorted(
        ["pelvis", "head", "left_wrist", "right_wrist", "left_knee", "right_knee"])
    assert (d / "depth" / "pelvis" / "00000.png").exists() and (d / "observations" / "head" / "00023.png").exists()
    label = np.load(d / "penetration_label.npy")
    assert (label.tolist() == [100]) == seq.isna()["collision_step"]


def test_round_trip_keeps_labels(exported: Path, fake_dataset: Dataset, tmp_path: Path) -> None:
    back = open_dataset(import_official(exported, tmp_path / "back", name=fake_dataset.name), verify=True)
    assert back.windows.drop(columns="joint").equals(fake_dataset.windows.drop(columns="joint"))
    assert np.array_equal(np.stack(back.windows["joint"]), np.stack(fake_dataset.windows["joint"]))
    assert np.array_equal(back.map_pixels, fake_dataset.map_pixels)
    assert back.labels_sha256 == fake_dataset.labels_sha256
    assert back.meta["sha256"]["frames"] == fake_dataset.meta["sha256"]["frames"]
    assert sorted(back.scene_plans()) == sorted(fake_dataset.scene_plans())
    split = split_for_dataset(back)              # the import wrote the dataset's own split
    assert split.path == tmp_path / "back" / f"{fake_dataset.name}.v1.json"
    check_split_matches(split, back)


def test_import_refuses_a_shipped_tier_name(exported: Path, tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="import name 'synth_small' is a shipped synth tier.*synth_tiny"):
        import_official(exported, tmp_path / "x", name="synth_small")
    assert not (tmp_path / "x").exists()


@pytest.fixture()
def broken(exported: Path, tmp_path: Path) -> tuple[Path, Path]:
    copy = Path(shutil.copytree(exported, tmp_path / "copy"))
    seq = next(p for p in sorted((copy / "scene_0001").iterdir()) if p.is_dir())
    return copy, seq



def test_missing_label_file(broken: tuple[Path, Path], tmp_path: Path) -> None:
    copy, seq = broken
    (seq / "col_coords.npy").unlink()
    with pytest.raises(BenchmarkError, match=f"missing file {seq / 'col_coords.npy'}"):
        import_official(copy, tmp_path / "out", name="x")


def test_missing_image(broken: tuple[Path, Path], tmp_path: Path) -> None:
    copy, seq = broken
    (seq / "depth" / "left_knee" / "00005.png").unlink()
    with pytest.raises(BenchmarkError, match=f"missing image {seq / 'depth' / 'left_knee' / '00005.png'}"):
        import_official(copy, tmp_path / "out", name="x")


def test_eight_bit_depth(broken: tuple[Path, Path], tmp_path: Path) -> None:
    copy, seq = broken
    shutil.copy(seq / "observations" / "head" / "00000.png", seq / "depth" / "head" / "00000.png")
    with pytest.raises(BenchmarkError, match="depth/head/00000.png must be a 16-bit single-channel PNG"):
        import_official(copy, tmp_path / "out", name="x")


def test_malformed_motion(broken: tuple[Path, Path], tmp_path: Path) -> None:
    copy, seq = broken
    with np.load(seq / "motion_seq.npz") as z:
        kept = {k: z[k] for k in z.files if k != "cam_pos"}
    np.savez(seq / "motion_seq.npz", **kept)
    with pytest.raises(BenchmarkError, match="motion_seq.npz lacks key\\(s\\) cam_pos"):
        import_official(copy, tmp_path / "out", name="x")
    (seq / "motion_seq.npz").write_bytes(b"junk")
    with pytest.raises(BenchmarkError, match="malformed file .*motion_seq.npz"):
        import_official(copy, tmp_path / "out", name="x")


def test_bad_label(broken: tuple[Path, Path], tmp_path: Path) -> None:
    copy, seq = broken
    np.save(seq / "penetration_label.npy", np.array([12]))
    np.save(seq / "col_spot_timesteps.npy", np.array([50]))
    with pytest.raises(BenchmarkError, match=r"penetration_label.npy holds joint classes \[12\]"):
        import_official(copy, tmp_path / "out", name="x")


def test_missing_source(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="folder not found"):
        import_official(tmp_path / "none", tmp_path / "out", name="x")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BenchmarkError, match="no scene folders"):
        import_official(tmp_path / "empty", tmp_path / "out", name="x")


def test_import_refuses_an_existing_dataset(exported: Path, tmp_path: Path) -> None:
    """merge_shards keeps a finished dataset, so importing over one would silently keep the old data."""
    out = tmp_path / "old"
    out.mkdir()
    (out / "dataset.json").write_text("{}")
    with pytest.raises(BenchmarkError, match=f"import target {out} already holds a dataset; delete it or choose"):
        import_official(exported, out, name="x")
    assert sorted(p.name for p in out.iterdir()) == ["dataset.json"]


def _edit_motion(seq: Path, edit: Callable[[dict[str, np.ndarray]], None]) -> None:
    with np.load(seq / "motion_seq.npz") as z:
        motion = {k: z[k] for k in z.files}
    edit(motion)
    np.savez(seq / "motion_seq.npz", **motion)


def _image_of_other_size(seq: Path) -> None:  # not the first one read, so the size is already known
    img = cv2.imread(str(seq / "observations" / "head" / "00000.png"))
    cv2.imwrite(str(seq / "observations" / "head" / "00000.png"), cv2.resize(img, (8, 8)))


def _short_trans(seq: Path) -> None:
    _edit_motion(seq, lambda m: m.update(trans=m["trans"][:, :2]))


def _no_pose_for_step_0(seq: Path) -> None:
    def edit(m: dict[str, np.ndarray]) -> None:
        keep = m["cam_steps"] != 0
        m.update({k: m[k][keep] for k in ("cam_steps", "cam_pos", "cam_xmat")})
    _edit_motion(seq, edit)


@pytest.mark.parametrize("damage, msg", [
    (lambda seq: (seq / "observations" / "left_knee" / "00005.png").write_bytes(b"junk"),
     "unreadable image .*observations/left_knee/00005.png"),
    (lambda seq: shutil.copy(seq / "depth" / "head" / "00000.png", seq / "observations" / "head" / "00000.png"),
     "observations/head/00000.png must be an 8-bit RGB PNG, got uint16"),
    (_image_of_other_size, "observations/head/00000.png is 8x8, expected 16x16"),
    (_short_trans, r"trans \(\d+, 2\) / joints .* must be \[L, 3\] / \[L, 22, 3\]"),
    (_no_pose_for_step_0, "motion_seq.npz has no camera pose for step 0"),
], ids=["unreadable", "rgb-16-bit", "other-size", "trans-shape", "no-pose"])
def test_bad_sequence_files(broken: tuple[Path, Path], tmp_path: Path, damage, msg: str) -> None:
    copy, seq = broken
    damage(seq)
    with pytest.raises(BenchmarkError, match=msg):
        import_official(copy, tmp_path / "out", name="x")
