"""The closed-loop experiment: replay each test sequence under each policy and count avoided collisions.

Rules (docs/avoid.md):

* Every policy replays the sequence from step 0 in the simulator; controllers act from the end of
  the first window on (after step WINDOW - 1), deciding before each step from what was observed.
* A colliding sequence (stored collision at step c) runs up to step c + HORIZON, i.e. its original
  length plus HORIZON steps; it is *avoided* when no collision happens in any of those steps.
* A non-colliding sequence runs its original length; it counts as a *false intervention* when the
  controller turned at least once, and as an *induced collision* when it now collides.
* ``none`` must reproduce the stored path and collision step exactly (``check_replay``), so its
  avoided share is measured, and is 0 by construction of a faithful replay.
* Intervals: 95 % percentile bootstrap over sequences (all sequences resampled together) or, with
  ``unit="scene"`` (unseen scenes), over scenes and then the sequences within each drawn scene, as
  the board's own intervals there (benchmark.metrics.bootstrap).
"""
from __future__ import annotations

import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from torch import nn
from tqdm import tqdm

from benchmark.avoid.controller import (
    DEFAULT_SIDE,
    POLICIES,
    Controller,
    ModelController,
    NoController,
    OracleController,
    check_model_for_avoid,
    check_side,
)
from benchmark.avoid.replay import ReplayStart, SceneReplay, ViewRenderer, check_replay, parse_sequence_id, synth_config
from benchmark.constants import HORIZON, WINDOW
from benchmark.data.format import Dataset
from benchmark.errors import ID_LIST_LIMIT, BenchmarkError, unknown_name
from benchmark.metrics.bootstrap import UNITS, ratio_interval, replicate_weights

#: The paper's controls (Algorithm 1): turn 5 degrees per step while the collision probability is >= 0.5.
DEFAULT_DELTA_DEG = 5.0
DEFAULT_THRESHOLD = 0.5


@dataclass(frozen=True, kw_only=True)
class SequenceOutcome:
    """One sequence under one policy."""

    sequence_id: str
    policy: str
    original_collision_step: int | None
    collision_step: int | None          # of this rollout, None when it never collided
    steps: int                          # steps this rollout took
    interventions: int                  # steps at which the controller turned
    peak_probability: float | None = None           # model policy: highest predicted collision probability
    path: np.ndarray = field(repr=False)            # [steps, 2] pelvis xy
    collision_xy: np.ndarray = field(repr=False)    # [K, 2] contact points of this rollout's collision

    @property
    def originally_colliding(self) -> bool:
        return self.original_collision_step is not None

    @property
    def avoided(self) -> bool:
        return self.originally_colliding and self.collision_step is None


@dataclass(frozen=True, kw_only=True)
class Rate:
    """A share with its bootstrap interval; None where the denominator is empty."""

    count: int
    total: int
    value: float | None
    ci_low: float | None
    ci_high: float | None

    def as_dict(self) -> dict[str, float | int | None]:
        return {"count": self.count, "total": self.total, "value": self.value,
                "ci_low": self.ci_low, "ci_high": self.ci_high}


@dataclass(frozen=True, kw_only=True)
class PolicySummary:
    policy: str
    avoided: Rate                        # over originally colliding sequences
    false_intervention: Rate             # over originally non-colliding sequences
    induced_collisions: int              # non-colliding sequences that collide under this policy
    mean_interventions_colliding: float | None
    mean_interventions_non_colliding: float | None

    def as_dict(self) -> dict[str, object]:
        return {"avoided": self.avoided.as_dict(), "false_intervention": self.false_intervention.as_dict(),
                "induced_collisions": self.induced_collisions,
                "mean_interventions_colliding": self.mean_interventions_colliding,
                "mean_interventions_non_colliding": self.mean_interventions_non_colliding}


@dataclass(frozen=True, kw_only=True)
class AvoidanceResult:
    delta_deg: float
    threshold: float
    side: str
    bootstrap_unit: str
    sequence_ids: list[str]
    outcomes: dict[str, list[SequenceOutcome]]     # policy -> one per sequence, in sequence_ids order
    summaries: dict[str, PolicySummary]
    wall_s: float


