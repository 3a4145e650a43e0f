"""The floor row: the best the training labels allow without looking at the input.

Collision: the training frequency (its 0.5 decision is the majority class, the accuracy floor).
Joints: the constant joint set with the best F1@4/6/10 on the training positives, which the
runner finds (``benchmark.metrics.reference``) and hands over as ``named_joints``: F1@N scores
0.5 decisions, and each joint's frequency is below 0.5 on synth_small, so frequencies would name
no joint and score 0, far under what always naming the hands scores. Maps: uniform."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor, nn

from benchmark.constants import NUM_JOINTS
from benchmark.contract import AdapterOutput
from benchmark.errors import BenchmarkError
from benchmark.registry import register_adapter

#: Frequencies are clamped away from 0 and 1 so logits stay finite on one-class training sets.
_EPS = 1e-4


@register_adapter("prior")
class Prior(nn.Module):
    """Constant logits; before ``fit_labels`` every probability is 0.5."""

    NAME = "prior"
    trainable = False

    def __init__(
        self, *, views: tuple[str, ...], modality: str, map: bool, image_size: int, size: str, **options: Any
    ) -> None:
        super().__init__()
        if options:
            raise BenchmarkError(f"adapter 'prior' takes no size options, got {', '.join(sorted(options))}")
        self.views, self.modality, self.predicts_map = tuple(views), modality, map
        self.image_size = image_size
        self.register_buffer("col_logit", torch.zeros(()))
        self.register_buffer("joint_logits", torch.zeros(NUM_JOINTS))

    def fit_labels(self, col: Tensor, joint: Tensor, *, named_joints: Sequence[int]) -> None:
        """Col frequency over all windows; joints: probability 1 - 1e-4 for ``named_joints`` (the
        runner's best constant set on the positive windows, where joints are trained and evaluated,
        docs/spec.md §2-3), 1e-4 for the others."""
        if col.dim() != 1 or joint.shape != (col.shape[0], NUM_JOINTS) or col.numel() == 0:
            raise BenchmarkError(
                f"adapter 'prior': fit_labels needs col [N] and joint [N, {NUM_JOINTS}] with N > 0, "
                f"got {list(col.shape)} and {list(joint.shape)}"
            )
        bad = [j for j in named_joints if not (isinstance(j, int) and 0 <= j < NUM_JOINTS)]
        if bad:
            raise BenchmarkError(f"adapter 'prior': named_joints must be joint indices in [0, {NUM_JOINTS}), "
                                 f"got {bad[0]!r}")
        named = torch.full((NUM_JOINTS,), _EPS)
        named[list(named_joints)] = 1 - _EPS
        self.col_logit.copy_(torch.logit(col.float().mean().clamp(_EPS, 1 - _EPS)))
        self.joint_logits.copy_(torch.logit(named))

    def forward(self, frames: Tensor) -> AdapterOutput:
        b = frames.shape[0]
        map_logits = (
            frames.new_zeros(b, len(self.views), frames.shape[2], self.image_size, self.image_size)
            if self.predicts_map
            else None
        )
        return AdapterOutput(
            col_logit=self.col_logit.expand(b).to(frames.dtype),
            joint_logits=self.joint_logits.expand(b, NUM_JOINTS).to(frames.dtype),
            map_logits=map_logits,
        )
