"""Rebuild a stored sequence's rollout in the simulator, so a controller can change its future.

A scene is deterministic from (generator seed, scene index) (``benchmark.sim.simulate``).
``SceneReplay`` runs the simulator's own ``simulate_scene`` with ``run_sequence`` swapped for a
recorder: the scene, body, gait, start pose and phase of every sequence come from the generator's
code itself, whatever order it draws them in, and no physics or rendering is spent. ``check_replay``
compares a controller-free replay with the stored trajectory and collision step: if the simulator
changed since the dataset was made, the replay diverges and the experiment refuses to run.
"""
from __future__ import annotations

import copy
import inspect
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any
from unittest import mock

import numpy as np

from benchmark.constants import MIN_STEPS, VIEWS
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.sim import simulate
from benchmark.sim.config import SynthConfig
from benchmark.sim.gl import import_mujoco
from benchmark.sim.rollout import Rollout, SceneSim

mujoco = import_mujoco()

_SEQUENCE_ID = re.compile(r"^scene_(\d+)_seq_(\d+)$")
#: Largest pelvis deviation (m) between a replay and the stored float32 trajectory.
REPLAY_TOLERANCE_M = 1e-4


@dataclass(frozen=True, kw_only=True)
class SequenceKey:
    """Where a sequence comes from in the generator: scene index and attempt index in the scene."""

    scene_index: int
    sequence_index: int


def parse_sequence_id(sequence_id: str) -> SequenceKey:
    m = _SEQUENCE_ID.match(sequence_id)
    if m is None:
        raise BenchmarkError(f"sequence id {sequence_id!r} is not a generated copilot-synth id "
                             "(scene_<i>_seq_<k>); avoid replays simulator datasets only")
    return SequenceKey(scene_index=int(m.group(1)), sequence_index=int(m.group(2)))


def synth_config(meta: dict) -> SynthConfig:
    """The generator config stored in a dataset's metadata (imported datasets have none)."""
    generator = meta.get("generator")
    if not isinstance(generator, dict) or "seed" not in generator:
        from benchmark.data.paths import benchmark_tiers

        raise BenchmarkError(f"dataset {meta.get('name')!r} has no copilot-synth generator config; "
                             f"avoid replays simulator datasets only (valid: {', '.join(benchmark_tiers())})")
    return SynthConfig.from_dict(generator)


@dataclass(frozen=True, kw_only=True)
class ReplayStart:
    """A rollout at step 0 and the walker's own steering (the generator's ``steer``; None: walks blind).

    The person keeps steering as they did in the dataset; a controller's turn adds to it."""

    rollout: Rollout
    steer: Callable[[Rollout], float] | None


class SceneReplay:
    """One scene as the generator built it; ``start(k)`` restarts its sequence ``k`` at step 0."""

    def __init__(self, config: SynthConfig, scene_index: int) -> None:
        self.config, self.scene_index = config, scene_index
        self._starts: dict[str, dict[str, Any]] = {}
        signature = inspect.signature(simulate.run_sequence)

        def record(*args: Any, **kwargs: Any) -> None:
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            self._starts[bound.arguments["seq_id"]] = dict(bound.arguments)

        with mock.patch.object(simulate, "run_sequence", record):   # builds the scene; record() keeps each start
            simulate.simulate_scene(config, scene_index)
        first = next(iter(self._starts.values()), None)
        if first is None:
            raise BenchmarkError(f"scene {scene_index} of {config.name!r} has no sequences to replay")
        self.sim: SceneSim = first["sim"]

    def start(self, sequence_index: int) -> ReplayStart:
        """A fresh rollout of sequence ``sequence_index``, built as ``run_sequence`` builds it."""
        seq_id = simulate.sequence_id(simulate.scene_id(self.scene_index), sequence_index)
        if seq_id not in self._starts:
            raise unknown_name("sequence", seq_id, self._starts)
        a, c = self._starts[seq_id], self.config
        rollout = Rollout(a["sim"], a["shape"], a["walk"], a["start_xy"], a["heading"], phase=a["phase"],
                          contact_samples=c.contact_samples, contact_sample_radius=c.contact_sample_radius)
        return ReplayStart(rollout=rollout, steer=copy.deepcopy(a.get("steer")))   # a stateful steer starts afresh

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> SceneReplay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_replay(sequence_id: str, rollout: Rollout, *, replay_collision: int | None,
                 stored_collision: int | None, stored_trans: np.ndarray) -> None:
    """Fail unless a controller-free replay walked the stored path and collided at the stored step."""
    replayed = np.asarray(rollout.pelvis)
    n = min(len(replayed), len(stored_trans))
    gap = float(np.abs(replayed[:n] - stored_trans[:n]).max()) if n else np.inf
    if n < MIN_STEPS or gap > REPLAY_TOLERANCE_M or replay_collision != stored_collision \
            or len(replayed) != len(stored_trans):
        raise BenchmarkError(
            f"replay of {sequence_id} does not reproduce the dataset (path gap {gap:.2g} m over {n} steps, "
            f"collision step {replay_collision} vs stored {stored_collision}); the simulator changed since "
            "the dataset was generated: regenerate it with `copilot-bench generate`")


class ViewRenderer:
    """Renders only the views, in the one modality, that a model reads.

    ``SceneSim.render`` draws all six views in RGB and depth (12 renders a step); a root-view RGB model
    needs one, which makes the closed loop about four times faster. It draws with the scene's own
    model, data and visual options, so its frames equal the matching slices of ``SceneSim.render``.
    """

    def __init__(self, sim: SceneSim, views: Sequence[str], modality: str) -> None:
        self.sim, self.modality = sim, modality
        self.views = [VIEWS.index(v) for v in views]
        self._renderer = mujoco.Renderer(sim.model, sim.image_size, sim.image_size)
        if modality == "depth":
            self._renderer.enable_depth_rendering()

    def __call__(self, rollout: Rollout, step: int) -> np.ndarray:
        """[V, H, W, 3] uint8 RGB or [V, H, W] float32 depth (m) of the model's views at a past step."""
        d, r = self.sim.data, self._renderer
        d.cam_xpos[:] = rollout.cam_pos[step]
        d.cam_xmat[:] = rollout.cam_xmat[step].reshape(len(VIEWS), 9)
        frames = []
        for v in self.views:
            r.update_scene(d, camera=v, scene_option=self.sim.option)
            frames.append(r.render())
        return np.stack(frames)

    def close(self) -> None:
        self._renderer.close()