def drive(start: ReplayStart, controller: Controller, *, limit: int) -> tuple[int | None, int, np.ndarray]:
    """Step until a collision or ``limit`` steps: (collision step or None, interventions, contact xy).

    Each step's heading change is the walker's own steering plus the controller's turn; controllers
    are consulted from the end of the first window on (after step WINDOW - 1)."""
    rollout, steer = start.rollout, start.steer
    interventions = 0
    while rollout.num_steps < limit:
        own = steer(rollout) if steer is not None and rollout.num_steps else 0.0
        delta = controller.turn(rollout) if rollout.num_steps >= WINDOW else 0.0
        interventions += delta != 0.0
        result = rollout.step(heading_delta_rad=own + delta)
        if result.collided:
            return result.step, interventions, result.contact_points[:, :2].copy()
    return None, interventions, np.zeros((0, 2))


def _close(*resources: ViewRenderer | SceneReplay | None) -> None:
    for r in resources:
        if r is not None:
            r.close()


def _sequence_seed(seed: int, sequence_id: str) -> int:
    """A seed of its own for each sequence: ``seed`` and a stable hash of the id (not Python's ``hash``,
    which changes between processes)."""
    return seed * 2**32 + zlib.crc32(sequence_id.encode())


def _collision_step(value: object) -> int | None:
    return None if pd.isna(value) else int(value)


def _rate(flags: np.ndarray, members: np.ndarray, weights: list[np.ndarray]) -> Rate:
    """Share of ``flags`` among ``members`` (both [S] bool), with bootstrap replicates of it."""
    total = int(members.sum())
    count = int((flags & members).sum())
    if total == 0:
        return Rate(count=0, total=0, value=None, ci_low=None, ci_high=None)
    ci = ratio_interval(weights, flags & members, members)
    return Rate(count=count, total=total, value=count / total,
                ci_low=None if ci is None else ci[0], ci_high=None if ci is None else ci[1])


def summarize(policy: str, outcomes: list[SequenceOutcome], weights: list[np.ndarray]) -> PolicySummary:
    colliding = np.array([o.originally_colliding for o in outcomes], bool)
    avoided = np.array([o.avoided for o in outcomes], bool)
    turned = np.array([o.interventions > 0 for o in outcomes], bool)
    collided = np.array([o.collision_step is not None for o in outcomes], bool)
    counts = np.array([o.interventions for o in outcomes], float)
    return PolicySummary(
        policy=policy, avoided=_rate(avoided, colliding, weights),
        false_intervention=_rate(turned, ~colliding, weights),
        induced_collisions=int((collided & ~colliding).sum()),
        mean_interventions_colliding=float(counts[colliding].mean()) if colliding.any() else None,
        mean_interventions_non_colliding=float(counts[~colliding].mean()) if (~colliding).any() else None)


def check_controls(*, delta_deg: float, threshold: float, side: str = DEFAULT_SIDE) -> None:
    """The turn must be positive, the threshold a probability that can be reached, the side rule a known one."""
    if not delta_deg > 0:
        raise BenchmarkError(f"avoid.delta_deg must be > 0, got {delta_deg}")
    if not 0 < threshold <= 1:
        raise BenchmarkError(f"avoid.threshold must be in (0, 1], got {threshold}")
    check_side(side)


