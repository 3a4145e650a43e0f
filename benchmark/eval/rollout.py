"""Attention rollout (Abnar & Zuidema 2020) for adapters that offer the contract's attention hook (Fig. 5a).

The adapter reports each attention stage's head-averaged weights through
``benchmark.contract.ATTENTION_HOOK`` (the shipped transformers recompute them from their
own q/k projections, since the fused kernel never materialises them); an adapter without
the hook cannot be rolled out, and says so in one line.

Per attention stage (one residual step), the token-mixing matrix is
``(sum_p mean_heads(A_p) + I) / (P + 1)``: patterns are summed in the block (eq. 5-6), and
the identity is the residual, weighted like one pattern so every row stays a distribution.
Stages multiply in execution order. Only the row vector of the token of interest is
propagated (from the last stage back to the input), so no ``N x N`` product is ever formed:
a paper-size six-view model has N = 5880 tokens.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from benchmark.contract import AttentionStage, attention_stages
from benchmark.errors import BenchmarkError


def _pull_back(relevance: Tensor, stage: AttentionStage) -> Tensor:
    """``relevance [B, V, T, N] @ mixing matrix of the stage`` without forming the matrix."""
    flat = relevance.flatten()
    out = flat.clone()
    for weights, index in zip(stage.weights, stage.index):
        mixed = torch.einsum("gl,glm->gm", flat[index], weights)
        scattered = torch.empty_like(flat)
        scattered[index.flatten()] = mixed.flatten()  # each pattern's sequences partition the tokens
        out = out + scattered
    return (out / (len(stage.weights) + 1)).reshape(relevance.shape)


def rollout(stages: list[AttentionStage], query: Tensor | None = None) -> Tensor:
    """Relevance of every input token ``[B, V, T, N]`` for ``query`` (default: the mean over all tokens,
    which is what the adapters pool for prediction). Each row sums to the query's sum."""
    if not stages:
        raise BenchmarkError("attention rollout needs at least one attention stage")
    shape = tuple(stages[0].tokens)
    relevance = torch.full(shape, 1.0 / (shape[1] * shape[2] * shape[3])) if query is None else query.float()
    if tuple(relevance.shape) != shape:
        raise BenchmarkError(f"rollout query has shape {list(relevance.shape)}, expected tokens {list(shape)}")
    for stage in reversed(stages):
        relevance = _pull_back(relevance, stage)
    return relevance


def rollout_maps(adapter: nn.Module, frames: Tensor) -> Tensor:
    """Attention rollout of the pooled output as image-sized maps ``[B, V, T, H, W]``, each summing to 1
    (all-zero maps stay zero): patch relevance, bilinearly up-sampled over the patch grid."""
    relevance = rollout(attention_stages(adapter, frames))
    b, v, t, n = relevance.shape
    grid = int(round(n**0.5))
    if grid * grid != n:
        raise BenchmarkError(f"rollout: {n} patches per frame do not form a square grid")
    size = frames.shape[-1]
    maps = F.interpolate(relevance.reshape(b * v * t, 1, grid, grid), size=(size, size), mode="bilinear",
                         align_corners=False).reshape(b, v, t, size, size).clamp_min(0)
    total = maps.flatten(-2).sum(-1)[..., None, None]
    return torch.where(total > 0, maps / total.clamp_min(1e-12), maps)
