"""`copilot-bench predict checkpoint=RUN video=FILE|DIR [out=DIR]`: a root-view model on real videos.

The model runs causally, as it would on a headset: the video is put on the 30 Hz clock, and
each time a 30-step window completes (every ``stride_frames`` steps) the model sees that
window's input frames (``INPUT_FRAMES``) and its prediction is shown until the next one.
Outputs, in ``out``: ``<video stem>.overlay.mp4`` per video (frames at 30 Hz with the
predicted heatmap of the window's last input frame, the collision probability and the top
joints) and one ``predictions.parquet`` with a row per window of every video.

A folder is processed file by file; a bad file is reported and skipped, and the command
exits with status 2 after the others are written (see docs/video.md).
"""
from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import torch
from torch import nn
from tqdm.auto import tqdm

from benchmark.atomic import atomic_write_bytes
from benchmark.constants import FPS, INPUT_FRAMES, JOINTS, WINDOW
from benchmark.contract import call_adapter, map_probs
from benchmark.data.format import depth_to_mm
from benchmark.data.loader import frames_to_input
from benchmark.draw import blend_heatmap
from benchmark.errors import BenchmarkError
from benchmark.eval.decision import JointDecision
from benchmark.video.reader import VIDEO_SUFFIXES, center_square, is_colour, open_video, resampled_frames

DEFAULT_OUT = Path("predictions/video")
PREDICTIONS_FILE = "predictions.parquet"
#: 5 Hz: a new prediction for every frame the model's own input sampling adds.
DEFAULT_STRIDE = 6
#: Grey level 255 of a depth video means this many metres (grey level g -> g / 255 * DEPTH_VIDEO_MAX_M).
DEPTH_VIDEO_MAX_M = 10.0
OVERLAY_SIZE = 256
TOP_JOINTS = 3
_FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True, kw_only=True)
class VideoResult:
    video: Path
    overlay: Path
    fps: float
    steps: int  # 30 Hz steps the video spans
    windows: int


@dataclass(frozen=True, kw_only=True)
class VideoFailure:
    video: Path
    message: str


@dataclass(kw_only=True)
class VideoReport:
    """What ``predict_videos`` wrote; ``failures`` lists skipped files of a folder."""

    predictions: Path | None
    #: How the joints were named: ``val`` (the checkpoint's fitted thresholds) or ``fixed`` (0.5).
    joint_decision: str = "fixed"
    results: list[VideoResult] = field(default_factory=list)
    failures: list[VideoFailure] = field(default_factory=list)

    def summary(self) -> str:
        lines = [f"{r.video.name}: {r.windows} windows, overlay {r.overlay}" for r in self.results]
        lines.append(f"joint decision: {self.joint_decision}"
                     + (" (the thresholds beside the checkpoint)" if self.joint_decision == "val" else " (0.5)"))
        lines += [f"FAILED {f.message}" for f in self.failures]
        if self.predictions is not None:
            lines.append(f"predictions: {self.predictions}")
        return "\n".join(lines)


@dataclass(frozen=True, kw_only=True)
class RootModel:
    """A loaded single-view checkpoint and what predict needs to feed it: the joint decision that
    travels with it (``decision.json`` beside ``model.pt``, benchmark.eval.decision), so the joints
    shown and written are named as the board's evaluation of that checkpoint names them."""

    adapter: nn.Module
    image_size: int
    modality: str
    decision: JointDecision


def load_root_model(checkpoint: Path) -> RootModel:
    """The checkpoint's adapter; predict has one camera, so only single-view models are accepted."""
    from benchmark.atomic import sha256_file
    from benchmark.eval.checkpoint import load_model, resolve_checkpoint
    from benchmark.eval.decision import decision_for_checkpoint

    adapter, ckpt = load_model(checkpoint)
    views = tuple(adapter.views)
    if len(views) != 1:
        raise BenchmarkError(f"predict needs a root-view model (views=root), but {checkpoint} reads "
                             f"{len(views)} views: {', '.join(views)}")
    file = resolve_checkpoint(checkpoint)
    decision = decision_for_checkpoint(file, checkpoint_sha256=sha256_file(file))
    return RootModel(adapter=adapter, image_size=int(ckpt["image_size"]), modality=str(adapter.modality),
                     decision=decision)


def list_videos(video: Path) -> list[Path]:
    """A folder's files with a video suffix (sorted), or anything else as given (``open_video`` checks it)."""
    if video.is_dir():
        files = sorted(p for p in video.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES)
        if not files:
            raise BenchmarkError(f"no video files in folder {video} (looked for {', '.join(VIDEO_SUFFIXES)})")
        return files
    return [video]