def run_avoidance(adapter: nn.Module | None, dataset: Dataset, sequence_ids: Sequence[str], *,
                  delta_deg: float = DEFAULT_DELTA_DEG, threshold: float = DEFAULT_THRESHOLD,
                  side: str = DEFAULT_SIDE, policies: Sequence[str] = POLICIES, n_boot: int = 1000, seed: int = 0,
                  unit: str = "sequence", coin_seed: int = 0, progress: bool = True) -> AvoidanceResult:
    """Replay ``sequence_ids`` of ``dataset`` under each policy (``none`` always runs first: it checks
    the replay reproduces the stored sequence). ``adapter`` is needed only for the ``model`` policy.
    ``seed`` draws the bootstrap replicates; ``coin_seed`` and the sequence id draw ``side=coin``'s sides,
    so a sequence's sides do not depend on which other sequences are replayed.

    The controls and the adapter are checked here for every caller; ``avoid_command`` checks them
    once more before loading data, so a bad setting fails before a dataset is generated."""
    for p in policies:
        if p not in POLICIES:
            raise unknown_name("avoid policy", p, POLICIES)
    check_controls(delta_deg=delta_deg, threshold=threshold, side=side)
    if unit not in UNITS:
        raise unknown_name("bootstrap unit", unit, UNITS)
    if not sequence_ids:
        raise BenchmarkError(f"no sequences to replay in dataset {dataset.name!r}")
    order = ["none", *[p for p in POLICIES if p in policies and p != "none"]]
    if "model" in order:
        if adapter is None:
            raise BenchmarkError("the model policy needs an adapter (checkpoint=<run>)")
        check_model_for_avoid(adapter, str(getattr(adapter, "NAME", type(adapter).__name__)))
    config = synth_config(dataset.meta)
    delta_rad = float(np.deg2rad(delta_deg))
    table = dataset.sequences.set_index("sequence_id")
    keys = {s: parse_sequence_id(s) for s in sequence_ids}
    missing = [s for s in sequence_ids if s not in table.index]
    if missing:
        raise unknown_name("sequence", missing[0], list(table.index), limit=ID_LIST_LIMIT)
    started = time.perf_counter()
    outcomes: dict[str, dict[str, SequenceOutcome]] = {p: {} for p in order}
    by_scene = sorted(sequence_ids, key=lambda s: (keys[s].scene_index, keys[s].sequence_index))
    bar = tqdm(total=len(by_scene), desc="avoid", unit="seq", disable=not progress)
    scene: SceneReplay | None = None
    renderer: ViewRenderer | None = None
    try:
        with dataset.sequence_reader() as read_sequence:
            for sid in by_scene:
                key = keys[sid]
                if scene is None or scene.scene_index != key.scene_index:
                    _close(renderer, scene)
                    scene = SceneReplay(config, key.scene_index)
                    renderer = ViewRenderer(scene.sim, adapter.views, adapter.modality) if "model" in order else None
                stored = read_sequence(sid)
                original = _collision_step(table.at[sid, "collision_step"])
                stored_steps = int(table.at[sid, "num_steps"])
                limit = stored_steps + (HORIZON if original is not None else 0)
                makers: dict[str, Callable[[], Controller]] = {
                    "none": NoController,
                    "oracle": lambda: OracleController(delta_rad=delta_rad, collision_step=original,
                                                       contact_points=stored["contact_points"]),
                    "model": lambda: ModelController(adapter, frames=renderer, delta_rad=delta_rad,
                                                     threshold=threshold, side=side,
                                                     coin_seed=_sequence_seed(coin_seed, sid)),
                }
                for policy in order:
                    start = scene.start(key.sequence_index)
                    rollout, controller = start.rollout, makers[policy]()
                    step, turns, contact = drive(start, controller, limit=stored_steps if policy == "none" else limit)
                    if policy == "none":
                        check_replay(sid, rollout, replay_collision=step, stored_collision=original,
                                     stored_trans=stored["trans"])
                    outcomes[policy][sid] = SequenceOutcome(
                        sequence_id=sid, policy=policy, original_collision_step=original, collision_step=step,
                        steps=rollout.num_steps, interventions=turns, path=np.asarray(rollout.pelvis)[:, :2],
                        peak_probability=getattr(controller, "peak_probability", None),
                        collision_xy=contact)
                bar.update()
    finally:
        bar.close()
        _close(renderer, scene)
    ordered = {p: [outcomes[p][s] for s in sequence_ids] for p in order}
    scenes = np.array([keys[s].scene_index for s in sequence_ids]) if unit == "scene" else None
    weights = list(replicate_weights(len(sequence_ids), n_boot=n_boot, seed=seed, clusters=scenes)) if n_boot else []
    return AvoidanceResult(delta_deg=float(delta_deg), threshold=float(threshold), side=side, bootstrap_unit=unit,
                           sequence_ids=list(sequence_ids), outcomes=ordered,
                           summaries={p: summarize(p, o, weights) for p, o in ordered.items()},
                           wall_s=round(time.perf_counter() - started, 2))
