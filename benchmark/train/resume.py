"""Exact resume: what a Lightning checkpoint lacks for an interrupted training to continue as if never stopped.

Lightning restores the weights, optimiser, scheduler, loop counters and callback states. It
does not restore the random streams: the train loader's generator (which draws each epoch's
shuffle) and the global torch / numpy / Python generators (dropout, augmentation). Without
them a resumed epoch repeats the first epoch's order, and the training diverges from an
uninterrupted one. :class:`ResumeState` saves them with every checkpoint and restores them on
resume. It also carries the training's identity (data, split, protocol), so a resume under
other settings is refused, and the epochs at which the training was resumed, which
``train.json`` and ``result.json`` record.

Exact on one process with ``num_workers: 0`` (every shipped protocol); with DDP, Lightning's
distributed sampler shuffles by epoch number and needs nothing restored. With loader workers,
persistent worker processes draw their seeds once per process, so a resumed training's
workers are seeded differently (the order of batches is still restored).
"""
from __future__ import annotations

import random
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lightning.pytorch.callbacks import Callback

from benchmark.errors import BenchmarkError


def _rng_states() -> dict[str, Any]:
    """The global generators' states as tensors, lists and numbers (what Lightning's ``weights_only`` load accepts)."""
    name, keys, pos, has_gauss, cached = np.random.get_state()
    states: dict[str, Any] = {"torch": torch.get_rng_state(), "numpy": [name, keys.tolist(), pos, has_gauss, cached],
                              "python": [random.getstate()[0], list(random.getstate()[1]), random.getstate()[2]]}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def _set_rng_states(states: Mapping[str, Any]) -> None:
    torch.set_rng_state(states["torch"])
    name, keys, pos, has_gauss, cached = states["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))
    version, internal, gauss_next = states["python"]
    random.setstate((version, tuple(internal), gauss_next))
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


class ResumeState(Callback):
    """Saves the loader generator and global RNG states with each checkpoint and restores them on resume."""

    def __init__(self, generator: torch.Generator, identity: Mapping[str, Any], resumed_at: list[int]) -> None:
        self.generator = generator
        self.identity = dict(identity)
        #: Epochs at which this training was resumed (empty for an uninterrupted one), see :func:`resumed_epochs`.
        self.resumed_at = list(resumed_at)

    def state_dict(self) -> dict[str, Any]:
        return {"identity": self.identity, "resumed_at": list(self.resumed_at),
                "generator": self.generator.get_state(), "rng": _rng_states()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.generator.set_state(state_dict["generator"])
        _set_rng_states(state_dict["rng"])


def resumed_epochs(checkpoint: Path | None) -> list[int]:
    """The epochs a training resumed from ``checkpoint`` was resumed at: the checkpoint's own history
    plus the epoch after the checkpoint's (the first one this process trains)."""
    if checkpoint is None:
        return []
    state = read_resume_state(checkpoint)
    return [*state["resumed_at"], state["epoch"] + 1]


def read_resume_state(checkpoint: Path) -> dict[str, Any]:
    """The :class:`ResumeState` saved in a Lightning checkpoint, with the checkpoint's ``epoch``;
    a checkpoint written before it existed (no state) cannot be resumed exactly and is refused."""
    from benchmark.eval.checkpoint import read_checkpoint

    ckpt = read_checkpoint(checkpoint)
    if not isinstance(ckpt, dict):
        raise BenchmarkError(f"cannot load checkpoint {checkpoint}: not a Lightning checkpoint")
    state = ckpt.get("callbacks", {}).get(ResumeState.__qualname__)
    if state is None:
        raise BenchmarkError(f"checkpoint {checkpoint} has no resume state (written by an older copilot-bench), so "
                             "it cannot be resumed exactly; delete the training folder to start over")
    return {**state, "epoch": int(ckpt.get("epoch", -1))}
