"""The authors' release layout (``<scene>/<sequence>/...``): export native datasets, import it back.

The release's per-file semantics are undocumented; docs/data.md states the interpretation used
here. The importer recomputes windows, labels and heatmap pixels from what it reads (the touched
points are re-projected with the stored camera poses and tested against the depth PNGs), so a
reader of the real release and the round-trip test exercise the same code.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from benchmark.atomic import atomic_write_json, read_json
from benchmark.constants import INPUT_FRAMES, NUM_JOINTS, OFFICIAL_NO_COLLISION, VIEWS
from benchmark.data import format as fmt
from benchmark.data.generate import GENERATOR_FILE, merge_shards, scene_dir_name
from benchmark.data.paths import tier_names
from benchmark.data.splits import write_split
from benchmark.errors import BenchmarkError
from benchmark.sim.cameras import visible_pixels
from benchmark.sim.label import windows as window_starts
from benchmark.sim.record import SceneResult, ScenePlan, SequenceRecord, WindowRecord

MOTION_FILE = "motion_seq.npz"
LABEL_FILE = "penetration_label.npy"
COORDS_FILE = "col_coords.npy"
SPOT_FILE = "col_spot_timesteps.npy"
PLAN_FILE = "scene_plan.json"  # not in the release; written so plans survive a round trip
MOTION_KEYS = ("trans", "root_orient", "pose_body", "betas", "joints", "cam_steps", "cam_pos", "cam_xmat")


def _write_png(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
        raise BenchmarkError(f"could not write {path}")


def export_official(dataset: fmt.Dataset, out: Path) -> Path:
    """Write every sequence of ``dataset`` in the release layout under ``out``."""
    gen = dataset.meta["generator"]
    if "fov_deg" not in gen or "visibility_tolerance" not in gen:
        raise BenchmarkError(f"dataset {dataset.path} has no fov_deg/visibility_tolerance in its generator config; "
                             "the official layout needs them to re-project labels")
    out = Path(out)
    plans = dataset.scene_plans()
    w = dataset.windows
    rows_of = w.groupby("sequence_id", sort=False).indices  # table rows of each sequence, ascending
    no_rows = np.zeros(0, np.int64)
    for scene_id in sorted(plans):
        (out / scene_id).mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / scene_id / PLAN_FILE, fmt.plan_to_json(plans[scene_id]), indent=1, sort_keys=False)
    with dataset.sequence_reader() as read_sequence:
        for seq in tqdm(dataset.sequences.itertuples(index=False), total=len(dataset.sequences), desc="export",
                        unit="sequence"):
            _export_sequence(dataset, seq, read_sequence(seq.sequence_id), rows_of.get(seq.sequence_id, no_rows),
                             out / seq.scene_id / seq.sequence_id)
    return out


def _export_sequence(dataset: fmt.Dataset, seq: Any, arrays: dict[str, np.ndarray], rows: np.ndarray, d: Path) -> None:
    """Write one sequence folder: its windows' frames as PNGs, motion, label, contact points, collision step."""
    gen, w = dataset.meta["generator"], dataset.windows
    steps, cam_pos, cam_xmat = [], [], []
    for v in VIEWS:
        (d / "observations" / v).mkdir(parents=True, exist_ok=True)
        (d / "depth" / v).mkdir(parents=True, exist_ok=True)
    for r in rows:
        start = int(w["start_step"].iat[r])
        for f, offset in enumerate(INPUT_FRAMES):
            step = start + offset
            steps.append(step)
            cam_pos.append(dataset.cam_pos[r, :, f])
            cam_xmat.append(dataset.cam_xmat[r, :, f])
            for v, view in enumerate(VIEWS):
                _write_png(d / "observations" / view / f"{step:05d}.png", np.ascontiguousarray(dataset.rgb[r, v, f][..., ::-1]))
                _write_png(d / "depth" / view / f"{step:05d}.png", np.asarray(dataset.depth[r, v, f]))
    n = len(arrays["trans"])
    np.savez(d / MOTION_FILE, trans=arrays["trans"], root_orient=arrays["root_orient"],
             pose_body=np.zeros((n, 63)), betas=np.zeros(16), joints=arrays["joints"],
             cam_steps=np.array(steps, np.int64).reshape(-1), cam_pos=np.array(cam_pos, np.float32).reshape(-1, len(VIEWS), 3),
             cam_xmat=np.array(cam_xmat, np.float32).reshape(-1, len(VIEWS), 3, 3),
             fov_deg=np.float64(gen["fov_deg"]), visibility_tolerance=np.float64(gen["visibility_tolerance"]),
             body=np.array(seq.body))
    cj = np.flatnonzero(np.asarray(seq.collision_joints))
    collided = not pd.isna(seq.collision_step)
    np.save(d / LABEL_FILE, cj.astype(np.int64) if collided else np.array([OFFICIAL_NO_COLLISION], np.int64))
    np.save(d / COORDS_FILE, np.asarray(arrays["contact_points"], np.float64).reshape(-1, 3))
    np.save(d / SPOT_FILE, np.array([int(seq.collision_step)] if collided else [], np.int64))


