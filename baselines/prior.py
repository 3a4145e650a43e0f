"""The floor row: predict the training labels' frequencies and a uniform map, ignoring the input."""
from __future__ import annotations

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

    def fit_labels(self, col: Tensor, joint: Tensor) -> None:
        """Col frequency over all windows; joint frequencies over positive windows, where the
        joint term is trained and evaluated (docs/spec.md §2-3)."""
        if col.dim() != 1 or joint.shape != (col.shape[0], NUM_JOINTS) or col.numel() == 0:
            raise BenchmarkError(
                f"adapter 'prior': fit_labels needs col [N] and joint [N, {NUM_JOINTS}] with N > 0, "
                f"got {list(col.shape)} and {list(joint.shape)}"
            )
        positive = joint[col > 0.5]
        joint_freq = positive.float().mean(0) if len(positive) else joint.float().mean(0)
        self.col_logit.copy_(torch.logit(col.float().mean().clamp(_EPS, 1 - _EPS)))
        self.joint_logits.copy_(torch.logit(joint_freq.clamp(_EPS, 1 - _EPS)))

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
