"""What an adapter returns, and the check the harness runs on it (docs/spec.md §5).

The harness owns losses, activations and metrics, so an adapter returns raw logits only;
``validate_output`` turns a wrong shape or a NaN into a one-line error naming the adapter
instead of a broadcast bug deep inside a loss.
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
    if not bool(torch.isfinite(value).all()):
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
