"""The generator settings of one copilot-synth tier (the ``generator:`` mapping of its YAML)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from benchmark.errors import BenchmarkError

MAX_IMAGE_SIZE = 224


@dataclass(frozen=True)
class SynthConfig:
    """Everything that decides a generated dataset; (seed, scene index) fixes each scene.

    ``sequences_per_scene`` is the number of attempted rollouts per scene: rollouts that
    collide before step 30 are dropped (DESIGN §2), so a scene keeps at most that many.
    """

    name: str
    seed: int
    num_scenes: int
    sequences_per_scene: int
    image_size: int = 64
    fov_deg: float = 90.0
    rooms: tuple[int, int] = (1, 4)
    furniture: tuple[int, int] = (15, 40)
    speed: tuple[float, float] = (0.6, 1.6)            # walking speed, m/s
    height: tuple[float, float] = (1.5, 1.95)          # body height, m
    girth: tuple[float, float] = (0.85, 1.2)           # lateral/radial scale of the body
    aim_fraction: float = 0.85                          # rollouts started facing an obstacle (the rest steer) ...
    aim_seconds: tuple[float, float] = (1.5, 10.0)     # ... reached after this much straight walking, s
    turn_rate_deg: float = 30.0                         # peak smooth turn rate of free walks, deg/s
    contact_samples: int = 12                           # extra touched-surface samples per contact
    contact_sample_radius: float = 0.08                 # m, disc around each contact on its surface
    visibility_tolerance: float = 0.08                  # m, occlusion test against rendered depth

    def __post_init__(self) -> None:
        if not 16 <= self.image_size <= MAX_IMAGE_SIZE:
            raise BenchmarkError(f"image_size {self.image_size} is out of range; valid: 16..{MAX_IMAGE_SIZE}")
        lo, hi = self.rooms
        if not 1 <= lo <= hi <= 4:
            raise BenchmarkError(f"rooms {self.rooms} is out of range; valid: 1 <= min <= max <= 4")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SynthConfig:
        """Build from a YAML mapping; unknown or missing keys are user errors, not TypeErrors."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for key in d:
            if key not in fields:
                raise BenchmarkError(
                    f"unknown synth generator key {key!r}; valid: {', '.join(sorted(fields))}")
        required = [n for n, f in fields.items()
                    if f.default is dataclasses.MISSING and n not in d]
        if required:
            raise BenchmarkError(f"synth generator config is missing {', '.join(required)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**values)
