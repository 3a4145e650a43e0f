"""Appearance augmentation of training clips (the protocol's ``augment``; off unless set).

The synthetic scenes differ in the colours and textures of their walls, floor and furniture
(``benchmark.sim.scenes``), while val shares its scenes with train: an RGB model can tie what it
learned to the training scenes' appearance. Recolouring each training clip — one transform for all
of its views and frames, so the clip stays one consistent scene — keeps geometry, edges and motion
and changes only what a new scene changes. Depth frames (one channel) carry no colour and pass
unchanged; val, test, ``avoid`` and ``predict`` never see it.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import torch

from benchmark.errors import BenchmarkError


@dataclass(frozen=True)
class ColorAugment:
    """``color``: each channel's gain is drawn from [1 - color, 1 + color] and one brightness shift
    from [-color / 2, color / 2]; ``shuffle``: the probability that a clip's RGB channels are
    permuted first (a hue change the gains alone cannot make)."""

    color: float = 0.0
    shuffle: float = 0.0

    def __post_init__(self) -> None:
        for name in self.keys():
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise BenchmarkError(f"protocol.augment.{name}={getattr(self, name)}: must lie in [0, 1] (0 is off)")

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> ColorAugment:
        known = set(cls.keys())
        unknown = sorted(set(cfg or {}) - known)
        if unknown:
            raise BenchmarkError(f"protocol.augment.{unknown[0]}: unknown key; valid: {', '.join(sorted(known))}")
        return cls(**{k: float(v) for k, v in dict(cfg or {}).items()})

    @property
    def active(self) -> bool:
        return self.color > 0.0 or self.shuffle > 0.0

    def __call__(self, frames: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """``frames [B, V, T, C, H, W]`` in [0, 1] -> recoloured frames (a new tensor); C != 3 unchanged."""
        if not self.active or frames.shape[3] != 3:
            return frames
        b = frames.shape[0]
        opts = {"generator": generator, "device": frames.device}
        out = frames
        if self.shuffle > 0.0:
            perm = torch.stack([torch.randperm(3, **opts) for _ in range(b)])                   # [B, 3]
            swap = torch.rand(b, **opts) < self.shuffle
            perm = torch.where(swap[:, None], perm, torch.arange(3, device=frames.device))
            out = torch.take_along_dim(out, perm[:, None, None, :, None, None], dim=3)
        if self.color > 0.0:
            gain = 1.0 + self.color * (2.0 * torch.rand(b, 3, dtype=out.dtype, **opts) - 1.0)
            shift = self.color * (torch.rand(b, 1, dtype=out.dtype, **opts) - 0.5)
            out = out * gain[:, None, None, :, None, None] + shift[:, None, None, :, None, None]
        return out.clamp(0.0, 1.0)
