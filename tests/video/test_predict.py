"""`predict` on small videos written here with cv2.VideoWriter and tiny untrained checkpoints."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf

from benchmark.constants import JOINTS, NUM_JOINTS
from benchmark.errors import BenchmarkError
from benchmark.eval.checkpoint import save_model
from benchmark.registry import build_adapter
from benchmark.video.predict import OVERLAY_SIZE, model_input, predict_command, predict_videos
from benchmark.video.reader import open_video, resampled_frames

IMAGE = 32


def _checkpoint(folder: Path, *, name: str = "copilot_3d_st", views: str = "root", modality: str = "rgb",
                map: bool = True) -> Path:
    adapter = build_adapter(name, views=views, modality=modality, map=map, image_size=IMAGE, size="tiny")
    cfg = {"name": name, "views": views, "modality": modality, "map": map, "size": "tiny", "options": {}}
    path = folder / f"{name}-{views}-{modality}-{map}" / "model.pt"
    save_model(path, adapter=adapter, model_cfg=cfg, image_size=IMAGE, meta={})
    return path


def _write(path: Path, frames: list[np.ndarray], *, fps: float = 30.0, fourcc: str = "mp4v") -> Path:
    h, w = frames[0].shape[:2] if frames else (32, 32)
    colour = not frames or frames[0].ndim == 3
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h), colour)
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def _colour_frames(n: int, *, size: tuple[int, int] = (48, 64)) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 256, (*size, 3), dtype=np.uint8) for _ in range(n)]


def _grey_frames(n: int) -> list[np.ndarray]:
    return [np.full((32, 32), 20 + 3 * i, np.uint8) for i in range(n)]


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("ckpt")
    return {"map": _checkpoint(root), "nomap": _checkpoint(root, map=False),
            "depth": _checkpoint(root, modality="depth"),
            "six": _checkpoint(root, name="copilot_4d_stv_full", views="all")}


def test_predict_writes_overlay_and_parquet(models, tmp_path):
    video = _write(tmp_path / "walk.mp4", _colour_frames(45))
    report = predict_videos(models["map"], video, tmp_path / "out")
    (result,) = report.results
    assert result.steps == 45 and result.windows == 3  # window starts 0, 6, 12 (the last needs steps 12..41)
    table = pd.read_parquet(report.predictions)
    assert list(table["start_step"]) == [0, 6, 12] and set(table["video"]) == {"walk.mp4"}
    assert table["col_prob"].between(0, 1).all() and all(len(p) == NUM_JOINTS for p in table["joint_prob"])
    assert table["top_joint"].isin(JOINTS).all() and table["map_peak_x"].between(0, 1).all()
    np.testing.assert_allclose(table["end_s"] - table["start_s"], 29 / 30)
    capture = cv2.VideoCapture(str(result.overlay))
    n = 0
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        assert frame.shape == (OVERLAY_SIZE, OVERLAY_SIZE, 3)
        n += 1
    assert result.overlay.name == "walk.overlay.mp4" and n == 45
    assert not list((tmp_path / "out").glob(".*"))  # no partial file left behind


def test_a_nan_output_is_one_line_naming_the_adapter(tmp_path):
    from benchmark.eval.checkpoint import load_model

    path = _checkpoint(tmp_path)
    adapter, ckpt = load_model(path)
    with torch.no_grad():
        adapter.head[-1].bias.fill_(float("nan"))  # col and joint logits become NaN
    save_model(path, adapter=adapter, model_cfg=ckpt["model"], image_size=IMAGE, meta={})
    video = _write(tmp_path / "walk.mp4", _colour_frames(45))
    with pytest.raises(BenchmarkError, match="^adapter 'copilot_3d_st': col_logit contains non-finite values"):
        predict_videos(path, video, tmp_path / "out")


def test_model_without_maps_works_and_stride_is_honoured(models, tmp_path):
    video = _write(tmp_path / "clip.avi", _colour_frames(35), fourcc="MJPG")
    report = predict_videos(models["nomap"], video, tmp_path / "out", stride_frames=1)
    table = pd.read_parquet(report.predictions)
    assert list(table["start_step"]) == list(range(6)) and table["map_peak_x"].isna().all()
    assert report.results[0].overlay.exists()


@pytest.mark.parametrize(("fps", "expected"), [(60.0, [0, 2, 4, 6]), (15.0, [0, 1, 1, 2, 2, 3])])
def test_frames_are_resampled_to_30hz_by_timestamp(tmp_path, fps, expected):
    frames = [np.full((16, 16, 3), 8 * i, np.uint8) for i in range(30)]
    capture, info = open_video(_write(tmp_path / "ramp.avi", frames, fps=fps, fourcc="MJPG"))
    got = [int(round(f.mean() / 8)) for f, _ in zip(resampled_frames(capture, info), expected)]
    assert got == expected


def test_depth_model_reads_grey_video(models, tmp_path):
    video = _write(tmp_path / "depth.avi", _grey_frames(30), fourcc="MJPG")
    report = predict_videos(models["depth"], video, tmp_path / "out")
    assert report.results[0].windows == 1


@pytest.mark.parametrize(("model", "make", "message"), [
    ("map", lambda d: d / "missing.mp4", "does not exist or is not a file"),
    ("map", lambda d: (d / "junk.mp4").write_bytes(b"not a video" * 50) and d / "junk.mp4", "cannot read video"),
    ("map", lambda d: _write(d / "empty.avi", [], fourcc="MJPG"), "has no frames"),
    ("map", lambda d: _write(d / "short.mp4", _colour_frames(20)), "too short: 20 steps"),
    ("map", lambda d: _write(d / "grey.avi", _grey_frames(30), fourcc="MJPG"), "grey-scale only"),
    ("depth", lambda d: _write(d / "colour.mp4", _colour_frames(30)),
     "in colour but the checkpoint's model reads depth"),
])
def test_bad_video_gets_one_line_error_naming_it(models, tmp_path, model, make, message):
    video = make(tmp_path)
    with pytest.raises(BenchmarkError, match=message) as exc:
        predict_videos(models[model], video, tmp_path / "out")
    text = str(exc.value)
    assert video.name in text and "\n" not in text
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_open_video_refuses_a_folder(tmp_path):
    with pytest.raises(BenchmarkError, match=f"video {tmp_path} does not exist or is not a file"):
        open_video(tmp_path)


def test_depth_input_is_rounded_to_millimetres_like_the_stored_data():
    from benchmark.data.format import DEPTH_SCALE, depth_to_mm

    grey = np.arange(IMAGE * IMAGE, dtype=np.int64).reshape(IMAGE, IMAGE) % 256
    small = np.repeat(grey[..., None], 3, axis=-1).astype(np.uint8)
    x = model_input(small, "depth", 10.0)
    assert tuple(x.shape) == (1, IMAGE, IMAGE) and x.dtype == torch.float32
    expected = depth_to_mm(grey / 255.0 * 10.0).astype(np.float32) / np.float32(DEPTH_SCALE)
    np.testing.assert_array_equal(x[0].numpy(), expected)
    assert float(x[0, 0, 1]) == pytest.approx(0.039)             # 1 / 255 * 10 m = 39.2 mm -> 39 mm


def test_rgb_input_is_rgb_in_unit_range():
    small = np.zeros((IMAGE, IMAGE, 3), np.uint8)
    small[..., 0] = 255                                          # blue in OpenCV's BGR
    x = model_input(small, "rgb", 10.0)
    assert tuple(x.shape) == (3, IMAGE, IMAGE)
    assert x[2].eq(1.0).all() and x[:2].eq(0.0).all()


def test_frames_to_input_names_the_bad_modality():
    from benchmark.data.loader import frames_to_input

    with pytest.raises(BenchmarkError, match="unknown modality 'thermal'.*depth, rgb"):
        frames_to_input(np.zeros((2, 2), np.uint16), "thermal")


def test_multi_view_model_is_refused_naming_its_views(models, tmp_path):
    video = _write(tmp_path / "walk.mp4", _colour_frames(30))
    with pytest.raises(BenchmarkError, match="root-view model.*6 views: pelvis, head, left_wrist"):
        predict_videos(models["six"], video, tmp_path / "out")


@pytest.mark.parametrize("stride", [0, -3, 2.5, True])
def test_bad_stride_is_refused(models, tmp_path, stride):
    with pytest.raises(BenchmarkError, match=f"stride_frames must be .* got {stride!r}"):
        predict_videos(models["map"], tmp_path, tmp_path / "out", stride_frames=stride)


def test_bad_depth_scale_is_refused(models, tmp_path):
    with pytest.raises(BenchmarkError, match="depth_max_m must be > 0 metres, got 0"):
        predict_videos(models["depth"], tmp_path, tmp_path / "out", depth_max_m=0)


def test_folder_without_videos_is_refused(models, tmp_path):
    (tmp_path / "notes.txt").write_text("hi")
    with pytest.raises(BenchmarkError, match=r"no video files in folder .*\.mp4"):
        predict_videos(models["map"], tmp_path, tmp_path / "out")


def test_folder_with_a_bad_file_processes_the_rest_and_command_fails(models, tmp_path, capsys):
    folder = tmp_path / "videos"
    folder.mkdir()
    _write(folder / "a.mp4", _colour_frames(30))
    _write(folder / "a.avi", _colour_frames(31), fourcc="MJPG")
    _write(folder / "b.mp4", _colour_frames(10))
    report = predict_videos(models["map"], folder, tmp_path / "out")
    assert [r.video.name for r in report.results] == ["a.avi", "a.mp4"]
    assert {r.overlay.name for r in report.results} == {"a_avi.overlay.mp4", "a_mp4.overlay.mp4"}
    assert [f.video.name for f in report.failures] == ["b.mp4"] and "too short" in report.failures[0].message
    assert set(pd.read_parquet(report.predictions)["video"]) == {"a.mp4", "a.avi"}
    cfg = OmegaConf.create({"checkpoint": str(models["map"]), "video": str(folder), "out": str(tmp_path / "cli")})
    with pytest.raises(BenchmarkError, match=r"1 of 3 videos failed \(b.mp4\)"):
        predict_command(cfg)
    printed = capsys.readouterr().out
    assert "FAILED video" in printed and "a.mp4: 1 windows" in printed
    assert (tmp_path / "cli" / "predictions.parquet").exists()


def test_command_needs_checkpoint_and_video():
    with pytest.raises(BenchmarkError, match="predict needs checkpoint=.* and video="):
        predict_command(OmegaConf.create({"checkpoint": None, "video": None, "out": None}))


def test_cli_predict_runs_end_to_end(models, tmp_path, capsys):
    from benchmark.cli import main

    video = _write(tmp_path / "walk.mp4", _colour_frames(30))
    main(["predict", f"checkpoint={models['map'].parent}", f"video={video}", f"out={tmp_path / 'o'}",
          "+stride_frames=3"])
    assert "walk.mp4: 1 windows" in capsys.readouterr().out
    assert (tmp_path / "o" / "walk.overlay.mp4").exists()


_CAPTURE = cv2.VideoCapture  # the real class; the test patches the module attribute


class _NoFrameRate:
    """A real capture that reports frame rate 0, as some broken containers do."""

    def __init__(self, path: str) -> None:
        self._capture = _CAPTURE(path)

    def get(self, prop: int) -> float:
        return 0.0 if prop == cv2.CAP_PROP_FPS else self._capture.get(prop)

    def __getattr__(self, name: str) -> object:
        return getattr(self._capture, name)


def test_unusable_frame_rate_is_refused(models, tmp_path, monkeypatch):
    video = _write(tmp_path / "nofps.mp4", _colour_frames(30))
    monkeypatch.setattr("benchmark.video.reader.cv2.VideoCapture", _NoFrameRate)
    with pytest.raises(BenchmarkError, match="nofps.mp4 reports frame rate 0.0; need 0 < fps <= 1000"):
        predict_videos(models["map"], video, tmp_path / "out")


class _NoEncoder:
    def __init__(self, *args: object) -> None:
        pass

    def isOpened(self) -> bool:
        return False

    def release(self) -> None:
        pass


def test_missing_encoder_is_reported(models, tmp_path, monkeypatch):
    video = _write(tmp_path / "walk.mp4", _colour_frames(30))
    monkeypatch.setattr("benchmark.video.predict.cv2.VideoWriter", _NoEncoder)
    with pytest.raises(BenchmarkError, match="cannot write overlay .*walk.overlay.mp4: OpenCV has no 'mp4v' encoder"):
        predict_videos(models["map"], video, tmp_path / "out")


def test_predict_names_joints_with_the_decision_beside_the_checkpoint(tmp_path):
    """A ``decision.json`` fitted for this checkpoint moves the joint probabilities as evaluation does
    (each threshold to 0.5); one fitted for another checkpoint is refused; without one, 0.5 stays."""
    import shutil

    from benchmark.atomic import sha256_file
    from benchmark.eval.decision import JointDecision, write_decision
    from benchmark.metrics.decision import apply_thresholds
    from benchmark.results.runs import decision_beside

    path = _checkpoint(tmp_path / "a")
    video = _write(tmp_path / "walk.mp4", _colour_frames(40))
    plain = predict_videos(path, video, tmp_path / "plain")
    assert plain.joint_decision == "fixed" and "joint decision: fixed (0.5)" in plain.summary()
    thresholds = tuple(0.05 + 0.09 * j for j in range(NUM_JOINTS))
    write_decision(JointDecision(rule="val", thresholds=thresholds, checkpoint_sha256=sha256_file(path)),
                   decision_beside(path))
    fitted = predict_videos(path, video, tmp_path / "fitted")
    assert fitted.joint_decision == "val" and "joint decision: val" in fitted.summary()
    raw = np.stack(pd.read_parquet(plain.predictions)["joint_prob"].to_numpy())
    moved = np.stack(pd.read_parquet(fitted.predictions)["joint_prob"].to_numpy())
    np.testing.assert_allclose(moved, apply_thresholds(raw, thresholds))
    assert ((moved >= 0.5) == (raw >= np.asarray(thresholds))).all()
    other = _checkpoint(tmp_path / "b")
    shutil.copy(decision_beside(path), decision_beside(other))
    with pytest.raises(BenchmarkError, match="was fitted for checkpoint sha256 .* not this one"):
        predict_videos(other, video, tmp_path / "other")
