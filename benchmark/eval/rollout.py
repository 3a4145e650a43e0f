"""Attention rollout (Abnar & Zuidema 2020) for the attention-based adapters (Fig. 5a).

The adapters call fused ``scaled_dot_product_attention``, which never materialises the
weights, so forward pre-hooks capture each ``baselines.common.Attention`` input and the
weights are recomputed here from the module's own q/k projection, one matrix per einops
pattern (see ``baselines.common``: a pattern says which token axes form one sequence).

Per attention stage (one residual step), the token-mixing matrix is
``(sum_p mean_heads(A_p) + I) / (P + 1)``: patterns are summed in the block (eq. 5-6), and
the identity is the residual, weighted like one pattern so every row stays a distribution.
Stages multiply in execution order. Only the row vector of the token of interest is
propagated (from the last stage back to the input), so no ``N x N`` product is ever formed:
a paper-size six-view model has N = 5880 tokens.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import Tensor, nn

from baselines.common import TOKENS, Attention
from benchmark.errors import BenchmarkError


@dataclass(frozen=True, kw_only=True)
class StageAttention:
    """Head-averaged weights of one attention stage: per pattern ``[G, L, L]`` (G sequences of length L)."""

    patterns: tuple[str, ...]
    weights: tuple[Tensor, ...]
    shape: tuple[int, int, int, int]  # tokens (b, v, t, n)


def attention_weights(module: Attention, x: Tensor, pattern: str) -> Tensor:
    """The softmax weights ``[G, heads, L, L]`` that ``module`` applies for ``pattern`` to input ``x [B, V, T, N, D]``."""
    q, k, _ = rearrange(module.qkv(x), "b v t n (three h d) -> three b v t n h d", three=3, h=module.heads)
    q, k = (rearrange(y, f"{TOKENS} -> {pattern}") for y in (q, k))
    return ((q @ k.transpose(-2, -1)) * q.shape[-1] ** -0.5).softmax(dim=-1)


def attention_modules(adapter: nn.Module) -> list[Attention]:
    """The adapter's ``baselines.common.Attention`` blocks, the ones rollout can hook (empty: a CNN)."""
    return [m for m in adapter.modules() if isinstance(m, Attention)]


def capture_attention(adapter: nn.Module, frames: Tensor) -> list[StageAttention]:
    """Run ``adapter`` on ``frames`` and return every attention stage's weights, in execution order."""
    modules = attention_modules(adapter)
    if not modules:
        raise BenchmarkError(
            f"adapter {type(adapter).__name__!r} has no attention blocks (baselines.common.Attention) to roll out"
        )
    stages: list[StageAttention] = []

    def hook(module: Attention, args: tuple[Tensor, ...]) -> None:
        x = args[0]
        stages.append(StageAttention(
            patterns=tuple(module.patterns),
            weights=tuple(attention_weights(module, x, p).mean(dim=1) for p in module.patterns),
            shape=tuple(x.shape[:4]),  # type: ignore[arg-type]
        ))

    handles = [m.register_forward_pre_hook(hook) for m in modules]
    try:
        with torch.no_grad():
            adapter(frames)
    finally:
        for handle in handles:
            handle.remove()
    return stages


def _pull_back(relevance: Tensor, stage: StageAttention) -> Tensor:
    """``relevance [B, V, T, N] @ mixing matrix of the stage`` without forming the matrix."""
    b, v, t, n = stage.shape
    out = relevance.clone()
    for pattern, weights in zip(stage.patterns, stage.weights):
        grouped = rearrange(relevance[..., None, None], f"{TOKENS} -> {pattern}")[:, 0, :, 0]  # [G, L]
        mixed = torch.einsum("gl,glm->gm", grouped, weights)
        out = out + rearrange(mixed[:, None, :, None], f"{pattern} -> {TOKENS}", b=b, v=v, t=t, n=n)[..., 0, 0]
    return out / (len(stage.patterns) + 1)


def rollout(stages: list[StageAttention], query: Tensor | None = None) -> Tensor:
    """Relevance of every input token ``[B, V, T, N]`` for ``query`` (default: the mean over all tokens,
    which is what the adapters pool for prediction). Each row sums to the query's sum."""
    if not stages:
        raise BenchmarkError("attention rollout needs at least one attention stage")
    shape = stages[0].shape
    relevance = torch.full(shape, 1.0 / (shape[1] * shape[2] * shape[3])) if query is None else query.float()
    if tuple(relevance.shape) != shape:
        raise BenchmarkError(f"rollout query has shape {list(relevance.shape)}, expected tokens {list(shape)}")
    for stage in reversed(stages):
        relevance = _pull_back(relevance, stage)
    return relevance


def rollout_maps(adapter: nn.Module, frames: Tensor) -> Tensor:
    """Attention rollout of the pooled output as image-sized maps ``[B, V, T, H, W]``, each summing to 1
    (all-zero maps stay zero): patch relevance, bilinearly up-sampled over the patch grid."""
    relevance = rollout(capture_attention(adapter, frames))
    b, v, t, n = relevance.shape
    grid = int(round(n**0.5))
    if grid * grid != n:
        raise BenchmarkError(f"rollout: {n} patches per frame do not form a square grid")
    size = frames.shape[-1]
    maps = F.interpolate(relevance.reshape(b * v * t, 1, grid, grid), size=(size, size), mode="bilinear",
                         align_corners=False).reshape(b, v, t, size, size).clamp_min(0)
    total = maps.flatten(-2).sum(-1)[..., None, None]
    return torch.where(total > 0, maps / total.clamp_min(1e-12), maps)
