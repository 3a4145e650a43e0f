"""Write our datasets in the release layout (plus the ``bench_*`` files the release lacks)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from benchmark.atomic import atomic_write_json
from benchmark.constants import FPS, INPUT_FRAMES, OFFICIAL_NO_COLLISION, VIEWS
from benchmark.data import format as fmt
from benchmark.data.official.layout import (
    CONTACT_HEIGHT,
    CONTACT_SPEED,
    COORDS_FILE,
    DEPTH_DIR,
    EXTRA_FILE,
    LABEL_FILE,
    MOTION_FILE,
    MOTION_KEYS,
    PLAN_FILE,
    RGB_DIR,
    SPOT_FILE,
)
from benchmark.errors import BenchmarkError


def _per_view(entries: list[Any]) -> np.ndarray:
    """A (6,) object array, one entry per view in VIEWS order, as the release stores them."""
    out = np.empty(len(VIEWS), dtype=object)
    for v, entry in enumerate(entries):
        out[v] = entry
    return out


def humor_contacts(joints: np.ndarray) -> np.ndarray:
    """[L, 22] HuMoR contact flags: joint nearly still and near the floor (z = 0), HuMoR's thresholds."""
    speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1)
    speed = np.concatenate([speed, speed[-1:]])
    contacts = np.zeros(joints.shape[:2])
    for j, height in CONTACT_HEIGHT.items():
        contacts[:, j] = (speed[:, j] < CONTACT_SPEED) & (joints[:, j, 2] < height)
    return contacts


def humor_motion(arrays: dict[str, np.ndarray], steps: int) -> dict[str, np.ndarray]:
    """The HuMoR keys our walker can fill: ``pose_body``/``betas`` are zeros (it is not an SMPL body)."""
    trans, root_orient, joints = (np.asarray(arrays[k][:steps], np.float64) for k in MOTION_KEYS)
    return {"fps": np.int64(FPS), "gender": np.str_("neutral"), "floor_height": np.float64(0.0),
            "contacts": humor_contacts(joints), "trans": trans, "root_orient": root_orient,
            "pose_body": np.zeros((steps, 63)), "betas": np.zeros(16), "joints": joints,
            "joints_vel": np.gradient(joints, 1 / FPS, axis=0), "trans_vel": np.gradient(trans, 1 / FPS, axis=0)}


def _write_png(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
        raise BenchmarkError(f"could not write {path}")


def export_official(dataset: fmt.Dataset, out: Path) -> Path:
    """Write every sequence of ``dataset`` in the release layout under ``out`` (plus ``bench_*`` extras);
    ``out`` must be new or empty, so an export never mixes with other files."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BenchmarkError(f"export-official out={out} is not an empty folder; choose a new one or empty it")
    for scene_id, plan in sorted(dataset.scene_plans().items()):
        atomic_write_json(out / scene_id / PLAN_FILE, fmt.plan_to_json(plan), indent=1, sort_keys=False)
    rows_of = dataset.windows.groupby("sequence_id", sort=False).indices  # table rows of each sequence
    no_rows = np.zeros(0, np.int64)
    with dataset.sequence_reader() as read_sequence:
        for seq in tqdm(dataset.sequences.itertuples(index=False), total=len(dataset.sequences), desc="export",
                        unit="sequence"):
            _export_sequence(dataset, seq, read_sequence(seq.sequence_id), rows_of.get(seq.sequence_id, no_rows),
                             out / seq.scene_id / seq.sequence_id)
    return out


def _export_sequence(dataset: fmt.Dataset, seq: Any, arrays: dict[str, np.ndarray], rows: np.ndarray, d: Path) -> None:
    """One sequence folder: its windows' input frames, HuMoR motion, labels, per-view map pixels, extras."""
    w = dataset.windows
    steps, cam_pos, cam_xmat = [], [], []
    spots: list[dict[int, np.ndarray]] = [{} for _ in VIEWS]   # per view: step -> [K, 2] (x, y) pixels
    for view in VIEWS:
        (d / RGB_DIR / view).mkdir(parents=True, exist_ok=True)
        (d / DEPTH_DIR / view).mkdir(parents=True, exist_ok=True)
    for r in rows:
        start, pixels = int(w["start_step"].iat[r]), dataset.window_pixels(r)
        for f, offset in enumerate(INPUT_FRAMES):
            step = start + offset
            steps.append(step)
            cam_pos.append(dataset.cam_pos[r, :, f])
            cam_xmat.append(dataset.cam_xmat[r, :, f])
            for v, view in enumerate(VIEWS):
                rgb = np.ascontiguousarray(dataset.rgb[r, v, f][..., ::-1])
                _write_png(d / RGB_DIR / view / f"{step:05d}.png", rgb)
                _write_png(d / DEPTH_DIR / view / f"{step:05d}.png", np.asarray(dataset.depth[r, v, f]))
                at = pixels[(pixels[:, 0] == v) & (pixels[:, 1] == f)]
                if len(at):
                    spots[v][step] = at[:, [3, 2]].astype(np.int64)
    collided = not pd.isna(seq.collision_step)
    # The release's sequences end at their collision (docs/data.md), so the motion is cut there:
    # every window of the sequence lies before the collision, so none is lost.
    steps_kept = int(seq.collision_step) + 1 if collided else int(seq.num_steps)
    np.savez(d / MOTION_FILE, **humor_motion(arrays, steps_kept))
    classes = np.flatnonzero(np.asarray(seq.collision_joints)).astype(np.int64)
    np.save(d / LABEL_FILE, classes if collided else np.array([OFFICIAL_NO_COLLISION], np.int64))
    if collided:
        np.save(d / SPOT_FILE, _per_view([np.array(sorted(s), np.int64) for s in spots]), allow_pickle=True)
        np.save(d / COORDS_FILE, _per_view([[s[k] for k in sorted(s)] for s in spots]), allow_pickle=True)
    np.savez(d / EXTRA_FILE, cam_steps=np.array(steps, np.int64),
             cam_pos=np.array(cam_pos, np.float32).reshape(-1, len(VIEWS), 3),
             cam_xmat=np.array(cam_xmat, np.float32).reshape(-1, len(VIEWS), 3, 3),
             contact_points=np.asarray(arrays["contact_points"], np.float64).reshape(-1, 3), body=np.str_(seq.body))
