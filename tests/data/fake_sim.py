"""A tiny, deterministic stand-in for benchmark.sim.simulate_scene (a test fixture only).

It produces records with the shapes and label rules of the real simulator (windows from
benchmark.sim.label, map pixels from benchmark.sim.cameras.visible_pixels against the stored
millimetre depth and float32 poses) so the data package can be tested in seconds.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.constants import NUM_FRAMES, NUM_JOINTS, VIEWS
from benchmark.data.format import DEPTH_SCALE, depth_to_mm
from benchmark.sim.cameras import visible_pixels
from benchmark.sim.label import windows
from benchmark.sim.record import FurnitureItem, ScenePlan, SceneResult, SequenceRecord, WindowRecord


@dataclass(kw_only=True)
class FakeConfig:
    name: str = "fake_tiny"
    seed: int = 0
    num_scenes: int = 5
    image_size: tuple[int, int] = (16, 16)
    sequences_per_scene: int = 3
    fov_deg: float = 90.0
    visibility_tolerance: float = 0.08


def _plan(rng: np.random.Generator, scene_id: str) -> ScenePlan:
    kinds = [("table", 1.0, 0.4), ("wardrobe", 5.0, 1.0), ("hanging_lamp", 3.0, 1.9)]
    return ScenePlan(
        scene_id=scene_id, rooms=[np.array([0.0, 0.0, 4.0, 3.0]), np.array([4.0, 0.0, 7.0, 3.0])],
        items=[FurnitureItem(kind=k, center=np.array([x, 1.5, z]), half_size=np.array([0.3, 0.4, min(z, 0.1 + z / 2)]),
                             yaw=0.3 * i, rgba=np.array([0.8, 0.3, 0.2, 1.0])) for i, (k, x, z) in enumerate(kinds)],
        floor_mask=rng.random((30, 70)) > 0.2, floor_origin=np.array([0.0, 0.0]), floor_resolution=0.1)


def _window(rng: np.random.Generator, config: FakeConfig, k: int, start: int, col: int, joints: np.ndarray,
            touched: np.ndarray) -> WindowRecord:
    h, w = config.image_size
    v, t = len(VIEWS), NUM_FRAMES
    depth = depth_to_mm(rng.uniform(1.0, 3.0, (v, t, h, w))) / DEPTH_SCALE
    # cameras 2 m above the touched points, looking down (-z), so about half of them are visible
    centre = touched.mean(axis=0) if len(touched) else np.zeros(3)
    cam_pos = (centre + [0, 0, 2.0] + rng.normal(0, 0.3, (v, t, 3))).astype(np.float32)
    cam_xmat = np.tile(np.eye(3, dtype=np.float32), (v, t, 1, 1))
    rows = [np.zeros((0, 4), np.int64)]
    if col:
        for a in range(v):
            for f in range(t):
                px = visible_pixels(touched, cam_pos[a, f], cam_xmat[a, f], depth[a, f], fov_deg=config.fov_deg,
                                    tolerance=config.visibility_tolerance)
                rows.append(np.column_stack([np.full((len(px), 2), (a, f)), px]))
    return WindowRecord(window_index=k, start_step=start, col=col,
                        joint=joints.copy() if col else np.zeros(NUM_JOINTS, np.int8),
                        rgb=rng.integers(0, 256, (v, t, h, w, 3), dtype=np.uint8), depth=depth.astype(np.float32),
                        cam_pos=cam_pos, cam_xmat=cam_xmat, map_pixels=np.concatenate(rows).astype(np.int32))


def fake_simulate(config: FakeConfig, scene_index: int) -> SceneResult:
    rng = np.random.default_rng([config.seed, scene_index])
    scene_id = f"scene_{scene_index:04d}"
    sequences = []
    for j in range(config.sequences_per_scene):
        steps = int(rng.integers(40, 140))
        cstep = steps - 1 if rng.random() < 0.7 else None
        cj = np.zeros(NUM_JOINTS, np.int8)
        touched = np.zeros((0, 3))
        if cstep is not None:
            cj[rng.choice(NUM_JOINTS, size=int(rng.integers(1, 3)), replace=False)] = 1
            touched = rng.normal([3.0, 1.5, 0.5], 0.3, (12, 3))
        trans = np.cumsum(rng.normal(0.02, 0.01, (steps, 3)), axis=0) + [1.0, 1.0, 0.9]
        wins = [_window(rng, config, k, start, col, cj, touched)
                for k, (start, col) in enumerate(windows(steps, cstep))]
        sequences.append(SequenceRecord(
            scene_id=scene_id, sequence_id=f"{scene_id}_seq_{j:03d}", num_steps=steps, collision_step=cstep,
            collision_joints=cj, contact_points=touched, trans=trans, root_orient=np.zeros((steps, 3)),
            joints=trans[:, None, :] + rng.normal(0, 0.3, (steps, 22, 3)), body={"height": 1.7}, windows=wins))
    return SceneResult(plan=_plan(rng, scene_id), sequences=sequences, timings={"render": 0.01})