def _overlay_names(videos: list[Path]) -> dict[Path, str]:
    """``<stem>.overlay.mp4``, with the suffix kept in the name when two videos share a stem."""
    stems = [v.stem for v in videos]
    return {v: f"{v.stem if stems.count(v.stem) == 1 else v.name.replace('.', '_')}.overlay.mp4" for v in videos}


def model_input(small_bgr: np.ndarray, modality: str, depth_max_m: float) -> torch.Tensor:
    """One step's model frame ``[C, S, S]`` from the resized square crop, as training data is converted:
    RGB from BGR; depth from grey level g as g / 255 * depth_max_m metres, rounded to the stored millimetres."""
    if modality == "depth":
        return frames_to_input(depth_to_mm(small_bgr[..., 0] / 255.0 * depth_max_m), modality)
    return frames_to_input(cv2.cvtColor(small_bgr, cv2.COLOR_BGR2RGB), modality)


@dataclass
class _Prediction:
    col_prob: float
    joint_prob: np.ndarray
    heat: np.ndarray | None  # the last input frame's map


@torch.no_grad()
def _run_window(model: RootModel, window: list[torch.Tensor]) -> _Prediction:
    frames = torch.stack([window[i] for i in INPUT_FRAMES])[None, None]
    out = call_adapter(model.adapter, frames)
    heat = None if out.map_logits is None else map_probs(out.map_logits[0, 0, -1]).numpy()
    joint = torch.sigmoid(out.joint_logits[0]).numpy().astype(np.float64)
    return _Prediction(col_prob=float(torch.sigmoid(out.col_logit[0])),
                       joint_prob=model.decision.apply_joint(joint[None])[0], heat=heat)


def _draw(square_bgr: np.ndarray, prediction: _Prediction | None, step: int) -> np.ndarray:
    """One overlay frame: the heatmap blended on the (square) video frame and the prediction as text."""
    frame = cv2.resize(square_bgr, (OVERLAY_SIZE, OVERLAY_SIZE), interpolation=cv2.INTER_AREA)
    lines = [f"t={step / FPS:.2f}s"]
    colour = (255, 255, 255)
    if prediction is None:
        lines.append(f"waiting for {WINDOW / FPS:.1f} s of video")
    else:
        if prediction.heat is not None:
            frame = blend_heatmap(frame[..., ::-1], prediction.heat)[..., ::-1].copy()
        colour = (0, 0, 255) if prediction.col_prob >= 0.5 else (0, 255, 0)
        lines.append(f"collision {prediction.col_prob:.2f}")
        top = np.argsort(-prediction.joint_prob)[:TOP_JOINTS]
        lines += [f"{JOINTS[j]} {prediction.joint_prob[j]:.2f}" for j in top]
    band = frame[: 8 + 16 * len(lines), :150]
    band[:] = (band * 0.45).astype(np.uint8)  # a dark backdrop keeps the text legible on any scene
    for i, text in enumerate(lines):
        cv2.putText(frame, text, (6, 16 + 16 * i), _FONT, 0.45, colour if i == 1 else (255, 255, 255), 1, cv2.LINE_AA)
    return frame


def _row(video_name: str, index: int, start: int, prediction: _Prediction) -> dict[str, Any]:
    peak_x = peak_y = float("nan")
    if prediction.heat is not None:
        y, x = np.unravel_index(int(prediction.heat.argmax()), prediction.heat.shape)
        peak_x, peak_y = (x + 0.5) / prediction.heat.shape[1], (y + 0.5) / prediction.heat.shape[0]
    return {"video": video_name, "window_index": index, "start_step": start, "start_s": start / FPS,
            "end_s": (start + WINDOW - 1) / FPS, "col_prob": prediction.col_prob,
            "joint_prob": prediction.joint_prob.tolist(), "top_joint": JOINTS[int(prediction.joint_prob.argmax())],
            "map_peak_x": peak_x, "map_peak_y": peak_y}


