"""The authors' release layout: a folder built to their README imports, every bad file is refused
in one line naming the sequence, the file and the value, and our export round-trips."""
from __future__ import annotations

import io
import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from benchmark.constants import VIEWS
from benchmark.data.format import Dataset, open_dataset, plan_to_json
from benchmark.data.generate import generate_dataset
from benchmark.data.official import ImportSummary, export_official, import_official
from benchmark.data.splits import check_split_matches, split_for_dataset
from benchmark.errors import BenchmarkError
from benchmark.sim.record import SceneResult

from .fake_sim import FakeConfig, fake_simulate
from .release_fixture import HEIGHT, SCENES, SEQ_A, SEQ_A_PIXELS_16, WIDTH, build_release

README_FILES = {"motion_seq.npz", "penetration_label.npy", "col_coords.npy", "col_spot_timesteps.npy"}
SCENE_A, SCENE_B = "17DRP5sb8fy", "29hnd4uzFmX"
OTHER = SCENES[SCENE_B][0].name   # a non-colliding sequence of the other scene


# ----------------------------------------------------------------------------- the README's layout

@pytest.fixture(scope="module")
def release(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_release(tmp_path_factory.mktemp("readme"))


@pytest.fixture(scope="module")
def imported(release: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[ImportSummary, Dataset]:
    summary = import_official(release, tmp_path_factory.mktemp("imp") / "readme", name="readme", image_size=16,
                              progress=False)
    return summary, open_dataset(summary.path, verify=True)


def test_readme_layout_imports(imported: tuple[ImportSummary, Dataset]) -> None:
    summary, ds = imported
    assert (summary.read, summary.sequences, summary.refused) == (6, 6, [])
    w = ds.windows.set_index("sample_id")
    a = f"{SEQ_A}_w01"                             # 70 steps: collision at 69, windows at 0 and 30
    assert w.loc[[f"{SEQ_A}_w00", a], "col"].tolist() == [0, 1]
    assert w.loc[a, "start_step"] == 30 and w.loc[a, "collision_step"] == 69
    assert np.flatnonzero(w.loc[a, "joint"]).tolist() == [3, 4]
    b = SCENES[SCENE_A][1].name                    # 65 steps, [100]: one window with its horizon inside
    assert w.loc[f"{b}_w00", "col"] == 0 and pd.isna(w.loc[f"{b}_w00", "collision_step"])
    assert len(ds.windows) == 10 and int(ds.windows["col"].sum()) == 3
    row = int(np.flatnonzero(ds.windows["sample_id"] == a)[0])
    assert ds.window_pixels(row).tolist() == [list(p) for p in SEQ_A_PIXELS_16]
    assert ds.rgb.shape[3:5] == (16, 16)
    gen = ds.meta["generator"]
    assert gen["source_image_sizes"] == {"rgb": [[HEIGHT, WIDTH]], "depth": [[HEIGHT, WIDTH]]} and gen["refused"] == []
    assert "seed" not in gen                        # avoid refuses it as a non-simulator dataset
    assert sorted(ds.scene_plans()) == [SCENE_A, SCENE_B] and ds.meta["counts"]["scenes"] == 2  # 3 + 3 parts
    assert np.isnan(ds.cam_pos).all()              # the release has no camera poses
    assert (summary.spots, summary.spots_used) == (9, 7)
    check_split_matches(split_for_dataset(ds), ds)


def test_readme_frames_are_resized_not_cropped(release: Path, imported: tuple[ImportSummary, Dataset]) -> None:
    _, ds = imported
    row = int(np.flatnonzero(ds.windows["sample_id"] == f"{SEQ_A}_w01")[0])
    rgb = cv2.imread(str(release / SCENE_A / SEQ_A / "observations" / "head" / "35.png"))[..., ::-1]
    depth = cv2.imread(str(release / SCENE_A / SEQ_A / "depth" / "head" / "0035.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(ds.rgb[row, 1, 1], cv2.resize(rgb, (16, 16), interpolation=cv2.INTER_AREA))
    assert np.array_equal(ds.depth[row, 1, 1], cv2.resize(depth, (16, 16), interpolation=cv2.INTER_NEAREST))


def test_readme_release_runs_and_scores(release: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from benchmark.cli import main

    data = tmp_path / "data"
    main(["import-official", str(release), "name=copilot_readme", f"paths.data={data}", "protocol=smoke"])
    out = capsys.readouterr().out
    assert "read 6 of 6 sequences in 2 scenes" in out and "frames 32x24, stored at 64x64" in out
    main(["run", "model=prior", "data=copilot_readme", "split=unseen_scenes", "protocol=smoke", f"paths.data={data}",
          f"paths.runs={tmp_path / 'runs'}", "bootstrap.replicates=20"])
    folder = Path(capsys.readouterr().out.strip().splitlines()[-1])
    result = json.loads((folder / "result.json").read_text())
    assert result["data"]["name"] == "copilot_readme" and "col_auroc" in result["metrics"]


def _rename_views(seq: Path, names: list[str]) -> None:
    for kind in ("observations", "depth"):
        for view, new in zip(VIEWS, names):
            (seq / kind / view).rename(seq / kind / new)


def _depth_as_metres(seq: Path) -> None:
    for png in (seq / "depth").glob("*/*.png"):
        np.save(png.with_suffix(".npy"), cv2.imread(str(png), cv2.IMREAD_UNCHANGED) / 1000.0)
        png.unlink()


def _rgba(seq: Path) -> None:
    for png in (seq / "observations").glob("*/*.png"):
        img = cv2.imread(str(png))
        cv2.imwrite(str(png), np.dstack([img, np.full(img.shape[:2], 255, np.uint8)]))


def _jpeg_named_otherwise(seq: Path) -> None:
    for png in (seq / "observations").glob("*/*.png"):
        cv2.imwrite(str(png.with_name(f"rgb_{int(png.stem):03d}.jpg")), cv2.imread(str(png)))
        png.unlink()


def _empty_files_without_collision(seq: Path) -> None:  # seq is OTHER, labelled [100]
    empty = np.empty(6, dtype=object)
    for v in range(6):
        empty[v] = []
    np.save(seq / "col_coords.npy", empty)
    np.save(seq / "col_spot_timesteps.npy", empty)


@pytest.mark.parametrize("target, change, lossless", [
    (SEQ_A, lambda seq: _rename_views(seq, ["0", "1", "2", "3", "4", "5"]), True),
    (SEQ_A, lambda seq: _rename_views(seq, ["Pelvis", "head", "Left Wrist", "right-wrist", "LEFT_KNEE", "right knee"]),
     True),
    (SEQ_A, _jpeg_named_otherwise, False),
    (SEQ_A, _depth_as_metres, True),
    (SEQ_A, _rgba, True),
    (OTHER, _empty_files_without_collision, True),
], ids=["views-by-index", "views-spelled-otherwise", "jpeg-named-otherwise", "depth-npy-metres", "rgba",
        "empty-files-no-collision"])
def test_open_points_read_tolerantly(small: Path, tmp_path: Path, target: str, change: Callable[[Path], None],
                                     lossless: bool, imported_small: Dataset) -> None:
    change(next(small.glob(f"*/{target}")))
    ds = open_dataset(import_official(small, tmp_path / "out", name="x", image_size=16, progress=False).path)
    assert ds.labels_sha256 == imported_small.labels_sha256
    assert np.array_equal(ds.map_pixels, imported_small.map_pixels) and np.array_equal(ds.depth, imported_small.depth)
    assert np.array_equal(ds.rgb, imported_small.rgb) == lossless


# ----------------------------------------------------------------------------- refusals

SMALL = {SCENE_A: [SCENES[SCENE_A][0]], SCENE_B: [SCENES[SCENE_B][0]]}


@pytest.fixture(scope="module")
def pristine_small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_release(tmp_path_factory.mktemp("small"), SMALL)


@pytest.fixture()
def small(pristine_small: Path, tmp_path: Path) -> Path:
    """SEQ_A (colliding) and OTHER (not), one per scene: each test damages one of them."""
    return Path(shutil.copytree(pristine_small, tmp_path / "src" / "copilot_dataset"))


@pytest.fixture(scope="module")
def imported_small(pristine_small: Path) -> Dataset:
    return open_dataset(import_official(pristine_small, pristine_small.parent / "out", name="x", image_size=16,
                                        progress=False).path)


def _set_view(seq: Path, view: int, listed: object, coordinates: object) -> None:
    """Replace one view's entries of col_spot_timesteps.npy and col_coords.npy."""
    steps = np.load(seq / "col_spot_timesteps.npy", allow_pickle=True)
    coords = np.load(seq / "col_coords.npy", allow_pickle=True)
    steps[view], coords[view] = listed, coordinates
    np.save(seq / "col_spot_timesteps.npy", steps)
    np.save(seq / "col_coords.npy", coords)


def _spots(seq: Path, view: int, entries: list[tuple[object, object]]) -> None:
    _set_view(seq, view, [s for s, _ in entries], [c for _, c in entries])


def _edit_motion(seq: Path, **changes: object) -> None:
    with np.load(seq / "motion_seq.npz", allow_pickle=True) as z:
        motion = {k: z[k] for k in z.files}
    motion.update(changes)
    np.savez(seq / "motion_seq.npz", **{k: v for k, v in motion.items() if v is not None})


def _five_views(seq: Path, file: str) -> None:
    arr = np.load(seq / file, allow_pickle=True)
    np.save(seq / file, arr[:5])


def _foreign_pickle(seq: Path) -> None:
    arr = np.load(seq / "col_coords.npy", allow_pickle=True)
    arr[1] = [Path("x")]                               # unpickling would import pathlib
    np.save(seq / "col_coords.npy", arr)


def _image(seq: Path, rel: str, image: np.ndarray) -> None:
    cv2.imwrite(str(seq / rel), image)


def _duplicate_view(seq: Path) -> None:
    shutil.copytree(seq / "observations" / "pelvis", seq / "observations" / "0")


def _spots_on_no_collision(seq: Path) -> None:  # seq is OTHER
    a = next(seq.parent.parent.glob(f"*/{SEQ_A}"))
    shutil.copy(a / "col_spot_timesteps.npy", seq)


def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _depth_npy(seq: Path, content: bytes | np.ndarray) -> None:
    """Replace one depth PNG by an .npy file."""
    (seq / "depth/head/0035.png").unlink()
    if isinstance(content, bytes):
        (seq / "depth/head/0035.npy").write_bytes(content)
    else:
        np.save(seq / "depth/head/0035.npy", content)


def _fewer_coords(seq: Path) -> None:  # SEQ_A lists 4 pelvis steps
    coords = np.load(seq / "col_coords.npy", allow_pickle=True)
    coords[0] = list(coords[0])[:3]
    np.save(seq / "col_coords.npy", coords)


def _drop_motion_key(seq: Path) -> None:
    with np.load(seq / "motion_seq.npz") as z:
        kept = {k: z[k] for k in ("trans", "root_orient", "fps")}
    np.savez(seq / "motion_seq.npz", **kept)


VIEW_LIST = r"pelvis, head, left_wrist, right_wrist, left_knee, right_knee"
CASES: list[tuple[str, Callable[[Path], None], str]] = [
    # defect 7 of issue 11: each was imported or crashed before
    ("step-beyond", lambda s: _spots(s, 0, [(999999, [[1.0, 1.0]])]),
     r"col_spot_timesteps.npy: view pelvis lists step 999999, outside the sequence's 70 steps \(0..69\)"),
    ("label-2.7", lambda s: np.save(s / "penetration_label.npy", np.array([2.7])),
     r"penetration_label.npy: class 2.7 is not a joint class; valid: 0 torso, 1 left_elbow, .*, 9 right_foot, "
     r"or 100 no collision"),
    ("coords-5x2", lambda s: np.save(s / "col_coords.npy", np.zeros((5, 2))),
     rf"col_coords.npy: holds an array of shape \[5, 2\] \(float64\), expected a \(6,\) array, one entry per view "
     rf"\({VIEW_LIST}\)"),
    ("label-string", lambda s: np.save(s / "penetration_label.npy", np.array(["torso"])),
     r"penetration_label.npy: holds <U5 \['torso'\], expected joint class numbers \(0 torso, .*\)"),
    # issue 14's list
    ("spots-(5,)", lambda s: _five_views(s, "col_spot_timesteps.npy"),
     r"col_spot_timesteps.npy: holds an array of shape \[5\] \(object\), expected a \(6,\) array"),
    ("label-11", lambda s: np.save(s / "penetration_label.npy", np.array([3, 11])),
     r"penetration_label.npy: class 11 is not a joint class; valid: 0 torso"),
    ("x-outside", lambda s: _spots(s, 0, [(35, [[32.0, 5.0]])]),
     r"col_coords.npy: view pelvis, step 35: \(x 32, y 5\) lies outside the 32x24 image \(x 0..31, y 0..23; "
     r"read as x, y\)"),
    ("y-outside-as-if-y-x", lambda s: _spots(s, 1, [(35, [[5.0, 30.0]])]),
     r"col_coords.npy: view head, step 35: \(x 5, y 30\) lies outside the 32x24 image"),
    ("negative-coordinate", lambda s: _spots(s, 1, [(35, [[-0.5, 3.0]])]),
     r"col_coords.npy: view head, step 35: \(x -0.5, y 3\) lies outside"),
    ("missing-view-folder", lambda s: shutil.rmtree(s / "observations" / "left_knee"),
     rf"observations/left_knee/: missing view folder \(found: head, left_wrist, pelvis, right_knee, right_wrist; "
     rf"expected {VIEW_LIST}, or 0..5 in that order\)"),
    # the other ways a file can be wrong
    ("label-nan", lambda s: np.save(s / "penetration_label.npy", np.array([np.nan])),
     r"penetration_label.npy: class nan is not a joint class"),
    ("step-nan", lambda s: _spots(s, 2, [(np.nan, [[1.0, 1.0]])]),
     r"col_spot_timesteps.npy: view left_wrist lists step nan"),
    ("scalar-coordinates", lambda s: _set_view(s, 2, [47], 5.0),
     r"col_coords.npy: view left_wrist, step 47: 5.0 is not \(x, y\) image coordinates"),
    ("label-empty", lambda s: np.save(s / "penetration_label.npy", np.zeros(0)), r"penetration_label.npy: is empty"),
    ("label-mixed", lambda s: np.save(s / "penetration_label.npy", np.array([100, 3])),
     r"penetration_label.npy: mixes 100 \(no collision\) with joint classes \[3\]"),
    ("label-bool", lambda s: np.save(s / "penetration_label.npy", np.array([True])),
     r"penetration_label.npy: holds bool \[True\], expected joint class numbers"),
    ("label-missing", lambda s: (s / "penetration_label.npy").unlink(), r"penetration_label.npy: missing"),
    ("label-junk", lambda s: (s / "penetration_label.npy").write_bytes(b"junk"),
     r"penetration_label.npy: not a readable .npy file"),
    ("step-negative", lambda s: _spots(s, 2, [(-1, [[1.0, 1.0]])]),
     r"col_spot_timesteps.npy: view left_wrist lists step -1, outside"),
    ("step-fraction", lambda s: _spots(s, 2, [(40.5, [[1.0, 1.0]])]),
     r"col_spot_timesteps.npy: view left_wrist lists step 40.5, outside"),
    ("step-string", lambda s: _spots(s, 2, [("40", [[1.0, 1.0]])]),
     r"col_spot_timesteps.npy: view left_wrist holds \['40'\], expected a list of step numbers"),
    ("count-mismatch", lambda s: _fewer_coords(s),
     r"col_coords.npy: view pelvis holds 3 coordinate entries, but col_spot_timesteps.npy lists 4 steps for it"),
    ("three-values", lambda s: _spots(s, 3, [(53, [[1.0, 2.0, 3.0]])]),
     r"col_coords.npy: view right_wrist, step 53: \[\[1.0, 2.0, 3.0\]\] is not \(x, y\) image coordinates"),
    ("nan-coordinate", lambda s: _spots(s, 3, [(53, [[np.nan, 2.0]])]),
     r"col_coords.npy: view right_wrist, step 53: .* is not \(x, y\) image coordinates"),
    ("string-coordinate", lambda s: _spots(s, 3, [(53, "16,12")]),
     r"col_coords.npy: view right_wrist, step 53: '16,12' is not \(x, y\) image coordinates"),
    ("foreign-pickle", _foreign_pickle,
     r"col_coords.npy: unreadable object array: it pickles pathlib\.\w*Path, which is not plain numpy data"),
    ("coords-missing", lambda s: (s / "col_coords.npy").unlink(),
     r"col_coords.npy: missing, though penetration_label.npy holds joint classes \[3, 4\] \(the README gives "
     r"colliding sequences col_coords.npy and col_spot_timesteps.npy\)"),
    ("missing-depth-view", lambda s: shutil.rmtree(s / "depth" / "head"), r"depth/head/: missing view folder"),
    ("no-observations", lambda s: shutil.rmtree(s / "observations"), r"observations/: missing folder"),
    ("two-folders-one-view", _duplicate_view, r"observations/: folders 0 and pelvis both name view pelvis"),
    ("no-frames", lambda s: [p.unlink() for p in (s / "observations" / "pelvis").iterdir()],
     r"observations/pelvis: holds no frames \(expected .png or .jpg files named by step\)"),
    ("missing-frame", lambda s: (s / "observations" / "head" / "35.png").unlink(),
     r"observations/head: no frame for step 35 \(69 frames, steps 0..69; file names carry the 0-based step number\)"),
    ("two-files-one-step", lambda s: shutil.copy(s / "observations/head/35.png", s / "observations/head/00035.png"),
     r"observations/head: 00035.png and 35.png both hold step 35"),
    ("frame-other-size", lambda s: _image(s, "observations/head/35.png", np.zeros((12, 16, 3), np.uint8)),
     r"observations/head/35.png: is 16x12, the view's other frames are 32x24"),
    ("rgb-16-bit", lambda s: _image(s, "observations/head/35.png", np.zeros((24, 32, 3), np.uint16)),
     r"observations/head/35.png: must be an 8-bit RGB image, got uint16 \[24, 32, 3\]"),
    ("rgb-grey", lambda s: _image(s, "observations/head/35.png", np.zeros((24, 32), np.uint8)),
     r"observations/head/35.png: must be an 8-bit RGB image, got uint8 \[24, 32\]"),
    ("rgb-unreadable", lambda s: (s / "observations/head/35.png").write_bytes(b"junk"),
     r"observations/head/35.png: unreadable image"),
    ("depth-8-bit", lambda s: _image(s, "depth/head/0035.png", np.zeros((24, 32), np.uint8)),
     r"depth/head/0035.png: must be a 16-bit single-channel PNG of millimetres, got uint8 \[24, 32\] "
     r"\(8-bit depth has no known unit\)"),
    ("depth-unreadable", lambda s: (s / "depth/head/0035.png").write_bytes(b"junk"),
     r"depth/head/0035.png: unreadable image"),
    ("depth-npy-int", lambda s: _depth_npy(s, np.zeros((24, 32), np.int64)),
     r"depth/head/0035.npy: must be a 2-D float array of metres, got int64 \[24, 32\]"),
    ("depth-npy-nan", lambda s: _depth_npy(s, np.full((24, 32), np.nan)),
     r"depth/head/0035.npy: holds negative or NaN depth"),
    ("depth-npy-junk", lambda s: _depth_npy(s, b"junk"), r"depth/head/0035.npy: not a readable .npy file"),
    ("motion-missing", lambda s: (s / "motion_seq.npz").unlink(), r"motion_seq.npz: missing"),
    ("motion-junk", lambda s: (s / "motion_seq.npz").write_bytes(b"junk"), r"motion_seq.npz: not an .npz archive$"),
    ("motion-one-array", lambda s: (s / "motion_seq.npz").write_bytes(_npy_bytes(np.zeros(3))),
     r"motion_seq.npz: not an .npz archive \(it holds one .npy array\)"),
    ("motion-broken-zip", lambda s: (s / "motion_seq.npz").write_bytes((s / "motion_seq.npz").read_bytes()[:-200]),
     r"motion_seq.npz: not "),
    ("motion-key", _drop_motion_key,
     r"motion_seq.npz: lacks HuMoR key\(s\) joints \(it has: fps, root_orient, trans\)"),
    ("motion-shape", lambda s: _edit_motion(s, trans=np.zeros((70, 2))),
     r"motion_seq.npz: trans is float64 \[70, 2\], expected numbers of shape \[L, 3\] \(L steps; trans \[70, 2\]\)"),
    ("joints-shape", lambda s: _edit_motion(s, joints=np.zeros((70, 24, 3))),
     r"motion_seq.npz: joints is float64 \[70, 24, 3\], expected numbers of shape \[L, 22, 3\]"),
    ("joints-nan", lambda s: _edit_motion(s, joints=np.where(np.arange(70)[:, None, None] == 40, np.nan,
                                                              np.zeros((70, 22, 3)))),
     r"motion_seq.npz: joints holds NaN or infinite values at 1 of 70 steps \(first: step 40\)"),   # issue 26.9
    ("fps-60", lambda s: _edit_motion(s, fps=60),
     r"motion_seq.npz: fps 60; the benchmark's windows are 30 steps at 30 fps"),
]


@pytest.mark.parametrize("case, damage, message", CASES, ids=[c[0] for c in CASES])
def test_refusal_names_sequence_file_and_value(small: Path, tmp_path: Path, case: str,
                                               damage: Callable[[Path], None], message: str) -> None:
    damage(small / SCENE_A / SEQ_A)
    summary = import_official(small, tmp_path / "out", name="x", image_size=16, progress=False)
    assert [r.where for r in summary.refused] == [f"{SCENE_A}/{SEQ_A}"]
    line = str(summary.refused[0])
    assert "\n" not in line
    assert re.fullmatch(rf"{SCENE_A}/{SEQ_A}: {message}.*", line), line
    ds = open_dataset(summary.path)
    assert ds.sequences["sequence_id"].tolist() == [OTHER]          # the other sequence is imported
    assert ds.meta["generator"]["refused"] == [line]


def test_spots_on_a_sequence_without_collision(small: Path, tmp_path: Path) -> None:
    _spots_on_no_collision(small / SCENE_B / OTHER)
    summary = import_official(small, tmp_path / "out", name="x", image_size=16, progress=False)
    assert [str(r) for r in summary.refused] == [
        f"{SCENE_B}/{OTHER}: col_spot_timesteps.npy: lists collision data for view pelvis, but "
        "penetration_label.npy says 100 (no collision)"]


def test_summary_lists_refusals(small: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    np.save(small / SCENE_A / SEQ_A / "penetration_label.npy", np.array([11]))
    (small / SCENE_B / "empty_scene_leftover").mkdir()    # a sequence folder without files
    (small / "2azQ1b91cZZ").mkdir()                        # a scene without sequences
    (small / "__MACOSX").mkdir()                           # unzip leftovers are skipped
    import_official(small, tmp_path / "out", name="x", image_size=16)
    out = capsys.readouterr().out
    assert "read 1 of 3 sequences in 1 scenes" in out
    assert "refused 3:\n  2azQ1b91cZZ/: no sequence folders (expected 2azQ1b91cZZ/<sequence>/motion_seq.npz)\n" in out
    assert f"  {SCENE_A}/{SEQ_A}: penetration_label.npy: class 11 is not a joint class" in out
    assert f"  {SCENE_B}/empty_scene_leftover: motion_seq.npz: missing" in out
    assert "split: none written (a split needs at least 2 scenes)" in out


def test_nothing_importable(small: Path, tmp_path: Path) -> None:
    for seq in small.glob("*/*"):
        np.save(seq / "penetration_label.npy", np.array([12]))
    with pytest.raises(BenchmarkError, match=r"nothing to import from .*: 0 of 2 sequences read, with no 30-step "
                                             rf"window among them; first refusal: {SCENE_A}/{SEQ_A}: "
                                             r"penetration_label.npy: class 12"):
        import_official(small, tmp_path / "out", name="x", image_size=16, progress=False)


def test_bad_source_folders(tmp_path: Path, small: Path) -> None:
    with pytest.raises(BenchmarkError, match="official layout: folder not found"):
        import_official(tmp_path / "none", tmp_path / "out", name="x", image_size=16)
    (tmp_path / "empty").mkdir()
    with pytest.raises(BenchmarkError, match=r"no <scene>/<sequence>/motion_seq.npz in .*empty \(pass the folder that "
                                             r"holds the scene folders, e.g. copilot_dataset/\)$"):
        import_official(tmp_path / "empty", tmp_path / "out", name="x", image_size=16)
    for folder, hint in [(small / SCENE_A, "is a scene folder"), (small / SCENE_A / SEQ_A, "is a sequence folder"),
                         (small.parent, f"did you mean {small}\\?")]:
        with pytest.raises(BenchmarkError, match=f"; {folder} {hint}$" if "mean" not in hint else f"; {hint}$"):
            import_official(folder, tmp_path / "out", name="x", image_size=16)
    with pytest.raises(BenchmarkError, match="import image size must be a positive integer, got 0"):
        import_official(small, tmp_path / "out", name="x", image_size=0)
    with pytest.raises(BenchmarkError, match="import name 'synth_small' is a shipped synth tier.*synth_tiny"):
        import_official(small, tmp_path / "out", name="synth_small", image_size=16)
    assert not (tmp_path / "out").exists()


def test_import_refuses_an_existing_dataset(small: Path, tmp_path: Path) -> None:
    out = tmp_path / "old"
    out.mkdir()
    (out / "dataset.json").write_text("{}")
    with pytest.raises(BenchmarkError, match=f"import target {out} already holds a dataset; delete it or choose"):
        import_official(small, out, name="x", image_size=16)
    assert sorted(p.name for p in out.iterdir()) == ["dataset.json"]


def test_same_sequence_name_in_two_scenes(tmp_path: Path) -> None:
    twice = {SCENE_A: [SCENES[SCENE_A][0]], SCENE_B: [SCENES[SCENE_A][0], SCENES[SCENE_B][0]]}
    summary = import_official(build_release(tmp_path, twice), tmp_path / "out", name="x", image_size=16, progress=False)
    ids = sorted(open_dataset(summary.path).sequences["sequence_id"])
    assert ids == sorted([OTHER, f"{SCENE_A}_{SEQ_A}", f"{SCENE_B}_{SEQ_A}"])


def test_import_resumes(tmp_path: Path, release: Path, imported: tuple[ImportSummary, Dataset],
                        monkeypatch: pytest.MonkeyPatch) -> None:
    """A killed import keeps its finished sequences; the rerun reads only the rest, to the same dataset."""
    from benchmark.data.official import importer as official

    real, calls = official.read_sequence, []

    def dies_at_third(*args, **kwargs):
        calls.append(args[2])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(official, "read_sequence", dies_at_third)
    out = tmp_path / "readme"
    with pytest.raises(KeyboardInterrupt):
        import_official(release, out, name="readme", image_size=16, progress=False)
    calls.clear()
    monkeypatch.setattr(official, "read_sequence", lambda *a, **k: calls.append(a[2]) or real(*a, **k))
    ds = open_dataset(import_official(release, out, name="readme", image_size=16, progress=False).path, verify=True)
    assert len(calls) == 4 and not (out / "parts").exists() and not (out / "generator.json").exists()
    _, clean = imported
    assert ds.labels_sha256 == clean.labels_sha256 and ds.meta["sha256"] == clean.meta["sha256"]


def test_resume_refuses_a_changed_source(tmp_path: Path, small: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from benchmark.data.official import importer as official

    monkeypatch.setattr(official, "read_sequence", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        import_official(small, tmp_path / "out", name="x", image_size=16, progress=False)
    monkeypatch.undo()
    shutil.copytree(small / SCENE_B / OTHER, small / SCENE_B / "another_seq")
    with pytest.raises(BenchmarkError, match=r"import into .*out was started with other settings \(differs in "
                                             r"listing_sha256\); delete it or choose another name"):
        import_official(small, tmp_path / "out", name="x", image_size=16, progress=False)
    with pytest.raises(BenchmarkError, match=r"differs in image_size, listing_sha256"):
        import_official(small, tmp_path / "out", name="x", image_size=8, progress=False)


# ----------------------------------------------------------------------------- our export

@pytest.fixture(scope="module")
def exported(fake_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_official(fake_dataset, tmp_path_factory.mktemp("official") / "release")


def test_export_writes_the_readme_layout(exported: Path, fake_dataset: Dataset) -> None:
    for seq in fake_dataset.sequences.itertuples():
        d = exported / seq.scene_id / seq.sequence_id
        collided = not pd.isna(seq.collision_step)
        files = {p.name for p in d.iterdir() if p.is_file()}
        assert files == README_FILES | {"bench_extra.npz"} if collided else {"motion_seq.npz", "penetration_label.npy",
                                                                             "bench_extra.npz"}
        assert sorted(p.name for p in (d / "observations").iterdir()) == sorted(VIEWS)
        label = np.load(d / "penetration_label.npy")
        assert label.tolist() == (np.flatnonzero(seq.collision_joints).tolist() if collided else [100])
        with np.load(d / "motion_seq.npz") as z:
            assert {"fps", "gender", "floor_height", "contacts", "trans", "root_orient", "pose_body", "betas",
                    "joints", "joints_vel", "trans_vel"} == set(z.files)
            n = seq.num_steps
            assert z["trans"].shape == (n, 3) and z["joints"].shape == (n, 22, 3) and z["contacts"].shape == (n, 22)
            assert z["pose_body"].shape == (n, 63) and z["betas"].shape == (16,) and int(z["fps"]) == 30
        if collided:
            steps = np.load(d / "col_spot_timesteps.npy", allow_pickle=True)
            coords = np.load(d / "col_coords.npy", allow_pickle=True)
            assert steps.shape == coords.shape == (6,) and steps.dtype == object
            assert all(len(coords[v]) == len(steps[v]) for v in range(6))
    assert {p.name for p in (exported / "scene_0000").iterdir() if p.is_file()} == {"bench_scene_plan.json"}


def _same(back: Dataset, ds: Dataset) -> None:
    assert back.windows.drop(columns="joint").equals(ds.windows.drop(columns="joint"))
    assert np.array_equal(np.stack(back.windows["joint"]), np.stack(ds.windows["joint"]))
    assert np.array_equal(back.map_pixels, ds.map_pixels)
    assert back.labels_sha256 == ds.labels_sha256
    assert back.meta["sha256"]["frames"] == ds.meta["sha256"]["frames"]


def test_round_trip_keeps_everything(exported: Path, fake_dataset: Dataset, tmp_path: Path) -> None:
    back = open_dataset(import_official(exported, tmp_path / "back", name=fake_dataset.name, image_size=16,
                                        progress=False).path, verify=True)
    _same(back, fake_dataset)
    assert np.array_equal(back.cam_pos, fake_dataset.cam_pos) and np.array_equal(back.cam_xmat, fake_dataset.cam_xmat)
    assert back.sequences.equals(fake_dataset.sequences)
    plans, fake_plans = back.scene_plans(), fake_dataset.scene_plans()
    assert sorted(plans) == sorted(fake_plans)
    assert all(plan_to_json(plans[k]) == plan_to_json(fake_plans[k]) for k in plans)
    for seq_id in fake_dataset.sequences["sequence_id"]:
        a, b = back.sequence_arrays(seq_id), fake_dataset.sequence_arrays(seq_id)
        assert all(np.array_equal(a[k], b[k]) for k in a)
    split = split_for_dataset(back)
    assert split.path == tmp_path / "back" / f"{fake_dataset.name}.v1.json"
    check_split_matches(split, back)


def test_round_trip_on_the_readme_files_alone(exported: Path, fake_dataset: Dataset, tmp_path: Path) -> None:
    """Delete every file the README does not list: labels, windows and map pixels survive."""
    bare = Path(shutil.copytree(exported, tmp_path / "bare"))
    for p in bare.rglob("*"):
        if p.is_file() and p.name not in README_FILES and p.parent.parent.name not in ("observations", "depth"):
            p.unlink()
    assert {p.name for p in bare.rglob("*") if p.is_file() and p.suffix != ".png"} <= README_FILES
    back = open_dataset(import_official(bare, tmp_path / "back", name="bare", image_size=16, progress=False).path)
    _same(back, fake_dataset)
    assert np.isnan(back.cam_pos).all() and back.scene_plans()["scene_0001"].items == []


def test_import_at_another_size_scales_pixels(exported: Path, fake_dataset: Dataset, tmp_path: Path) -> None:
    back = open_dataset(import_official(exported, tmp_path / "back", name="x", image_size=8, progress=False).path)
    assert back.rgb.shape[3:5] == (8, 8) and back.meta["generator"]["source_image_sizes"]["rgb"] == [[16, 16]]
    assert back.labels_sha256 == fake_dataset.labels_sha256
    for row in np.flatnonzero(fake_dataset.windows["col"]):
        px = fake_dataset.window_pixels(row)
        halved = np.unique(np.column_stack([px[:, :2], px[:, 2:] // 2]), axis=0)
        assert np.array_equal(back.window_pixels(row), halved)


def _edit_extra(seq: Path, **changes: object) -> None:
    with np.load(seq / "bench_extra.npz") as z:
        extra = {k: z[k] for k in z.files}
    extra.update(changes)
    np.savez(seq / "bench_extra.npz", **{k: v for k, v in extra.items() if v is not None})


@pytest.mark.parametrize("damage, message", [
    (lambda s: (s / "bench_extra.npz").write_bytes(b"junk"), "bench_extra.npz: not an .npz archive"),
    (lambda s: _edit_extra(s, cam_pos=None), "bench_extra.npz: malformed ('cam_pos is not a file in the archive')"),
    (lambda s: _edit_extra(s, cam_pos=np.zeros((1, 6, 3))),
     r"bench_extra.npz: cam_pos [1, 6, 3] / cam_xmat [15, 6, 3, 3] / contact_points [12, 3] do not fit 15 cam_steps"),
    (lambda s: _edit_extra(s, cam_steps=np.arange(100, 115)), "bench_extra.npz: has no camera pose for step 0"),
], ids=["junk", "key", "shape", "step"])
def test_malformed_extras(exported: Path, tmp_path: Path, damage: Callable[[Path], None], message: str) -> None:
    """The extras are optional, but a broken one is refused rather than half used."""
    copy = Path(shutil.copytree(exported, tmp_path / "copy"))
    seq = copy / "scene_0001" / "scene_0001_seq_000"
    damage(seq)
    summary = import_official(copy, tmp_path / "out", name="x", image_size=16, progress=False)
    assert [str(r) for r in summary.refused] == [f"scene_0001/{seq.name}: {message}"]


def test_malformed_plan(exported: Path, tmp_path: Path) -> None:
    copy = Path(shutil.copytree(exported, tmp_path / "copy"))
    (copy / "scene_0002" / "bench_scene_plan.json").write_text("{}")
    with pytest.raises(BenchmarkError, match=r"official layout: malformed .*scene_0002/bench_scene_plan.json "
                                             r"\(KeyError 'floor_mask'\)"):
        import_official(copy, tmp_path / "out", name="x", image_size=16, progress=False)


def _collision_before_the_end(config: FakeConfig, index: int) -> SceneResult:
    """fake_simulate with 10 more steps after each collision: same windows, a longer rollout."""
    result = fake_simulate(config, index)
    for seq in result.sequences:
        if seq.collision_step is not None:
            seq.num_steps += 10
            seq.trans, seq.root_orient, seq.joints = (np.concatenate([a, np.repeat(a[-1:], 10, axis=0)])
                                                      for a in (seq.trans, seq.root_orient, seq.joints))
    return result


def test_export_ends_a_sequence_at_its_collision(tmp_path: Path) -> None:
    """The release's sequences end at their collision; an export of one that goes on keeps every label."""
    ds = open_dataset(generate_dataset(FakeConfig(name="late", num_scenes=2), tmp_path / "late", progress=False,
                                       simulate=_collision_before_the_end))
    release = export_official(ds, tmp_path / "release")
    back = open_dataset(import_official(release, tmp_path / "back", name="late", image_size=16, progress=False).path)
    assert back.labels_sha256 == ds.labels_sha256
    hit = ds.sequences.dropna(subset=["collision_step"])
    assert (hit["num_steps"] == hit["collision_step"] + 11).all()
    got = back.sequences.set_index("sequence_id").loc[hit["sequence_id"]]
    assert (got["num_steps"].to_numpy() == hit["collision_step"].to_numpy() + 1).all()


def test_a_fixed_source_is_read_again_on_resume(small: Path, tmp_path: Path) -> None:
    """Issue 26.9: a failed import kept its refusals after the source was fixed (stale parts/*.json)."""
    seq = small / SCENE_A / SEQ_A
    backup = (seq / "motion_seq.npz").read_bytes()
    (seq / "motion_seq.npz").write_bytes(b"junk")
    other = small / SCENE_B / OTHER
    other_backup = (other / "motion_seq.npz").read_bytes()
    (other / "motion_seq.npz").write_bytes(b"junk")          # every sequence refused: the import fails
    with pytest.raises(BenchmarkError, match="nothing to import"):
        import_official(small, tmp_path / "out", name="x", image_size=16, progress=False)
    (seq / "motion_seq.npz").write_bytes(backup)
    (other / "motion_seq.npz").write_bytes(other_backup)
    summary = import_official(small, tmp_path / "out", name="x", image_size=16, progress=False)
    assert summary.refused == [] and summary.read == summary.sequences
