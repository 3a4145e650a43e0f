"""Time2Col baseline (Multi-stream VGG, supplement "Additional Details on Baselines").

A VGG-style 2D CNN shared across frames; flattened frame features are concatenated over
time and fed to a two-layer MLP; the un-flattened feature maps feed the localization
branch. The paper runs it on the root view; with several views the first MLP layer is
shared per view and the second sees all views concatenated (late fusion), so root-only is
exactly the paper's model.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import torch
from einops import rearrange
from torch import Tensor, nn

from baselines.common import (
    CHANNELS,
    LocalizationHead,
    check_frames,
    check_geometry,
    resolve_size,
    split_logits,
    standardize,
)
from benchmark.constants import NUM_FRAMES, NUM_JOINTS
from benchmark.contract import AdapterOutput, PretrainedFile
from benchmark.registry import register_adapter


@dataclass(frozen=True)
class CNNSize:
    """``stages`` VGG stages (convs then 2x2 max-pool) give feature stride 2**stages."""

    width: int
    stages: int
    convs_per_stage: int
    max_channels: int
    hidden: int
    map_stride: int
    channels_last: bool = False
    #: Standardise the input per channel (``baselines.common.INPUT_STATS``).
    input_norm: bool = True


CNN_SIZES: dict[str, CNNSize] = {
    "tiny": CNNSize(width=4, stages=2, convs_per_stage=1, max_channels=8, hidden=16, map_stride=1),
    "cpu": CNNSize(width=16, stages=3, convs_per_stage=2, max_channels=64, hidden=128, map_stride=2, channels_last=True),
    "paper": CNNSize(width=64, stages=5, convs_per_stage=2, max_channels=512, hidden=512, map_stride=1),
}


@register_adapter("time2col")
class Time2Col(nn.Module):
    NAME = "time2col"
    #: ImageNet VGG whose conv stack is exactly ``size=paper``'s (2 convs in each of 5 stages).
    INIT_FILE: ClassVar[PretrainedFile] = PretrainedFile(
        name="vgg13_bn-abd245e5.pth",
        url="https://download.pytorch.org/models/vgg13_bn-abd245e5.pth",
        what="torchvision VGG-13 with batch norm trained on ImageNet (torchvision.models.VGG13_BN_Weights.IMAGENET1K_V1)",
    )

    def __init__(
        self, *, views: tuple[str, ...], modality: str, map: bool, image_size: int, size: str, **options: Any
    ) -> None:
        super().__init__()
        cfg = resolve_size(CNN_SIZES, size, options, adapter=self.NAME)
        stride = 2**cfg.stages
        check_geometry(adapter=self.NAME, image_size=image_size, stride=stride, map_stride=cfg.map_stride)
        self.views, self.modality, self.predicts_map = tuple(views), modality, map
        self.cfg, self.image_size = cfg, image_size
        layers: list[nn.Module] = []
        channels = CHANNELS[modality]
        for stage in range(cfg.stages):
            out = min(cfg.width * 2**stage, cfg.max_channels)
            for _ in range(cfg.convs_per_stage):
                layers += [nn.Conv2d(channels, out, 3, padding=1), nn.BatchNorm2d(out), nn.ReLU(inplace=True)]
                channels = out
            layers.append(nn.MaxPool2d(2))
        self.cnn = nn.Sequential(*layers)
        flat = NUM_FRAMES * channels * (image_size // stride) ** 2
        self.frame_mlp = nn.Sequential(nn.Linear(flat, cfg.hidden), nn.ReLU(inplace=True))
        self.head = nn.Linear(len(self.views) * cfg.hidden, NUM_JOINTS + 1)
        self.map_head = (
            LocalizationHead(in_channels=channels, stride=stride, map_stride=cfg.map_stride, image_size=image_size)
            if map
            else None
        )
        if cfg.channels_last:
            self.to(memory_format=torch.channels_last)

    def load_init(self, path: Path) -> Any:
        """Start the conv stack from a torchvision VGG state dict (``baselines.pretrained``); returns its ``InitReport``."""
        from baselines.pretrained import load_vgg

        return load_vgg(self, path)

    def forward(self, frames: Tensor) -> AdapterOutput:
        check_frames(frames, adapter=self.NAME, views=len(self.views), channels=CHANNELS[self.modality],
                     image_size=self.image_size)
        b, nv, nt = frames.shape[:3]
        x = (standardize(frames, self.modality) if self.cfg.input_norm else frames).flatten(0, 2)
        if self.cfg.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        features = self.cnn(x)
        per_view = rearrange(features, "(b v t) c h w -> b v (t c h w)", b=b, v=nv, t=nt)
        logits = self.head(self.frame_mlp(per_view).flatten(1))
        map_logits = None if self.map_head is None else self.map_head(features).unflatten(0, (b, nv, nt))
        return split_logits(logits, map_logits)
