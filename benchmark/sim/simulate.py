"""``simulate_scene``: one procedural apartment, its rollouts, windows, renders and labels.

Most rollouts (``aim_fraction``) start where the straight free path ahead ends at an
obstacle after a drawn 1.5-10 s of walking (``aim_seconds``), so collisions come early enough
that about a third of all windows are positive: each colliding rollout yields exactly one
positive window and one negative per earlier 30 steps, a 10 s free walk nine negatives.
The other rollouts start on the longest free path found, turn more, and steer around
obstacles (``Steering``), which gives long negative walks with obstacles in view.
"""
from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable

import numpy as np

from benchmark.constants import FPS, INPUT_FRAMES, MAX_STEPS, MIN_STEPS, NUM_JOINTS, VIEWS
from benchmark.errors import BenchmarkError
from benchmark.sim.body import BodyShape
from benchmark.sim.cameras import visible_pixels
from benchmark.sim.config import SynthConfig
from benchmark.sim.label import windows
from benchmark.sim.motion import WalkParams, sample_walk
from benchmark.sim.record import ScenePlan, SceneResult, SequenceRecord, WindowRecord
from benchmark.sim.rollout import Rollout, SceneSim
from benchmark.sim.scenes import BLOCKS_FLOOR_BELOW_M, footprint, random_plan

START_CLEARANCE_M = 0.35
START_CANDIDATES = 128
MAX_RAY_M = 12.0
#: Seconds of straight walking every start leaves free, so the walk outlives MIN_STEPS.
MIN_CLEAR_SECONDS = 1.3


def scene_id(index: int) -> str:
    return f"scene_{index:04d}"


def sequence_id(scene: str, index: int) -> str:
    return f"{scene}_seq_{index:03d}"


def _erode(mask: np.ndarray, cells: int) -> np.ndarray:
    """Cells whose whole disc of radius ``cells`` is in ``mask``."""
    out = mask.copy()
    padded = np.pad(mask, cells, constant_values=False)
    h, w = mask.shape
    for dy in range(-cells, cells + 1):
        for dx in range(-cells, cells + 1):
            if dy * dy + dx * dx <= cells * cells:
                out &= padded[cells + dy:cells + dy + h, cells + dx:cells + dx + w]
    return out


class StartSampler:
    """Start positions clear of everything (overhead pieces included), and headings by free path length."""

    def __init__(self, plan: ScenePlan) -> None:
        res = plan.floor_resolution
        free = _erode(plan.floor_mask, int(np.ceil(START_CLEARANCE_M / res)))
        ys = (np.arange(free.shape[0]) + 0.5) * res + plan.floor_origin[1]
        xs = (np.arange(free.shape[1]) + 0.5) * res + plan.floor_origin[0]
        for it in plan.items:        # overhead pieces do not block the floor map but do block a path
            if it.center[2] - it.half_size[2] >= BLOCKS_FLOOR_BELOW_M:
                fp = footprint(it) + np.array([-1, -1, 1, 1]) * 2 * res
                free[np.ix_((ys > fp[1]) & (ys < fp[3]), (xs > fp[0]) & (xs < fp[2]))] = False
        self.free, self.resolution, self.origin = free, res, plan.floor_origin
        cells = np.argwhere(free)
        self.starts = np.stack([xs[cells[:, 1]], ys[cells[:, 0]]], axis=1)
        self.scene_id = plan.scene_id

    def free_length(self, starts: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """[K] metres of clear floor straight ahead of each (start, heading), up to MAX_RAY_M."""
        d = np.arange(0.0, MAX_RAY_M, self.resolution / 2)
        dirs = np.stack([np.cos(headings), np.sin(headings)], axis=1)
        pts = starts[:, None] + d[None, :, None] * dirs[:, None]                  # [K, S, 2]
        cells = np.floor((pts - self.origin) / self.resolution).astype(int)
        h, w = self.free.shape
        inside = (cells[..., 0] >= 0) & (cells[..., 0] < w) & (cells[..., 1] >= 0) & (cells[..., 1] < h)
        ok = inside.copy()
        ok[inside] = self.free[cells[..., 1][inside], cells[..., 0][inside]]
        blocked = ~ok
        first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), len(d))
        return np.where(first < len(d), d[np.minimum(first, len(d) - 1)], MAX_RAY_M)

    def sample(self, rng: np.random.Generator, *, want_m: float, min_m: float) -> tuple[np.ndarray, float]:
        """(start xy, heading) among random candidates: the one whose straight free path is closest
        to ``want_m`` (so the walk meets an obstacle about then), preferring at least ``min_m``."""
        if len(self.starts) == 0:
            raise BenchmarkError(f"scene {self.scene_id!r} has no free floor {START_CLEARANCE_M} m clear of "
                                 "furniture to start a walk from; lower the furniture count")
        starts = self.starts[rng.integers(len(self.starts), size=START_CANDIDATES)]
        headings = rng.uniform(-np.pi, np.pi, START_CANDIDATES)
        length = self.free_length(starts, headings)
        best = int(np.argmin(np.abs(length - want_m) + 1e3 * (length < min_m)))
        return starts[best], float(headings[best])


