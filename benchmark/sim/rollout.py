"""One scene loaded in MuJoCo, and a stepping rollout of the walking human in it.

``Rollout.step`` advances one 30 Hz step and reports whether the body collided;
``Rollout.render`` draws the six views of any past step. Keeping the two apart lets the
generator render only model input frames, and lets a closed-loop controller change the
heading between steps (``step(heading_delta_rad=...)``) and look at fresh frames.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.constants import FLOOR_MARGIN_M, MIN_CONTACTS, NUM_JOINTS, SMPL_TO_CLASS, VIEWS
from benchmark.sim.body import BODY_GROUP, PARTS, BodyShape, body_mjcf, joint_positions, part_segments, quat_z_to
from benchmark.sim.cameras import camera_poses, cameras_mjcf
from benchmark.sim.gl import import_mujoco
from benchmark.sim.motion import Walker, WalkParams
from benchmark.sim.record import ScenePlan
from benchmark.sim.render import RGBDRenderer
from benchmark.sim.scenes import scene_mjcf

mujoco = import_mujoco()

_GOLDEN = np.pi * (3 - np.sqrt(5))


@dataclass
class StepResult:
    """What one step produced: the pose, and the collision if this step is one."""

    step: int
    joints: np.ndarray               # [22, 3]
    collided: bool
    joint_classes: np.ndarray        # [10] int8, non-zero only when collided
    contact_points: np.ndarray       # [K, 3] counted contact positions on the scene surface
    contact_normals: np.ndarray      # [K, 3] unit normals at those points


class SceneSim:
    """The compiled scene plus one renderer, reused by every rollout in the scene."""

    def __init__(self, plan: ScenePlan, rng: np.random.Generator, *, image_size: int, fov_deg: float) -> None:
        self.plan, self.image_size, self.fov_deg = plan, image_size, fov_deg
        xml = scene_mjcf(plan, rng, body_mjcf(), cameras_mjcf(fov_deg))
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, self.data)   # world geom poses, needed before any render
        self.part_geoms = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"part{i}")
                                    for i in range(len(PARTS))])
        joint_ids = [self.model.body_jntadr[self.model.geom_bodyid[g]] for g in self.part_geoms]
        self.part_qpos = np.array([self.model.jnt_qposadr[j] for j in joint_ids])[:, None] + np.arange(7)
        self.is_part = np.zeros(self.model.ngeom, bool)
        self.is_part[self.part_geoms] = True
        self.option = mujoco.MjvOption()
        self.option.geomgroup[BODY_GROUP] = 0
        self._renderer: RGBDRenderer | None = None
        self._body: BodyShape | None = None

    def _resize_body(self, radius: np.ndarray, half: np.ndarray) -> None:
        """Part geom sizes for a new body (sizes, bounding radii and boxes kept consistent)."""
        m = self.model
        for g, r, h in zip(self.part_geoms, radius, half):
            m.geom_size[g, :2] = (r, h)
            m.geom_rbound[g] = r + h
            m.geom_aabb[g] = (0, 0, 0, r, r, r + h)

    def place_body(self, shape: BodyShape, joints: np.ndarray) -> None:
        """Pose the collision capsules at ``joints`` (resizing them when the body changed) and collide."""
        a, b, radius = part_segments(shape, joints)
        if shape != self._body:     # bone lengths do not change with the pose, so any pose sizes them
            self._resize_body(radius, np.linalg.norm(b - a, axis=1) / 2)
            self._body = shape
        self.data.qpos[self.part_qpos] = np.concatenate([(a + b) / 2, quat_z_to(b - a + np.array([0, 0, 1e-9]))],
                                                        axis=1)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Body-scene contact points on the scene surface above the floor margin, and their normals."""
        n = self.data.ncon
        if n == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        c = self.data.contact
        pos, dist = c.pos[:n].copy(), c.dist[:n]
        normal = c.frame[:n, :3].copy()
        scene_is_first = ~self.is_part[c.geom1[:n]]
        # The normal points from geom1 to geom2; put each point on the scene geom's surface.
        pos += normal * np.where(scene_is_first, -dist / 2, dist / 2)[:, None]
        keep = pos[:, 2] >= FLOOR_MARGIN_M
        return pos[keep], normal[keep]

    def render(self, cam_pos: np.ndarray, cam_xmat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """([V, H, W, 3] uint8 RGB, [V, H, W] float32 depth in metres) from the given camera poses."""
        if self._renderer is None:
            self._renderer = RGBDRenderer(self.model, self.image_size, self.option)
        self.data.cam_xpos[:] = cam_pos
        self.data.cam_xmat[:] = cam_xmat.reshape(len(VIEWS), 9)
        return self._renderer.render(self.data)

    def close(self) -> None:
        """Free the GL context now (the renderer's __del__ prints EGL errors at exit otherwise)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> SceneSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Rollout:
    """One walk in a ``SceneSim``; each ``step`` call produces the next 30 Hz step."""

    def __init__(self, sim: SceneSim, shape: BodyShape, walk: WalkParams, start_xy: np.ndarray,
                 heading: float, *, phase: float = 0.0, contact_samples: int = 0,
                 contact_sample_radius: float = 0.08) -> None:
        self.sim, self.shape = sim, shape
        self.walker = Walker(shape, walk, start_xy, heading, phase)
        self.contact_samples, self.contact_sample_radius = contact_samples, contact_sample_radius
        self.joints: list[np.ndarray] = []
        self.pelvis: list[np.ndarray] = []
        self.yaw: list[float] = []
        self.cam_pos: list[np.ndarray] = []
        self.cam_xmat: list[np.ndarray] = []

    @property
    def num_steps(self) -> int:
        return len(self.joints)

    def step(self, heading_delta_rad: float = 0.0) -> StepResult:
        """Turn by ``heading_delta_rad`` (on top of the walk's own turning), move, check contacts."""
        if self.joints:
            self.walker.advance(heading_delta_rad)
        else:
            self.walker.heading += heading_delta_rad
        pose = self.walker.pose()
        joints = joint_positions(self.shape, pose)
        cam_pos, cam_xmat = camera_poses(self.shape, pose, joints)
        self.joints.append(joints)
        self.pelvis.append(pose.pelvis)
        self.yaw.append(pose.yaw)
        self.cam_pos.append(cam_pos)
        self.cam_xmat.append(cam_xmat)
        self.sim.place_body(self.shape, joints)
        points, normals = self.sim.contacts()
        classes = np.zeros(NUM_JOINTS, np.int8)
        collided = len(points) >= MIN_CONTACTS
        if collided:
            nearest = np.argmin(np.linalg.norm(points[:, None] - joints[None], axis=-1), axis=1)
            classes[[SMPL_TO_CLASS[j] for j in nearest]] = 1
        return StepResult(step=self.num_steps - 1, joints=joints, collided=collided, joint_classes=classes,
                          contact_points=points, contact_normals=normals)

    def touched_points(self, result: StepResult) -> np.ndarray:
        """Contact points plus samples on a small disc of the touched surface around each (heatmap support)."""
        pts = [result.contact_points]
        n = self.contact_samples
        if n and len(result.contact_points):
            k = np.arange(n)
            r = self.contact_sample_radius * np.sqrt((k + 0.5) / n)
            disc = np.stack([r * np.cos(k * _GOLDEN), r * np.sin(k * _GOLDEN)], axis=1)
            for p, nrm in zip(result.contact_points, result.contact_normals):
                t1 = np.cross(nrm, [0.0, 0.0, 1.0] if abs(nrm[2]) < 0.9 else [1.0, 0.0, 0.0])
                t1 /= np.linalg.norm(t1)
                t2 = np.cross(nrm, t1)
                pts.append(p + disc[:, :1] * t1 + disc[:, 1:] * t2)
        return np.concatenate(pts, axis=0)

    def render(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """([V, H, W, 3] RGB, [V, H, W] depth) of a step already taken."""
        return self.sim.render(self.cam_pos[step], self.cam_xmat[step])
