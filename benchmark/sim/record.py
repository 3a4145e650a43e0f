"""What the simulator hands to the dataset writer: plain arrays per scene, sequence and window.

The simulator (benchmark.sim) produces these in memory for one scene at a time; the data
package (benchmark.data) owns how they are laid out on disk. Keeping the boundary this
narrow lets either side change without touching the other.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FurnitureItem:
    """One axis-aligned (or yaw-rotated) piece of scene geometry, for plans and exports."""

    kind: str                 # catalogue name, e.g. "wardrobe", "hanging_lamp", "wall"
    center: np.ndarray        # [3] metres, world frame (z up, floor at z = 0)
    half_size: np.ndarray     # [3] metres
    yaw: float                # radians about z
    rgba: np.ndarray          # [4] in [0, 1]


@dataclass
class ScenePlan:
    """The layout of one procedural apartment (enough to draw a top-down plan)."""

    scene_id: str
    rooms: list[np.ndarray]   # per room, [4] = (xmin, ymin, xmax, ymax) metres
    items: list[FurnitureItem]
    floor_mask: np.ndarray    # [Hm, Wm] bool traversable-floor map
    floor_origin: np.ndarray  # [2] world xy of floor_mask[0, 0]
    floor_resolution: float   # metres per floor_mask cell


@dataclass
class WindowRecord:
    """One 30-step window (docs/spec.md §2) with only its model input frames rendered."""

    window_index: int
    start_step: int
    col: int                  # 1 when the collision falls within the 30 steps after the window
    joint: np.ndarray         # [10] int8, the collision's joint classes when col == 1, else zeros
    rgb: np.ndarray           # [V, T, H, W, 3] uint8, views in benchmark.constants.VIEWS order
    depth: np.ndarray         # [V, T, H, W] float32 metres
    cam_pos: np.ndarray       # [V, T, 3] camera positions, world frame
    cam_xmat: np.ndarray      # [V, T, 3, 3] camera orientation (MuJoCo convention: -z looks forward, y up)
    map_pixels: np.ndarray    # [K, 4] int32 rows (view, frame, y, x): visible touched scene points (col == 1 only)


@dataclass
class SequenceRecord:
    """One rollout of the walking human in a scene, cut into windows."""

    scene_id: str
    sequence_id: str
    num_steps: int                    # length of the kept rollout (30..300)
    collision_step: int | None        # step of the first collision, None when the rollout ends without one
    collision_joints: np.ndarray      # [10] int8 joint classes touched at the collision (zeros if none)
    contact_points: np.ndarray        # [K, 3] touched scene points, world frame (empty if none)
    trans: np.ndarray                 # [L, 3] root (pelvis) translation per step
    root_orient: np.ndarray           # [L, 3] root orientation, axis-angle
    joints: np.ndarray                # [L, 22, 3] SMPL-22 joint positions per step, world frame
    body: dict[str, float]            # body shape parameters, e.g. {"height": 1.72, "girth": 1.0}
    windows: list[WindowRecord] = field(default_factory=list)


@dataclass
class SceneResult:
    """Everything the simulator produced for one scene."""

    plan: ScenePlan
    sequences: list[SequenceRecord]
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage, e.g. {"render": 3.1, "physics": 0.8}
