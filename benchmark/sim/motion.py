"""Procedural walking at 30 Hz: smooth heading changes, leg swing with knee bend, arm swing, bob.

Motion is scene-agnostic on purpose (people walk into things); the heading can also be
nudged from outside every step, which is what the closed-loop controller does.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.constants import FPS
from benchmark.sim.body import BodyShape, Pose, pelvis_height

DT = 1.0 / FPS


@dataclass(frozen=True)
class WalkParams:
    """One person's gait and the smooth random turning of one walk."""

    speed: float                        # m/s
    hip_amp: float                      # thigh swing amplitude, rad
    knee_amp: float                     # swing-phase knee flexion, rad
    arm_amp: float                      # shoulder swing amplitude, rad
    elbow_base: float                   # resting elbow flexion, rad
    lean: float                         # torso pitch, rad
    turn_amp: tuple[float, ...]         # rad/s per sinusoid of the turn rate
    turn_freq: tuple[float, ...]        # Hz
    turn_phase: tuple[float, ...]
    turn_start: float = 1e9             # s, start of one sharp turn (1e9: none)
    turn_angle: float = 0.0             # rad, total sharp-turn angle over turn_duration
    turn_duration: float = 1.5
    arm_out: float = 0.0                # upper-arm abduction, rad (elbows out)

    @property
    def gait_hz(self) -> float:
        """Gait cycles per second; faster walkers take longer and quicker strides."""
        return 0.55 + 0.35 * self.speed

    def turn_rate(self, t: float) -> float:
        rate = sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in zip(self.turn_amp, self.turn_freq, self.turn_phase))
        if self.turn_start <= t < self.turn_start + self.turn_duration:
            rate += self.turn_angle / self.turn_duration
        return float(rate)


def sample_walk(rng: np.random.Generator, speed: tuple[float, float], turn_rate_deg: float, *,
                sharp_turns: bool = True) -> WalkParams:
    """A random gait; ``turn_rate_deg`` bounds the smooth turning, plus maybe one sharp 45-90 degree turn."""
    v = float(rng.uniform(*speed))
    amps = rng.dirichlet(np.ones(3)) * np.deg2rad(turn_rate_deg) * rng.uniform(0.2, 1.0)
    sharp = sharp_turns and rng.random() < 0.35
    return WalkParams(
        speed=v, hip_amp=float(rng.uniform(0.28, 0.42) * (0.7 + 0.3 * v)), knee_amp=float(rng.uniform(0.8, 1.1)),
        arm_amp=float(rng.uniform(0.25, 0.55) * (0.6 + 0.4 * v)), elbow_base=float(rng.uniform(0.2, 0.6)),
        lean=float(rng.uniform(0.0, 0.12)),
        turn_amp=tuple(float(a) * rng.choice([-1, 1]) for a in amps),
        turn_freq=tuple(float(f) for f in rng.uniform(0.05, 0.35, 3)),
        turn_phase=tuple(float(p) for p in rng.uniform(0, 2 * np.pi, 3)),
        turn_start=float(rng.uniform(1.0, 8.0)) if sharp else 1e9,
        turn_angle=float(rng.uniform(np.pi / 4, np.pi / 2) * rng.choice([-1, 1])) if sharp else 0.0,
        arm_out=float(rng.uniform(0.05, 0.5)),
    )


def straight_walk(speed: float) -> WalkParams:
    """A walk without turning (for hand-placed test scenes)."""
    return WalkParams(speed=speed, hip_amp=0.35, knee_amp=0.9, arm_amp=0.4, elbow_base=0.3, lean=0.05,
                      turn_amp=(), turn_freq=(), turn_phase=())


class Walker:
    """The walking state (position, heading, gait phase); ``advance`` moves one 30 Hz step."""

    def __init__(self, shape: BodyShape, walk: WalkParams, start_xy: np.ndarray, heading: float,
                 phase: float = 0.0) -> None:
        self.shape, self.walk = shape, walk
        self.xy = np.asarray(start_xy, float).copy()
        self.heading = float(heading)
        self.phase = float(phase)
        self.t = 0.0

    def pose(self) -> Pose:
        w, ph = self.walk, self.phase
        hip_l = w.hip_amp * np.sin(ph)
        hips = (hip_l, -hip_l)
        knees = tuple(0.08 + w.knee_amp * max(0.0, np.cos(ph + off)) ** 1.5 for off in (0.0, np.pi))
        arm = w.arm_amp * np.sin(ph)
        shoulders = (-arm, arm)
        elbows = tuple(w.elbow_base + 0.4 * max(0.0, a) for a in shoulders)
        z = pelvis_height(self.shape, abs(hip_l)) - 0.015 * self.shape.scale * (1 - np.cos(2 * ph)) / 2
        return Pose(pelvis=np.array([self.xy[0], self.xy[1], z]), yaw=self.heading, hip=hips,
                    knee=knees, shoulder=shoulders, elbow=elbows, lean=w.lean,
                    head_pitch=0.05 * np.sin(2 * ph), arm_out=w.arm_out)

    def advance(self, heading_delta: float = 0.0) -> None:
        """Turn (smooth turning plus any external ``heading_delta``), then walk one step."""
        self.heading += self.walk.turn_rate(self.t) * DT + heading_delta
        self.xy += self.walk.speed * DT * np.array([np.cos(self.heading), np.sin(self.heading)])
        self.phase += 2 * np.pi * self.walk.gait_hz * DT
        self.t += DT