# ----------------------------------------------------------------------------- import

def _load_npy(path: Path) -> np.ndarray:
    try:
        return np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise BenchmarkError(f"official layout: missing file {path}") from None
    except (ValueError, OSError) as e:
        raise BenchmarkError(f"official layout: malformed file {path}: {str(e).splitlines()[0]}") from None


def _read_motion(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in MOTION_KEYS if k not in z.files]
            if missing:
                raise BenchmarkError(f"official layout: {path} lacks key(s) {', '.join(missing)}")
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise BenchmarkError(f"official layout: missing file {path}") from None
    except (ValueError, OSError) as e:
        raise BenchmarkError(f"official layout: malformed file {path}: {str(e).splitlines()[0]}") from None


def _read_png(path: Path, *, depth: bool, size: tuple[int, int] | None) -> np.ndarray:
    if not path.exists():
        raise BenchmarkError(f"official layout: missing image {path}")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise BenchmarkError(f"official layout: unreadable image {path}")
    if depth and (img.dtype != np.uint16 or img.ndim != 2):
        raise BenchmarkError(f"official layout: {path} must be a 16-bit single-channel PNG, got {img.dtype} {img.shape}")
    if not depth and (img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3):
        raise BenchmarkError(f"official layout: {path} must be an 8-bit RGB PNG, got {img.dtype} {img.shape}")
    if size is not None and img.shape[:2] != size:
        raise BenchmarkError(f"official layout: {path} is {img.shape[1]}x{img.shape[0]}, expected {size[1]}x{size[0]}")
    return img if depth else img[..., ::-1]