def predict_video(model: RootModel, path: Path, overlay: Path, *, stride_frames: int,
                  depth_max_m: float = DEPTH_VIDEO_MAX_M) -> tuple[VideoResult, list[dict[str, Any]]]:
    """One video -> overlay file + per-window rows; the overlay appears only when the video was fine."""
    capture, info = open_video(path)
    partial = overlay.with_name(f".{overlay.stem}.partial.mp4")
    overlay.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(partial), cv2.VideoWriter_fourcc(*"mp4v"), float(FPS), (OVERLAY_SIZE,) * 2)
    rows: list[dict[str, Any]] = []
    try:
        if not writer.isOpened():
            raise BenchmarkError(f"cannot write overlay {overlay}: OpenCV has no 'mp4v' encoder here")
        window: deque[torch.Tensor] = deque(maxlen=WINDOW)
        prediction, steps, coloured = None, 0, False
        estimate = max(int(capture.get(cv2.CAP_PROP_FRAME_COUNT) / info.fps * FPS), 0) or None  # -1: unknown
        for step, frame in enumerate(tqdm(resampled_frames(capture, info), total=estimate, unit="step",
                                          desc=path.name, leave=False)):
            square = center_square(frame)
            small = cv2.resize(square, (model.image_size,) * 2, interpolation=cv2.INTER_AREA)
            coloured = coloured or is_colour(small)
            if coloured and model.modality == "depth":
                raise BenchmarkError(f"video {path} is in colour but the checkpoint's model reads depth; give a "
                                     f"grey-scale depth video (grey level g = g / 255 * {depth_max_m} m)")
            window.append(model_input(small, model.modality, depth_max_m))
            start = step - WINDOW + 1
            if start >= 0 and start % stride_frames == 0:
                prediction = _run_window(model, list(window))
                rows.append(_row(path.name, len(rows), start, prediction))
            writer.write(_draw(square, prediction, step))
            steps = step + 1
        if steps < WINDOW:
            raise BenchmarkError(f"video {path} is too short: {steps} steps at {FPS} Hz ({steps / FPS:.2f} s at "
                                 f"{info.fps:g} fps); one window needs {WINDOW} steps ({WINDOW / FPS:.1f} s)")
        if model.modality == "rgb" and not coloured:
            raise BenchmarkError(f"video {path} is grey-scale only but the checkpoint's model reads RGB; give a "
                                 "colour video, or use a depth model (modality=depth) for grey-scale depth videos")
        writer.release()
        os.replace(partial, overlay)
    finally:
        capture.release()
        writer.release()
        partial.unlink(missing_ok=True)
    return VideoResult(video=path, overlay=overlay, fps=info.fps, steps=steps, windows=len(rows)), rows


def predict_videos(checkpoint: Path, video: Path, out: Path, *, stride_frames: int | None = None,
                   depth_max_m: float = DEPTH_VIDEO_MAX_M) -> VideoReport:
    """Run a root-view checkpoint over a video file or every video of a folder.

    A single bad file raises its BenchmarkError; in a folder, bad files are collected in
    ``report.failures`` and the rest are still processed.
    """
    stride = DEFAULT_STRIDE if stride_frames is None else stride_frames
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise BenchmarkError(f"stride_frames must be a whole number of 30 Hz steps >= 1, got {stride_frames!r}")
    if not depth_max_m > 0:
        raise BenchmarkError(f"depth_max_m must be > 0 metres, got {depth_max_m!r}")
    model = load_root_model(checkpoint)
    videos = list_videos(video)
    names = _overlay_names(videos)
    report = VideoReport(predictions=None, joint_decision=model.decision.rule)
    rows: list[dict[str, Any]] = []
    for path in tqdm(videos, desc="videos", unit="video", disable=len(videos) == 1):
        try:
            result, video_rows = predict_video(model, path, out / names[path], stride_frames=stride,
                                               depth_max_m=depth_max_m)
        except BenchmarkError as exc:
            if not video.is_dir():
                raise
            report.failures.append(VideoFailure(video=path, message=str(exc)))
            continue
        report.results.append(result)
        rows.extend(video_rows)
    if report.results:
        report.predictions = out / PREDICTIONS_FILE
        atomic_write_bytes(report.predictions, pd.DataFrame(rows).to_parquet(index=False))
    return report


def predict_command(cfg: Any) -> None:
    """CLI entry: ``checkpoint=``, ``video=``, ``out=`` (default predictions/video), optional ``+stride_frames=``."""
    if not cfg.checkpoint or not cfg.video:
        raise BenchmarkError("predict needs checkpoint=<run folder or model.pt> and video=<file or folder>")
    stride = cfg.get("stride_frames")
    report = predict_videos(Path(cfg.checkpoint), Path(cfg.video), Path(cfg.out or DEFAULT_OUT),
                            stride_frames=stride)
    print(report.summary())
    if report.failures:
        names = ", ".join(f.video.name for f in report.failures)
        raise BenchmarkError(f"{len(report.failures)} of {len(report.failures) + len(report.results)} videos "
                             f"failed ({names}); see the FAILED lines above")
