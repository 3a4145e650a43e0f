"""A procedural human: an SMPL-22-like skeleton, forward kinematics, per-part collision shapes.

Joint order is ``benchmark.constants.SMPL22``. The collision shapes are capsules
on free bodies (set kinematically every step, no dynamics); their geoms live in
geom group 3, which the cameras never draw, so egocentric views never see the inside.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.constants import SMPL22

BODY_GROUP = 3
#: Body height of the rest skeleton below, before scaling (m).
REST_HEIGHT = 1.72
THIGH, SHANK, ANKLE_Z, HIP_DROP = 0.40, 0.40, 0.07, 0.08
UPPER_ARM, FOREARM = 0.27, 0.25
HEAD_TOP = 0.17  # top of the skull above the head joint

J = {name: i for i, name in enumerate(SMPL22)}


@dataclass(frozen=True)
class BodyShape:
    """Height scales every length; girth scales widths and limb radii."""

    height: float
    girth: float

    @property
    def scale(self) -> float:
        return self.height / REST_HEIGHT

    def as_dict(self) -> dict[str, float]:
        return {"height": float(self.height), "girth": float(self.girth)}


@dataclass(frozen=True)
class Pose:
    """Pelvis position and heading plus sagittal joint angles (radians, forward positive)."""

    pelvis: np.ndarray           # [3] world
    yaw: float
    hip: tuple[float, float]     # left, right thigh angle from vertical
    knee: tuple[float, float]    # flexion (shank swings back)
    shoulder: tuple[float, float]
    elbow: tuple[float, float]   # flexion (forearm swings forward)
    lean: float = 0.0            # torso pitch forward
    head_pitch: float = 0.0
    arm_out: float = 0.0         # upper-arm abduction; the forearm turns back in by as much


def pelvis_height(shape: BodyShape, hip_angle: float) -> float:
    """Pelvis height with the stance leg straight at ``hip_angle``: gives the natural bob."""
    s = shape.scale
    return s * (ANKLE_Z + HIP_DROP + (THIGH + SHANK) * np.cos(hip_angle))


def _down(length: float, angle: float, out: float = 0.0) -> np.ndarray:
    """A limb of ``length`` hanging down, swung forward (+x) by ``angle`` and sideways (+y) by ``out``."""
    return length * np.array([np.sin(angle) * np.cos(out), np.sin(out), -np.cos(angle) * np.cos(out)])


def joint_positions(shape: BodyShape, pose: Pose) -> np.ndarray:
    """[22, 3] world joint positions of ``pose`` (body frame: x forward, y left, z up)."""
    s, g = shape.scale, shape.girth
    p = np.zeros((22, 3))
    cl, sl = np.cos(pose.lean), np.sin(pose.lean)

    def up(z: float, y: float = 0.0) -> np.ndarray:   # torso point at height z, leaning forward
        return s * np.array([z * sl, y, z * cl])

    p[J["spine1"]], p[J["spine2"]], p[J["spine3"]] = up(0.10), up(0.23), up(0.30)
    p[J["neck"]] = up(0.51)
    p[J["head"]] = up(0.60) + s * np.array([0.02 * np.sin(pose.head_pitch), 0, 0])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        k = 0 if side == "left" else 1
        hip = s * np.array([0.0, sign * 0.09 * g, -HIP_DROP])
        knee = hip + s * _down(THIGH, pose.hip[k])
        ankle = knee + s * _down(SHANK, pose.hip[k] - pose.knee[k])
        p[J[f"{side}_hip"]], p[J[f"{side}_knee"]], p[J[f"{side}_ankle"]] = hip, knee, ankle
        p[J[f"{side}_foot"]] = ankle + s * np.array([0.13, 0.0, -0.05])
        collar = up(0.42, sign * 0.08 * g)
        shoulder = collar + s * np.array([0.0, sign * 0.10 * g, -0.02])
        # Abducted arms make the elbow the body's widest point, so side-on contacts hit it.
        out = sign * pose.arm_out
        elbow = shoulder + s * _down(UPPER_ARM, pose.shoulder[k], out) + s * np.array([0, sign * 0.03, 0])
        wrist = elbow + s * _down(FOREARM, pose.shoulder[k] + pose.elbow[k], -out)
        p[J[f"{side}_collar"]], p[J[f"{side}_shoulder"]] = collar, shoulder
        p[J[f"{side}_elbow"]], p[J[f"{side}_wrist"]] = elbow, wrist
    c, si = np.cos(pose.yaw), np.sin(pose.yaw)
    rot = np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]])
    return p @ rot.T + pose.pelvis


# Collision parts: capsules (joint a, joint b, radius at girth 1 and height 1.72). a == b marks
# the head (an ear-to-ear capsule above the head joint) and the hands (beyond the wrist). All are
# capsules because MuJoCo reports one contact for a sphere, and a collision needs two (docs/spec.md §2).
PARTS: tuple[tuple[str, str, float], ...] = (
    ("left_hip", "right_hip", 0.11), ("pelvis", "spine2", 0.13), ("spine2", "neck", 0.13),
    ("left_shoulder", "right_shoulder", 0.07), ("neck", "head", 0.05), ("head", "head", 0.09),
    ("left_shoulder", "left_elbow", 0.05), ("right_shoulder", "right_elbow", 0.05),
    ("left_elbow", "left_wrist", 0.04), ("right_elbow", "right_wrist", 0.04),
    ("left_wrist", "left_wrist", 0.045), ("right_wrist", "right_wrist", 0.045),
    ("left_hip", "left_knee", 0.075), ("right_hip", "right_knee", 0.075),
    ("left_knee", "left_ankle", 0.055), ("right_knee", "right_ankle", 0.055),
    ("left_ankle", "left_foot", 0.045), ("right_ankle", "right_foot", 0.045),
)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def part_segments(shape: BodyShape, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per capsule: start [P,3], end [P,3] and radius [P]."""
    s, g = shape.scale, shape.girth
    a = np.array([joints[J[x]] for x, _, _ in PARTS])
    b = np.array([joints[J[y]] for _, y, _ in PARTS])
    radius = np.array([r for *_, r in PARTS]) * s * g
    for i, (x, y, _) in enumerate(PARTS):
        if x != y:
            continue
        if x == "head":
            centre = joints[J["head"]] + _unit(joints[J["head"]] - joints[J["neck"]]) * (HEAD_TOP - 0.09) * s
            ear = _unit(joints[J["left_collar"]] - joints[J["right_collar"]]) * 0.03 * s
            a[i], b[i] = centre + ear, centre - ear
            radius[i] = 0.09 * s * min(g, 1.1)
        else:
            b[i] = a[i] + _unit(a[i] - joints[J[x.replace("wrist", "elbow")]]) * 0.09 * s
    return a, b, radius


def quat_z_to(v: np.ndarray) -> np.ndarray:
    """[N, 4] (w, x, y, z) unit quaternions turning +z onto each row of v."""
    u = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    q = np.stack([1.0 + u[:, 2], -u[:, 1], u[:, 0], np.zeros(len(u))], axis=-1)
    flipped = q[:, 0] < 1e-9
    q[flipped] = (0.0, 1.0, 0.0, 0.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def body_mjcf() -> str:
    """Free bodies for the collision parts, posed through qpos; sizes are set per sequence.

    Free joints, not mocap bodies: MuJoCo never collides two bodies welded to the world.
    """
    out = []
    for i in range(len(PARTS)):
        out.append(f'<body name="part{i}"><freejoint name="part{i}"/>'
                   f'<geom name="part{i}" type="capsule" size="0.05 0.1" '
                   f'group="{BODY_GROUP}" contype="2" conaffinity="1" rgba="0.9 0.6 0.5 1"/></body>')
    return "".join(out)