def _read_sequence(d: Path, scene_id: str, fov: float | None, tol: float | None) -> SequenceRecord:
    m = _read_motion(d / MOTION_FILE)
    trans = m["trans"]
    n = len(trans)
    if trans.ndim != 2 or trans.shape[1] != 3 or m["joints"].shape[:2] != (n, 22):
        raise BenchmarkError(f"official layout: {d / MOTION_FILE}: trans {trans.shape} / joints {m['joints'].shape} "
                             "must be [L, 3] / [L, 22, 3]")
    fov = float(m["fov_deg"]) if fov is None and "fov_deg" in m else fov
    tol = float(m["visibility_tolerance"]) if tol is None and "visibility_tolerance" in m else tol
    if fov is None or tol is None:
        raise BenchmarkError(f"official layout: {d / MOTION_FILE} has no fov_deg/visibility_tolerance; pass them")
    label = _load_npy(d / LABEL_FILE).reshape(-1).astype(int)
    coords = _load_npy(d / COORDS_FILE).reshape(-1, 3)
    spot = _load_npy(d / SPOT_FILE).reshape(-1).astype(int)
    collided = not (len(label) == 1 and label[0] == OFFICIAL_NO_COLLISION)
    if collided and (len(spot) == 0 or np.any((label < 0) | (label >= NUM_JOINTS))):
        raise BenchmarkError(f"official layout: {d / LABEL_FILE} holds joint classes {label.tolist()} but "
                             f"{d / SPOT_FILE} holds steps {spot.tolist()} (need a step and classes 0..9 or [100])")
    cstep = int(spot.min()) if collided else None
    joints = np.zeros(NUM_JOINTS, np.int8)
    if collided:
        joints[label] = 1
    step_index = {int(s): i for i, s in enumerate(m["cam_steps"])}
    size: tuple[int, int] | None = None  # of the first image read: every other one must match it

    def png(folder: str, view: str, step: int) -> np.ndarray:
        nonlocal size
        img = _read_png(d / folder / view / f"{step:05d}.png", depth=folder == "depth", size=size)
        size = img.shape[:2]
        return img

    wins = []
    for k, (start, col) in enumerate(window_starts(n, cstep)):
        steps = [start + o for o in INPUT_FRAMES]
        absent = [s for s in steps if s not in step_index]
        if absent:
            raise BenchmarkError(f"official layout: {d / MOTION_FILE} has no camera pose for step {absent[0]}")
        rgb = np.stack([np.stack([png("observations", v, s) for s in steps]) for v in VIEWS])
        depth = np.stack([np.stack([png("depth", v, s) for s in steps]) for v in VIEWS]).astype(np.float64) / fmt.DEPTH_SCALE
        idx = [step_index[s] for s in steps]
        cam_pos = m["cam_pos"][idx].transpose(1, 0, 2)
        cam_xmat = m["cam_xmat"][idx].transpose(1, 0, 2, 3)
        rows = []
        if col:
            for v in range(len(VIEWS)):
                for f in range(len(INPUT_FRAMES)):
                    px = visible_pixels(coords, cam_pos[v, f], cam_xmat[v, f], depth[v, f], fov_deg=fov, tolerance=tol)
                    rows.append(np.column_stack([np.full((len(px), 2), (v, f)), px]))
        wins.append(WindowRecord(window_index=k, start_step=start, col=col, joint=joints.copy() if col else
                                 np.zeros(NUM_JOINTS, np.int8), rgb=rgb, depth=depth, cam_pos=cam_pos, cam_xmat=cam_xmat,
                                 map_pixels=np.concatenate(rows) if rows else np.zeros((0, 4), np.int32)))
    body = json.loads(str(m["body"])) if "body" in m else {}
    return SequenceRecord(scene_id=scene_id, sequence_id=d.name, num_steps=n, collision_step=cstep,
                          collision_joints=joints, contact_points=coords, trans=trans, root_orient=m["root_orient"],
                          joints=m["joints"], body=body, windows=wins)


def _read_plan(scene: Path) -> ScenePlan:
    path = scene / PLAN_FILE
    if path.exists():
        return fmt.plan_from_json(read_json(path, what="dataset file"))
    return ScenePlan(scene_id=scene.name, rooms=[], items=[], floor_mask=np.zeros((1, 1), bool),
                     floor_origin=np.zeros(2), floor_resolution=1.0)


def import_official(src: Path, out_dir: Path, *, name: str, fov_deg: float | None = None,
                    tolerance: float | None = None) -> Path:
    """Read a release-layout folder into a native dataset at ``out_dir`` (labels recomputed).

    With two or more scenes the dataset gets its split (``<out_dir>/<name>.v1.json``), so
    ``copilot-bench run data=<name>`` works right away.
    """
    if name in tier_names():
        raise BenchmarkError(f"import name {name!r} is a shipped synth tier; choose another "
                             f"(taken: {', '.join(tier_names())})")
    src, out_dir = Path(src), Path(out_dir)
    if (out_dir / fmt.META_FILE).exists():  # merge_shards would keep it and ignore the import
        raise BenchmarkError(f"import target {out_dir} already holds a dataset; delete it or choose another name")
    if not src.is_dir():
        raise BenchmarkError(f"official layout: folder not found: {src}")
    scenes = sorted(p for p in src.iterdir() if p.is_dir())
    if not scenes:
        raise BenchmarkError(f"official layout: no scene folders in {src}")
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg: dict[str, Any] = {"name": name, "kind": "official", "source": str(src), "num_scenes": len(scenes), "seed": 0}
    atomic_write_json(out_dir / GENERATOR_FILE, cfg, indent=1, sort_keys=False)
    for i, scene in enumerate(tqdm(scenes, desc=f"import {name}", unit="scene")):
        seqs = [_read_sequence(d, scene.name, fov_deg, tolerance) for d in sorted(p for p in scene.iterdir() if p.is_dir())]
        target = out_dir / "scenes" / scene_dir_name(i)
        if target.exists():
            shutil.rmtree(target)
        fmt.write_scene(SceneResult(plan=_read_plan(scene), sequences=seqs), target)
    merge_shards(out_dir, progress=False)
    if len(scenes) >= 2:
        write_split(fmt.open_dataset(out_dir), folder=out_dir)
    return out_dir