class Steering:
    """A careful walker: turns towards the freest direction when the path ahead closes in.

    Drives ``Rollout.step(heading_delta_rad=...)`` like a closed-loop controller would; these
    walks give negative windows with obstacles in view, not only empty corridors.
    """

    def __init__(self, sampler: StartSampler, *, look_m: float = 2.0, max_rate_deg: float = 150.0) -> None:
        self.sampler, self.look_m = sampler, look_m
        self.max_step = np.deg2rad(max_rate_deg) / FPS
        self.offsets = np.deg2rad(np.linspace(-90, 90, 13))

    def __call__(self, rollout: Rollout) -> float:
        xy, heading = rollout.walker.xy, rollout.walker.heading
        length = self.sampler.free_length(np.repeat(xy[None], len(self.offsets), 0), heading + self.offsets)
        if length[len(self.offsets) // 2] >= self.look_m:
            return 0.0
        best = self.offsets[np.argmax(length - 1e-3 * np.abs(self.offsets))]    # ties: the smaller turn
        return float(np.clip(best, -self.max_step, self.max_step))


def sample_body(rng: np.random.Generator, config: SynthConfig) -> BodyShape:
    return BodyShape(height=float(rng.uniform(*config.height)), girth=float(rng.uniform(*config.girth)))


def run_sequence(sim: SceneSim, config: SynthConfig, seq_id: str, shape: BodyShape, walk: WalkParams,
                 start_xy: np.ndarray, heading: float, *, phase: float = 0.0,
                 steer: Callable[[Rollout], float] | None = None,
                 timings: dict[str, float] | None = None, render: bool = True) -> SequenceRecord | None:
    """Roll out to the first collision or MAX_STEPS; None when shorter than MIN_STEPS. Renders kept windows.

    ``steer`` returns each step's extra heading change (radians) from the rollout so far.
    ``render=False`` keeps only the sequence's labels (no windows): label statistics in seconds.
    """
    timings = defaultdict(float) if timings is None else timings
    t0 = time.perf_counter()
    rollout = Rollout(sim, shape, walk, start_xy, heading, phase=phase, contact_samples=config.contact_samples,
                      contact_sample_radius=config.contact_sample_radius)
    hit = None
    for _ in range(MAX_STEPS):
        result = rollout.step(steer(rollout) if steer and rollout.num_steps else 0.0)
        if result.collided:
            hit = result
            break
    timings["physics"] += time.perf_counter() - t0
    if rollout.num_steps < MIN_STEPS:
        return None
    touched = rollout.touched_points(hit) if hit else np.zeros((0, 3))
    seq = SequenceRecord(
        scene_id=sim.plan.scene_id, sequence_id=seq_id, num_steps=rollout.num_steps,
        collision_step=hit.step if hit else None,
        collision_joints=hit.joint_classes if hit else np.zeros(NUM_JOINTS, np.int8),
        contact_points=touched.astype(np.float32),
        trans=np.array(rollout.pelvis, np.float32),
        # yaw in (-pi, pi]
        root_orient=np.array([[0.0, 0.0, np.angle(np.exp(1j * y))] for y in rollout.yaw], np.float32),
        joints=np.array(rollout.joints, np.float32), body=shape.as_dict())
    for w, (start, col) in enumerate(windows(seq.num_steps, seq.collision_step) if render else ()):
        seq.windows.append(_window(rollout, config, w, start, col, seq.collision_joints, touched, timings))
    return seq


def _window(rollout: Rollout, config: SynthConfig, index: int, start: int, col: int, joint: np.ndarray,
            touched: np.ndarray, timings: dict[str, float]) -> WindowRecord:
    size, n_v, n_t = config.image_size, len(VIEWS), len(INPUT_FRAMES)
    rgb = np.empty((n_v, n_t, size, size, 3), np.uint8)
    depth = np.empty((n_v, n_t, size, size), np.float32)
    t0 = time.perf_counter()
    for f, offset in enumerate(INPUT_FRAMES):
        rgb[:, f], depth[:, f] = rollout.render(start + offset)
    t1 = time.perf_counter()
    steps = [start + o for o in INPUT_FRAMES]
    cam_pos = np.array([rollout.cam_pos[s] for s in steps]).transpose(1, 0, 2)
    cam_xmat = np.array([rollout.cam_xmat[s] for s in steps]).transpose(1, 0, 2, 3)
    rows = []
    if col:
        for v in range(n_v):
            for f in range(n_t):
                px = visible_pixels(touched, cam_pos[v, f], cam_xmat[v, f], depth[v, f],
                                    fov_deg=config.fov_deg, tolerance=config.visibility_tolerance)
                rows.append(np.column_stack([np.full((len(px), 2), (v, f)), px]))
    map_pixels = np.concatenate(rows).astype(np.int32) if rows else np.zeros((0, 4), np.int32)
    timings["render"] += t1 - t0
    timings["label"] += time.perf_counter() - t1
    return WindowRecord(window_index=index, start_step=start, col=col,
                        joint=joint.copy() if col else np.zeros(NUM_JOINTS, np.int8),
                        rgb=rgb, depth=depth, cam_pos=cam_pos.astype(np.float32),
                        cam_xmat=cam_xmat.astype(np.float32), map_pixels=map_pixels)


def simulate_scene(config: SynthConfig, scene_index: int, *, render: bool = True) -> SceneResult:
    """Generate scene ``scene_index``: deterministic from (config.seed, scene_index).

    ``render=False``: the same rollouts and labels, but no windows (see ``run_sequence``).
    """
    timings: dict[str, float] = defaultdict(float)
    t0 = time.perf_counter()
    rng = np.random.default_rng([config.seed, scene_index])
    sid = scene_id(scene_index)
    plan = random_plan(rng, sid, config.rooms, config.furniture)
    sampler = StartSampler(plan)
    steering = Steering(sampler)
    sequences = []
    with SceneSim(plan, rng, image_size=config.image_size, fov_deg=config.fov_deg) as sim:
        timings["build"] = time.perf_counter() - t0
        for k in range(config.sequences_per_scene):
            seq_rng = np.random.default_rng([config.seed, scene_index, k + 1])
            shape = sample_body(seq_rng, config)
            aimed = bool(seq_rng.random() < config.aim_fraction)
            walk = sample_walk(seq_rng, config.speed, config.turn_rate_deg * (0.3 if aimed else 1.0),
                               sharp_turns=not aimed)
            want = walk.speed * float(seq_rng.uniform(*config.aim_seconds)) if aimed else MAX_RAY_M
            start, heading = sampler.sample(seq_rng, want_m=want, min_m=walk.speed * MIN_CLEAR_SECONDS)
            seq = run_sequence(sim, config, sequence_id(sid, k), shape, walk, start, heading,
                               phase=float(seq_rng.uniform(0, 2 * np.pi)), steer=None if aimed else steering,
                               timings=timings, render=render)
            if seq is not None:
                sequences.append(seq)
    timings["total"] = time.perf_counter() - t0
    return SceneResult(plan=plan, sequences=sequences, timings=dict(timings))
