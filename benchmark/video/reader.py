"""Read a video with OpenCV and put it on the model's clock: one frame per 30 Hz step.

Frames are streamed (never the whole video in memory): step ``k`` (time ``k / 30`` s) takes
the source frame nearest in time, index ``floor(k * fps / 30 + 1/2)``, so a 60 fps video drops
every other frame and a 15 fps video repeats each one.
"""
from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from benchmark.constants import FPS
from benchmark.errors import BenchmarkError

VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg", ".wmv")
#: A pixel whose channels differ by more than this is coloured; codec noise on grey video stays below.
COLOUR_SPREAD = 16


@dataclass(frozen=True, kw_only=True)
class VideoInfo:
    path: Path
    fps: float


def open_video(path: Path) -> tuple[cv2.VideoCapture, VideoInfo]:
    """Open ``path`` or raise a one-line BenchmarkError naming it (the one place a video path is checked)."""
    if not path.is_file():
        raise BenchmarkError(f"video {path} does not exist or is not a file "
                             "(give a video file or a folder of videos)")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise BenchmarkError(f"cannot read video {path}: OpenCV cannot decode it (not a video, or a codec it lacks)")
    fps = float(capture.get(cv2.CAP_PROP_FPS))
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        capture.release()
        raise BenchmarkError(f"video {path} reports frame rate {fps}; need 0 < fps <= 1000 to resample to {FPS} Hz")
    return capture, VideoInfo(path=path, fps=fps)


def resampled_frames(capture: cv2.VideoCapture, info: VideoInfo) -> Iterator[np.ndarray]:
    """BGR frames, one per 30 Hz step, until the video ends; raises if it has no frame at all."""
    index, frame = -1, None
    step = 0
    while True:
        target = math.floor(step * info.fps / FPS + 0.5)  # nearest in time, ties to the later frame
        while index < target:
            ok, frame = capture.read()
            if not ok:
                if index < 0:
                    raise BenchmarkError(f"video {info.path} has no frames OpenCV can decode")
                return
            index += 1
        assert frame is not None
        yield frame
        step += 1


def center_square(frame: np.ndarray) -> np.ndarray:
    """The largest centred square of ``frame`` (the model sees square images)."""
    h, w = frame.shape[:2]
    side = min(h, w)
    top, left = (h - side) // 2, (w - side) // 2
    return frame[top: top + side, left: left + side]


def is_colour(image: np.ndarray) -> bool:
    """True when any pixel of a 3-channel image has channels further apart than COLOUR_SPREAD."""
    return bool((image.max(axis=-1).astype(np.int16) - image.min(axis=-1)).max() > COLOUR_SPREAD)
