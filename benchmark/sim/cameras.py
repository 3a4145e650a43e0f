"""Six body-mounted cameras, their poses per step, and pure-numpy projection / occlusion tests.

Camera frames follow MuJoCo: columns of ``xmat`` are (right, up, backward), so a camera
looks along ``-xmat[:, 2]``. ``project_points`` and ``visible_pixels`` are reused by the
official-layout importer, so they depend on numpy only.
"""
from __future__ import annotations

import numpy as np

from benchmark.constants import VIEWS
from benchmark.sim.body import BodyShape, J, Pose

#: Per view: mounting joint, forward offset (m at height 1.72), pitch bias (rad), yaw offset (rad).
MOUNTS: dict[str, tuple[str, float, float, float]] = {
    "pelvis": ("pelvis", 0.16, -0.15, 0.0),
    "head": ("head", 0.12, -0.2, 0.0),
    "left_wrist": ("left_wrist", 0.05, -0.35, 0.15),
    "right_wrist": ("right_wrist", 0.05, -0.35, -0.15),
    "left_knee": ("left_knee", 0.09, -0.3, 0.05),
    "right_knee": ("right_knee", 0.09, -0.3, -0.05),
}


def look_xmat(yaw: np.ndarray | float, pitch: np.ndarray | float) -> np.ndarray:
    """[..., 3, 3] camera orientations looking along (yaw, pitch), no roll."""
    yaw, pitch = np.asarray(yaw, float), np.asarray(pitch, float)
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    right = np.stack([sy, -cy, np.zeros_like(cy)], axis=-1)
    up = np.stack([-sp * cy, -sp * sy, cp], axis=-1)          # right x forward
    backward = -np.stack([cp * cy, cp * sy, sp], axis=-1)
    return np.stack([right, up, backward], axis=-1)


#: MOUNTS as arrays in VIEWS order.
_JOINT_IDS = np.array([J[MOUNTS[v][0]] for v in VIEWS])
_FORWARD, _PITCH, _YAW = (np.array([MOUNTS[v][i] for v in VIEWS]) for i in (1, 2, 3))


def camera_poses(shape: BodyShape, pose: Pose, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """([V, 3] positions, [V, 3, 3] orientations) in VIEWS order; limb cameras swing with the limb."""
    swing = np.array([0.0, pose.head_pitch,
                      pose.shoulder[0] + pose.elbow[0] - 0.4, pose.shoulder[1] + pose.elbow[1] - 0.4,
                      pose.hip[0], pose.hip[1]])
    yaw = pose.yaw + _YAW
    xmat = look_xmat(yaw, _PITCH + swing)
    step = (_FORWARD * shape.scale)[:, None] * np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    return joints[_JOINT_IDS] + step, xmat


def cameras_mjcf(fov_deg: float) -> str:
    """Six world cameras; their poses are written into ``data.cam_xpos/cam_xmat`` before each render."""
    return "".join(f'<camera name="{v}" pos="0 0 1" fovy="{fov_deg:.3f}"/>' for v in VIEWS)


def project_points(points: np.ndarray, cam_pos: np.ndarray, cam_xmat: np.ndarray, *,
                   fov_deg: float, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection into a ``size``² image: ([K, 2] int (y, x) pixels, [K] depth along the view axis).

    Pixels of points behind the camera or outside the image are returned as they fall;
    callers keep rows with ``depth > 0`` and ``0 <= y, x < size``.
    """
    local = (np.asarray(points, float) - cam_pos) @ cam_xmat    # rows: (right, up, backward)
    depth = -local[:, 2]
    f = (size / 2) / np.tan(np.deg2rad(fov_deg) / 2)
    safe = np.where(np.abs(depth) < 1e-9, 1e-9, depth)
    x = size / 2 + f * local[:, 0] / safe
    y = size / 2 - f * local[:, 1] / safe
    pixels = np.stack([np.floor(y), np.floor(x)], axis=1)
    pixels = np.clip(pixels, -1, size).astype(np.int64)
    return pixels, depth


def visible_pixels(points: np.ndarray, cam_pos: np.ndarray, cam_xmat: np.ndarray, depth_image: np.ndarray, *,
                   fov_deg: float, tolerance: float) -> np.ndarray:
    """Unique [M, 2] (y, x) pixels where points are in view and not behind the rendered surface."""
    size = depth_image.shape[0]
    pixels, depth = project_points(points, cam_pos, cam_xmat, fov_deg=fov_deg, size=size)
    inside = (depth > 0) & np.all((pixels >= 0) & (pixels < size), axis=1)
    pixels, depth = pixels[inside], depth[inside]
    seen = depth <= depth_image[pixels[:, 0], pixels[:, 1]] + tolerance
    return np.unique(pixels[seen], axis=0).reshape(-1, 2)
