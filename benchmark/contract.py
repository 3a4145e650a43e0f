"""What an adapter returns, and the check the harness runs on it (docs/spec.md §5).

The harness owns losses, activations and metrics, so an adapter returns raw logits only;
``validate_output`` turns a wrong shape or a NaN into a one-line error naming the adapter
instead of a broadcast bug deep inside a loss. ``ATTENTION_HOOK`` is the one optional method
the harness calls besides ``forward``: what attention rollout needs, so a plug-in can offer it.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from benchmark.constants import NUM_JOINTS
from benchmark.errors import BenchmarkError


@dataclass(frozen=True, kw_only=True)
class PretrainedFile:
    """The public checkpoint an adapter starts from under a fine-tuning protocol when ``model.init``
    is unset (``INIT_FILE``): its file name in ``paths.pretrained``, where to get it, what it is."""

    name: str
    url: str
    what: str


@dataclass
class AdapterOutput:
    """Logits for one batch: ``col_logit [B]``, ``joint_logits [B, 10]``, ``map_logits [B, V, T, H, W]`` or None."""

    col_logit: Tensor
    joint_logits: Tensor
    map_logits: Tensor | None = None


def _check_tensor(value: object, *, adapter_name: str, field: str, shape: tuple[int, ...]) -> None:
    where = f"adapter {adapter_name!r}: {field}"
    if not isinstance(value, Tensor):
        raise BenchmarkError(f"{where} must be a torch.Tensor, got {type(value).__name__}")
    if tuple(value.shape) != shape:
        raise BenchmarkError(f"{where} has shape {list(value.shape)}, expected {list(shape)}")
    if not value.is_floating_point():
        raise BenchmarkError(f"{where} has dtype {value.dtype}, expected a floating dtype")
    # A finite sum means every value is finite (NaN and inf propagate into it), and costs no
    # [B, ...] mask: only a non-finite sum (a NaN, or large finite values overflowing) needs the mask.
    if not (bool(torch.isfinite(value.sum())) or bool(torch.isfinite(value).all())):
        raise BenchmarkError(f"{where} contains non-finite values (NaN or inf)")


def validate_output(
    out: object,
    *,
    adapter_name: str,
    batch_size: int,
    num_views: int,
    num_frames: int,
    image_size: int,
    expects_map: bool,
) -> None:
    """Raise BenchmarkError naming the adapter and the first thing that breaks the contract."""
    if not isinstance(out, AdapterOutput):
        raise BenchmarkError(
            f"adapter {adapter_name!r}: forward must return AdapterOutput, got {type(out).__name__}"
        )
    _check_tensor(out.col_logit, adapter_name=adapter_name, field="col_logit", shape=(batch_size,))
    _check_tensor(
        out.joint_logits, adapter_name=adapter_name, field="joint_logits", shape=(batch_size, NUM_JOINTS)
    )
    if not expects_map:
        if out.map_logits is not None:
            raise BenchmarkError(
                f"adapter {adapter_name!r}: map_logits must be None when the adapter does not predict maps"
            )
        return
    if out.map_logits is None:
        raise BenchmarkError(f"adapter {adapter_name!r}: map_logits is None but the adapter predicts maps")
    _check_tensor(
        out.map_logits,
        adapter_name=adapter_name,
        field="map_logits",
        shape=(batch_size, num_views, num_frames, image_size, image_size),
    )


def adapter_label(adapter: object) -> str:
    """The name errors use for an adapter: its registered ``NAME`` or its class name."""
    return str(getattr(adapter, "NAME", "") or type(adapter).__name__)


def call_adapter(adapter: torch.nn.Module, frames: Tensor) -> AdapterOutput:
    """Run ``adapter`` on ``frames [B, V, T, C, H, W]`` and check its output against that input.

    Every path that calls an adapter (training, evaluation, ``avoid``, ``predict``) goes through
    here, so a wrong shape or a NaN is a one-line error naming the adapter, never a silently
    wrong probability."""
    out = adapter(frames)
    b, v, t = frames.shape[:3]
    validate_output(out, adapter_name=adapter_label(adapter), batch_size=b, num_views=v, num_frames=t,
                    image_size=frames.shape[-1], expects_map=bool(getattr(adapter, "predicts_map", False)))
    return out


# The activations the harness owns (adapters return logits): losses, evaluation, `avoid` and
# `predict` all turn map logits into probabilities here.
def map_log_probs(map_logits: torch.Tensor) -> torch.Tensor:
    """Log-softmax over each map's pixels: ``[B, V, T, H, W] -> [B, V, T, H*W]``."""
    return F.log_softmax(map_logits.flatten(-2).float(), dim=-1)


