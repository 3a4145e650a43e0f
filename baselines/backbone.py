"""The starting point of ``protocol=cpu``'s transformers: a small TimeSformer pretrained in the simulator.

The paper fine-tunes every transformer from TimeSformer trained on Kinetics-600. No such weights
exist at ``size=cpu``, and from random weights the RGB transformers learn little beyond the
colours of their patches (docs/protocol.md, "Why a pretrained backbone"). This module pretrains
the same kind of network — divided space-time attention (across time, then within the frame,
TimeSformer's ``divST``) at ``size=cpu`` — on single-view clips of the *training* subset, to
regress the depth of every patch from RGB through a linear read-out that is dropped afterwards
(``copilot-bench pretrain`` runs it, through :class:`DepthPretext`; this module holds the network, the
targets and the file layout).
It is saved in TimeSformer's own file layout, so the loader that maps the Kinetics weights onto
every adapter (``baselines.pretrained.map_timesformer``) maps this file the same way: spatial
attention into the joint and within-frame stages, temporal attention into across-time, a new
view axis starting as an identity, the first layer summed over RGB for depth input.
``JointST`` is the same pretraining with TimeSformer's joint space-time block, in its ``jointST``
layout (``attn`` only): the shipped start of the adapters whose one attention is joint (3D ST, 4D
full; docs/protocol.md, "A backbone with joint attention"), which the divided file would fill from
its within-frame attention alone.

Depth is a training-time target here, never an input: the RGB models still see only RGB, but they
start from a network that was taught geometry with the simulator's depth (the RGB-vs-depth rows
of Table 2 compare inputs, not what pretraining knew). No val or test window is read.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import Tensor

from baselines.common import ACROSS_TIME, INPUT_STATS, SPACE_TIME, WITHIN_FRAME, TransformerAdapter, standardize
from baselines.pretrained import TIMESFORMER_INPUT
from benchmark.constants import ROOT_VIEW

#: The file's format tag, under the ``copilot_bench`` key next to ``model_state``.
FORMAT = "copilot-bench TimeSformer backbone v1"


class PretextNetwork(TransformerAdapter):
    """A TimeSformer on one view: the pretraining network. Not a registered adapter; only its
    backbone is kept, under TimeSformer's names (``FILE_STAGES``: the (norm, attention) names of
    each of ``STAGES``)."""

    FILE_STAGES: tuple[tuple[str, str], ...] = ()

    def __init__(self, *, image_size: int, size: str, **options: Any) -> None:
        super().__init__(views=(ROOT_VIEW,), modality="rgb", map=False, image_size=image_size, size=size, **options)


class DividedST(PretextNetwork):
    """TimeSformer's divided space-time block: across time, then within the frame (``divST``)."""

    NAME = "timesformer_divst"
    STAGES = ((ACROSS_TIME,), (WITHIN_FRAME,))
    FILE_STAGES = (("temporal_norm1", "temporal_attn"), ("norm1", "attn"))


class JointST(PretextNetwork):
    """TimeSformer's joint space-time block: every patch of every frame at once (``jointST``), the
    attention of the adapters the loader fills from a file's ``attn`` alone (3D ST, 4D full)."""

    NAME = "timesformer_jointst"
    STAGES = ((SPACE_TIME,),)
    FILE_STAGES = (("norm1", "attn"),)


#: The pretext's attention (the recipe's ``attention``) -> its network (the shipped file each makes:
#: ``baselines.common.SHIPPED_FILES``, with a JSON record and a PNG beside it).
BACKBONES: dict[str, type[PretextNetwork]] = {"divided": DividedST, "joint": JointST}


def depth_targets(depth: Tensor, patch: int) -> Tensor:
    """``depth [B, V, T, 1, H, W]`` in metres -> each patch's mean standardised depth ``[B, V, T, N, 1]``,
    the token order of ``TransformerAdapter.features``."""
    b, v = depth.shape[:2]
    pooled = F.avg_pool2d(standardize(depth, "depth").flatten(0, 2), patch)
    return rearrange(pooled, "(b v t) 1 gh gw -> b v t (gh gw) 1", b=b, v=v)


def timesformer_state(model: PretextNetwork) -> dict[str, Tensor]:
    """The backbone under TimeSformer's tensor names, so ``map_timesformer`` reads it like a Kinetics file.

    The first layer is re-expressed for TimeSformer's input normalisation (the loader rescales it
    back to the adapter's, exactly); the single view's embedding is folded into the space embedding
    (every pretraining token carried it); ``temporal_fc`` is the identity (our across-time stage has
    one output projection, which the loader folds with it; a joint file has none)."""
    ours = {k: v.detach().clone() for k, v in model.state_dict().items()}
    mean, std = INPUT_STATS["rgb"]
    mean0, std0 = (torch.tensor(v) for v in TIMESFORMER_INPUT)
    weight = ours["patch_embed.weight"] * (std0 / std)[None, :, None, None]
    bias = ours["patch_embed.bias"] - (weight * ((mean - mean0) / std0)[None, :, None, None]).sum(dim=(1, 2, 3))
    dim = model.cfg.dim
    state = {
        "patch_embed.proj.weight": weight,
        "patch_embed.proj.bias": bias,
        "pos_embed": torch.cat([torch.zeros(1, dim), ours["pos_space"] + ours["pos_view"][0]])[None],
        "time_embed": ours["pos_time"][None],
        "norm.weight": ours["norm.weight"],
        "norm.bias": ours["norm.bias"],
    }
    pairs = [("norm2", "mlp_norm"), ("mlp.fc1", "mlp.0"), ("mlp.fc2", "mlp.2")]
    for stage, (norm, attn) in enumerate(model.FILE_STAGES):
        pairs += [(norm, f"norms.{stage}"), (f"{attn}.qkv", f"attns.{stage}.qkv"),
                  (f"{attn}.proj", f"attns.{stage}.proj")]
    for i in range(model.cfg.depth):
        blk = f"blocks.{i}"
        for theirs, mine in pairs:
            for field in ("weight", "bias"):
                state[f"{blk}.{theirs}.{field}"] = ours[f"{blk}.{mine}.{field}"]
        if any(attn == "temporal_attn" for _, attn in model.FILE_STAGES):
            state[f"{blk}.temporal_fc.weight"] = torch.eye(dim)
            state[f"{blk}.temporal_fc.bias"] = torch.zeros(dim)
    return state


@dataclass(frozen=True)
class DepthPretext:
    """What ``copilot-bench pretrain`` asks of a shipped transformer (``TransformerAdapter.pretext()``):
    the network of its attention, per-patch depth targets, and TimeSformer's file layout
    (``benchmark.train.pretext.Pretext``)."""

    attention: str
    format: str = FORMAT
    description: str = "per-patch mean standardised depth from RGB, MSE, linear read-out dropped"

    def network(self, *, image_size: int, size: str) -> PretextNetwork:
        return BACKBONES[self.attention](image_size=image_size, size=size)

    def targets(self, depth: Tensor, patch: int) -> Tensor:
        return depth_targets(depth, patch)

    def state(self, network: PretextNetwork) -> dict[str, Tensor]:
        return timesformer_state(network)
