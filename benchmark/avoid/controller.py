"""The heading controllers: the paper's heatmap-driven policy (Algorithm 1) and the two references.

Sign convention: heading (yaw) is counter-clockwise about +z seen from above, so a positive
heading change turns the body LEFT. A camera image's column index grows to the camera's right
(``benchmark.sim.cameras.project_points``), so the left half of the root view's heatmap is the
body's left. The controller turns away from the half with more predicted mass: more mass on
the left -> negative change (turn right), more on the right -> positive change (turn left);
an exact tie turns left.

Every controller answers one question between two steps: ``turn(rollout)`` -> heading change
(radians) for the next step, given everything the rollout has produced so far.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
import torch
from torch import nn

from benchmark.constants import CONTROL_FRAMES, HORIZON, ROOT_VIEW, WINDOW
from benchmark.contract import call_adapter, map_probs
from benchmark.data.format import depth_to_mm
from benchmark.data.loader import frames_to_input
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.sim.rollout import Rollout

POLICIES: tuple[str, ...] = ("none", "oracle", "model")
#: How the model policy picks its side (``avoid.side``): ``each_step`` reads it from every step's map
#: (Algorithm 1); ``hold`` reads it when the gate opens and keeps it until the gate closes, so that
#: a map that points the wrong way now and then cannot undo the turns already made; ``coin`` is the
#: side-blind control of ``hold``: the same gate and persistence, the side a seeded coin's, so that
#: ``hold`` against ``coin`` measures what the map's side adds to the gate.
SIDE_RULES: tuple[str, ...] = ("each_step", "hold", "coin")
#: Algorithm 1's rule, the paper's controller.
DEFAULT_SIDE = "each_step"
#: The rules that keep the side chosen when the gate opens until it closes.
HELD_SIDE_RULES: frozenset[str] = frozenset({"hold", "coin"})


def check_side(side: str) -> None:
    """``side`` must name one of SIDE_RULES (``avoid.side``)."""
    if side not in SIDE_RULES:
        raise unknown_name("avoid.side", side, SIDE_RULES)


class Controller(Protocol):
    def turn(self, rollout: Rollout) -> float:
        """Heading change (rad) to apply at the next step."""
        ...


def turn_sign(left_mass: float, right_mass: float) -> float:
    """+1 (turn left) or -1 (turn right): away from the side with more collision mass."""
    return -1.0 if left_mass > right_mass else 1.0


def heatmap_turn_sign(probs: np.ndarray) -> float:
    """``turn_sign`` of an [H, W] map split into its left (columns < W/2) and right halves."""
    w = probs.shape[-1]
    return turn_sign(float(probs[:, : w // 2].sum()), float(probs[:, (w + 1) // 2:].sum()))


class NoController:
    """The ``none`` reference: never turns (the replay of the stored sequence)."""

    def turn(self, rollout: Rollout) -> float:
        return 0.0


class OracleController:
    """The ``oracle`` reference: turns by ``delta_rad`` during the true last HORIZON steps before the
    original collision, away from the side of the stored contact points relative to the current heading."""

    def __init__(self, *, delta_rad: float, collision_step: int | None, contact_points: np.ndarray) -> None:
        self.delta_rad, self.collision_step = delta_rad, collision_step
        self.target = contact_points[:, :2].mean(axis=0) if len(contact_points) else None

    def turn(self, rollout: Rollout) -> float:
        step = rollout.num_steps - 1                          # newest observed step
        if self.collision_step is None or self.target is None or not 0 < self.collision_step - step <= HORIZON:
            return 0.0
        yaw = rollout.yaw[-1]
        rel = self.target - rollout.pelvis[-1][:2]
        left_of_heading = float(np.cos(yaw) * rel[1] - np.sin(yaw) * rel[0])   # z of heading x rel
        return turn_sign(max(left_of_heading, 0.0), max(-left_of_heading, 0.0)) * self.delta_rad


def check_model_for_avoid(adapter: nn.Module, model_name: str) -> None:
    """avoid needs a collision map of the root view to choose a side."""
    if not adapter.predicts_map:
        raise BenchmarkError(f"model {model_name!r} predicts no collision maps (map=false); avoid needs map=true "
                             "to choose the side to turn away from")
    if ROOT_VIEW not in adapter.views:
        raise BenchmarkError(f"model {model_name!r} reads views {', '.join(adapter.views)}; avoid needs the root "
                             f"view {ROOT_VIEW!r} among them to choose the side")


#: The adapter's views of one past step in its modality: ([V, H, W, 3] uint8 RGB or [V, H, W] depth in m).
FrameSource = Callable[[Rollout, int], np.ndarray]


class ModelController:
    """Algorithm 1: while ``sigmoid(col_logit) >= threshold``, turn by ``delta_rad`` away from the heatmap
    half with more mass (root view, newest frame). Input: the last WINDOW steps sampled at CONTROL_FRAMES,
    so the newest frame is the tail; each step is rendered once, at the pose the body actually had.
    ``side`` is one of SIDE_RULES: with ``hold`` the side of the gate's first step is kept while it stays open;
    with ``coin`` that side is drawn by ``numpy.random.default_rng(coin_seed)`` instead of read from the map."""

    def __init__(self, adapter: nn.Module, *, frames: FrameSource, delta_rad: float, threshold: float,
                 side: str = DEFAULT_SIDE, coin_seed: int = 0) -> None:
        check_side(side)
        self.adapter, self.frames, self.delta_rad, self.threshold = adapter, frames, delta_rad, threshold
        self.side = side
        self._coin = np.random.default_rng(coin_seed)
        self._held: float | None = None      # hold, coin: the sign chosen when the gate opened
        self._root = list(adapter.views).index(ROOT_VIEW)
        self._cache: dict[int, torch.Tensor] = {}
        self.peak_probability: float | None = None    # highest collision probability predicted so far

    def _observe(self, rollout: Rollout, step: int) -> torch.Tensor:
        """[V, C, H, W] input of one step, converted exactly as the training loader converts stored frames
        (depth is rounded to the stored millimetres first)."""
        if step not in self._cache:
            x = self.frames(rollout, step)
            modality = self.adapter.modality
            self._cache[step] = frames_to_input(depth_to_mm(x) if modality == "depth" else x, modality)
        return self._cache[step]

    def turn(self, rollout: Rollout) -> float:
        newest = rollout.num_steps - 1
        start = newest - (WINDOW - 1)
        if start < 0:
            return 0.0
        frames = torch.stack([self._observe(rollout, start + f) for f in CONTROL_FRAMES], dim=1)  # [V, T, C, H, W]
        for old in [s for s in self._cache if s < start]:
            del self._cache[old]
        with torch.no_grad():
            out = call_adapter(self.adapter, frames.unsqueeze(0))
        p = float(torch.sigmoid(out.col_logit[0]))
        self.peak_probability = p if self.peak_probability is None else max(self.peak_probability, p)
        if p < self.threshold:
            self._held = None
            return 0.0
        if self._held is not None:
            return self._held * self.delta_rad
        if self.side == "coin":
            sign = 1.0 if self._coin.random() < 0.5 else -1.0
        else:
            sign = heatmap_turn_sign(map_probs(out.map_logits[0, self._root, -1]).numpy())
        if self.side in HELD_SIDE_RULES:
            self._held = sign
        return sign * self.delta_rad
