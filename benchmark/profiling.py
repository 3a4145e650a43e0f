"""Cost of an adapter: parameters, forward FLOPs, batch-1 latency, training throughput.

FLOPs come from ``torch.utils.flop_counter.FlopCounterMode`` (matmuls/convs/attention,
counted as 2 per multiply-add), so "achieved GFLOP/s" of a training step is
3 x forward FLOPs per sample x samples/s (backward ~ 2x forward).
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode, sdpa_flop_count
from tqdm import tqdm

from benchmark.constants import NUM_FRAMES
from benchmark.contract import AdapterOutput, call_adapter
from benchmark.errors import BenchmarkError
from benchmark.registry import build_adapter

DEVICES: tuple[str, ...] = ("cpu", "cuda")


@dataclass
class ProfileResult:
    name: str
    size: str
    views: int
    modality: str
    map: bool
    image_size: int
    batch_size: int
    device: str
    params: int
    forward_gflops: float  # per sample
    latency_ms: float  # batch-1 forward, no grad
    train_samples_per_s: float

    @property
    def train_gflops_per_s(self) -> float:
        """Achieved training throughput: 3 x forward FLOPs per sample x samples/s."""
        return 3 * self.forward_gflops * self.train_samples_per_s


def sync(device: torch.device) -> None:
    """Wait for queued CUDA work, so a wall-clock reading covers it (no-op on CPU)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def parameter_count(model: nn.Module) -> int:
    """All parameters of ``model``, trainable or frozen (what the cost tables report)."""
    return sum(p.numel() for p in model.parameters())


def random_batch(model: nn.Module, *, batch_size: int, image_size: int, device: torch.device) -> Tensor:
    channels = 3 if model.modality == "rgb" else 1
    return torch.rand(batch_size, len(model.views), NUM_FRAMES, channels, image_size, image_size, device=device)


def surrogate_loss(out: AdapterOutput) -> Tensor:
    """A loss with the harness's cost profile (BCE heads + per-map log-softmax), for timing only."""
    loss = F.binary_cross_entropy_with_logits(out.col_logit, torch.zeros_like(out.col_logit))
    loss = loss + F.binary_cross_entropy_with_logits(out.joint_logits, torch.zeros_like(out.joint_logits))
    if out.map_logits is not None:
        loss = loss - out.map_logits.flatten(-2).log_softmax(-1).mean()
    return loss


def _cpu_sdpa_flops(query_shape: torch.Size, key_shape: torch.Size, value_shape: torch.Size, *args: object,
                    out_shape: object = None, **kwargs: object) -> int:
    return int(sdpa_flop_count(query_shape, key_shape, value_shape))


#: FlopCounterMode knows the CUDA attention kernels but not the CPU one, which would make
#: attention free on CPU and the achieved GFLOP/s look worse than it is.
_CUSTOM_FLOPS = {torch.ops.aten._scaled_dot_product_flash_attention_for_cpu: _cpu_sdpa_flops}


def forward_flops(model: nn.Module, frames: Tensor) -> int:
    """Forward FLOPs (2 per multiply-add), fused CPU attention included. The first call of a profile,
    so its output is checked against the contract before anything is timed."""
    with torch.no_grad(), FlopCounterMode(display=False, custom_mapping=_CUSTOM_FLOPS) as counter:
        call_adapter(model, frames)
    return int(counter.get_total_flops())


Clock = Callable[[], float]


def time_forward(model: nn.Module, frames: Tensor, *, iters: int, clock: Clock = time.perf_counter) -> float:
    """Mean seconds per forward (after one warm-up)."""
    device = frames.device
    with torch.no_grad():
        model(frames)
        sync(device)
        start = clock()
        for _ in range(iters):
            model(frames)
        sync(device)
    return (clock() - start) / iters


def time_train(
    model: nn.Module, frames: Tensor, *, steps: int, progress: bool = False, clock: Clock = time.perf_counter
) -> float:
    """Training samples/s of forward + backward + SGD step (after one warm-up step). On a shared
    CPU, ``clock=time.process_time`` with one thread counts only this process's own CPU time."""
    params = [p for p in model.parameters() if p.requires_grad]
    if not params:
        return float("nan")
    optim = torch.optim.SGD(params, lr=1e-4)
    model.train()

    def step(*, check: bool = False) -> None:
        optim.zero_grad(set_to_none=True)
        surrogate_loss(call_adapter(model, frames) if check else model(frames)).backward()
        optim.step()

    step(check=True)      # the warm-up checks the training batch's output, as forward_flops checks batch 1
    sync(frames.device)
    start = clock()
    for _ in tqdm(range(steps), desc="train steps", disable=not progress, leave=False):
        step()
    sync(frames.device)
    return steps * frames.shape[0] / (clock() - start)


def profile_adapter(
    name: str,
    *,
    size: str = "cpu",
    views: str | Sequence[str] = "all",
    modality: str = "rgb",
    map: bool = True,
    image_size: int = 64,
    batch_size: int = 8,
    steps: int = 3,
    latency_iters: int = 5,
    device: str = "cpu",
    train: bool = True,
    clock: Clock = time.perf_counter,
    **size_options: object,
) -> ProfileResult:
    """Profile one adapter on random input; ``train=False`` skips the training measurement."""
    if device not in DEVICES:
        raise BenchmarkError(f"unknown device {device!r}. Valid: {', '.join(DEVICES)}")
    if device == "cuda" and not torch.cuda.is_available():
        raise BenchmarkError("device 'cuda' requested but torch.cuda.is_available() is False; use device=cpu")
    dev = torch.device(device)
    model = build_adapter(
        name, views=views, modality=modality, map=map, image_size=image_size, size=size, **size_options
    ).to(dev)
    model.eval()
    one = random_batch(model, batch_size=1, image_size=image_size, device=dev)
    flops = forward_flops(model, one)
    latency = time_forward(model, one, iters=latency_iters, clock=clock)
    rate = float("nan")
    if train and getattr(model, "trainable", True):
        rate = time_train(model, random_batch(model, batch_size=batch_size, image_size=image_size, device=dev),
                          steps=steps, progress=True, clock=clock)
    return ProfileResult(
        name=name, size=size, views=len(model.views), modality=model.modality, map=bool(model.predicts_map),
        image_size=image_size, batch_size=batch_size, device=device,
        params=parameter_count(model), forward_gflops=flops / 1e9,
        latency_ms=latency * 1e3, train_samples_per_s=rate,
    )


PROFILE_HEADER = ("| adapter | size | views | px | params | fwd GFLOP/sample | batch-1 latency ms "
                  "| train samples/s | train GFLOP/s |")


def format_profile(results: Sequence[ProfileResult]) -> str:
    """A markdown table (also readable in a terminal)."""
    lines = [PROFILE_HEADER, "|---" * 9 + "|"]
    for r in results:
        trained = r.train_samples_per_s == r.train_samples_per_s  # NaN when not measured
        rate = f"{r.train_samples_per_s:.1f} | {r.train_gflops_per_s:.1f}" if trained else "- | -"
        lines.append(
            f"| {r.name} | {r.size} | {r.views} | {r.image_size} | {r.params:,} | {r.forward_gflops:.3f} | "
            f"{r.latency_ms:.1f} | {rate} |"
        )
    return "\n".join(lines)