def map_probs(map_logits: torch.Tensor) -> torch.Tensor:
    """Softmax over each map's pixels, shape kept: ``[..., H, W] -> [..., H, W]`` (each map sums to 1).

    The per-pixel probabilities evaluation scores, ``avoid`` steers by and ``predict`` draws."""
    return F.softmax(map_logits.flatten(-2).float(), dim=-1).reshape(map_logits.shape)


#: The optional adapter method attention rollout calls: ``attention_stages(frames) -> list[AttentionStage]``.
ATTENTION_HOOK = "attention_stages"


@dataclass(frozen=True, kw_only=True)
class AttentionStage:
    """One residual attention step of a forward pass, in the terms rollout needs (docs/adapters.md).

    ``tokens`` is the token grid ``(B, V, T, N)``: N patches per frame, a square grid in row-major
    order. Per attention pattern of the step (patterns are summed, eq. 5-6), ``weights`` holds the
    head-averaged softmax ``[G, L, L]`` over G sequences of L tokens and ``index`` ``[G, L]`` the flat
    position in ``tokens`` of each sequence's tokens; each pattern's sequences partition the tokens.
    """

    tokens: tuple[int, int, int, int]
    weights: tuple[Tensor, ...]
    index: tuple[Tensor, ...]


def _stage_problem(stage: object, tokens: tuple[int, ...]) -> str | None:
    """What makes ``stage`` unusable for rollout over ``tokens`` (the first stage's grid), or None."""
    if not isinstance(stage, AttentionStage):
        return f"must be an AttentionStage, got {type(stage).__name__}"
    if len(stage.tokens) != 4:
        return f"has tokens {list(stage.tokens)}, expected the four sizes (B, V, T, N)"
    if tuple(stage.tokens) != tokens:
        return f"has tokens {list(stage.tokens)}, but the first stage has {list(tokens)}"
    if not stage.weights or len(stage.weights) != len(stage.index):
        return f"needs one index per weights tensor and at least one, got {len(stage.weights)} and {len(stage.index)}"
    total = tokens[0] * tokens[1] * tokens[2] * tokens[3]
    for weights, index in zip(stage.weights, stage.index):
        g, length = index.shape if index.dim() == 2 else (0, 0)
        if tuple(weights.shape) != (g, length, length) or g * length != total:
            return (f"weights {list(weights.shape)} and index {list(index.shape)} do not form [G, L, L] and [G, L] "
                    f"sequences covering the {total} tokens")
    return None


def attention_stages(adapter: torch.nn.Module, frames: Tensor) -> list[AttentionStage]:
    """The adapter's attention stages on ``frames``, in execution order, checked for rollout; an adapter
    without ``ATTENTION_HOOK`` (a CNN, a plug-in that does not offer it) is a one-line error."""
    name = adapter_label(adapter)
    hook = getattr(adapter, ATTENTION_HOOK, None)
    if not callable(hook):
        raise BenchmarkError(f"adapter {name!r} has no {ATTENTION_HOOK}(frames) method, which attention "
                             "rollout needs (docs/adapters.md)")
    with torch.no_grad():
        stages = list(hook(frames))
    if not stages:
        raise BenchmarkError(f"adapter {name!r}: {ATTENTION_HOOK} returned no attention stage")
    tokens = tuple(getattr(stages[0], "tokens", ()))
    for i, stage in enumerate(stages):
        problem = _stage_problem(stage, tokens)
        if problem:
            raise BenchmarkError(f"adapter {name!r}: {ATTENTION_HOOK} stage {i} {problem}")
    return stages
