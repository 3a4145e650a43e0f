"""CPU performance goal for the adapters (docs/adapters.md, "Performance").

In ONE process: this machine's fp32 matmul throughput, the copilot_4d_stv_full training
step's achieved GFLOP/s at the CPU default (3 x forward FLOPs x samples/s) and its ratio to
the matmul peak, then the levers (fused SDPA vs. manual attention, decoder stop resolution,
channels-last for time2col, batch size) as ratios measured back to back. The CPU may be
shared, so every measurement is repeated and the median is reported.

    .venv/bin/python scripts/bench_adapters.py --threads 2 --repeats 3
"""
from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tqdm import tqdm

from benchmark.profiling import Clock, format_profile, forward_flops, profile_adapter, random_batch, time_train
from benchmark.registry import build_adapter, default_config, list_adapters

IMAGE = 64


#: Wall time by default; ``--cpu-time`` switches to this process's CPU time (robust to neighbours).
CLOCK: Clock = time.perf_counter


def matmul_gflops(n: int = 2048, iters: int = 5) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.mm(a, b)
    start = CLOCK()
    for _ in range(iters):
        torch.mm(a, b)
    return 2 * n**3 * iters / (CLOCK() - start) / 1e9


def train_rate(
    name: str, *, batch: int, steps: int, views: str = "all", map: bool = True, **options: object
) -> tuple[float, float]:
    """(samples/s, achieved training GFLOP/s) of one configuration."""
    torch.manual_seed(0)
    cpu = torch.device("cpu")
    model = build_adapter(name, views=views, map=map, image_size=IMAGE, size="cpu", **options)
    flops = forward_flops(model.eval(), random_batch(model, batch_size=1, image_size=IMAGE, device=cpu))
    frames = random_batch(model, batch_size=batch, image_size=IMAGE, device=cpu)
    rate = time_train(model, frames, steps=steps, clock=CLOCK)
    return rate, 3 * flops / 1e9 * rate


@dataclass
class Measurement:
    """Medians over repeats; ``ratio`` divides by the matmul peak measured right before each run,
    so a neighbour's load that slows both cancels out."""

    samples_per_s: float
    gflops: float
    ratio: float


def measure(fn: Callable[[], tuple[float, float]], repeats: int) -> Measurement:
    runs = []
    for _ in range(repeats):
        peak = matmul_gflops(iters=2)
        rate, gflops = fn()
        runs.append((rate, gflops, gflops / peak))
    return Measurement(*(statistics.median(r[i] for r in runs) for i in range(3)))


CONFIGS: dict[str, tuple[str, dict[str, object]]] = {
    "4d_full cpu default": ("copilot_4d_stv_full", {}),
    "4d_full manual attention": ("copilot_4d_stv_full", {"attention": "manual"}),
    "4d_full heads 4 (head dim 24)": ("copilot_4d_stv_full", {"heads": 4}),
    "4d_full map_stride 1 (full-res decoder)": ("copilot_4d_stv_full", {"map_stride": 1}),
    "4d_full map_stride 2": ("copilot_4d_stv_full", {"map_stride": 2}),
    "4d_full map=False": ("copilot_4d_stv_full", {"map": False}),
    "4d_full batch 16": ("copilot_4d_stv_full", {"batch": 16}),
    "4d_full heads 1 (head dim 96)": ("copilot_4d_stv_full", {"heads": 1}),
    "4d_full dim 192 / 4 blocks / heads 4 / mlp 4 / map_stride 1": (
        "copilot_4d_stv_full", {"dim": 192, "depth": 4, "heads": 4, "mlp_ratio": 4.0, "map_stride": 1}),
    "time2col root (cpu default: channels_last)": ("time2col", {"views": "root"}),
    "time2col root NCHW": ("time2col", {"views": "root", "channels_last": False}),
}


def print_profile_table(size: str, *, batch: int, steps: int) -> None:
    """Every adapter at its default config: ``cpu`` at 64 px (trained), ``paper`` at 224 px
    (batch-1 forward only, one timed iteration; the prior has no paper size)."""
    rows = []
    for name in tqdm(list_adapters(), desc="adapters"):
        cfg = default_config(name)
        common = {"views": cfg["views"], "modality": cfg["modality"], "map": cfg["map"]}
        if size == "cpu":
            rows.append(profile_adapter(name, size="cpu", image_size=IMAGE, batch_size=batch, steps=steps, clock=CLOCK,
                                        **common))
        elif name != "prior":
            rows.append(profile_adapter(name, size="paper", image_size=224, latency_iters=1, train=False, clock=CLOCK,
                                        **common))
    print(format_profile(rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--only", nargs="*", default=None,
                        help="configuration labels to run besides the default (none given: the default only)")
    parser.add_argument("--table", choices=("cpu", "paper"), help="print the per-adapter profile table instead")
    parser.add_argument("--cpu-time", action="store_true", help="time with process CPU time (use with --threads 1)")
    args = parser.parse_args()
    unknown = sorted(set(args.only or ()) - set(CONFIGS))
    if unknown:
        parser.error(f"unknown configuration(s) {', '.join(map(repr, unknown))}; "
                     f"valid: {', '.join(map(repr, CONFIGS))}")
    torch.set_num_threads(args.threads)
    global CLOCK
    if args.cpu_time:
        CLOCK = time.process_time
    if args.table:
        print_profile_table(args.table, batch=args.batch, steps=args.steps)
        return
    results: dict[str, Measurement] = {}
    for label, (name, options) in tqdm(CONFIGS.items(), desc="configs"):
        if args.only is not None and label not in args.only and label != "4d_full cpu default":
            continue
        options = dict(options)
        batch = int(options.pop("batch", args.batch))
        results[label] = measure(
            lambda: train_rate(name, batch=batch, steps=args.steps, **options), args.repeats  # noqa: B023
        )
    peak = statistics.median(matmul_gflops() for _ in range(args.repeats))
    base = results["4d_full cpu default"]
    clock = "process CPU time" if args.cpu_time else "wall time"
    print(f"threads={args.threads} batch={args.batch} repeats={args.repeats} steps={args.steps} image={IMAGE}px "
          f"clock={clock}")
    print(f"fp32 matmul 2048^3 at the end: {peak:.1f} GFLOP/s")
    print(f"copilot_4d_stv_full cpu default: {base.samples_per_s:.1f} samples/s, {base.gflops:.1f} GFLOP/s, "
          f"{100 * base.ratio:.0f}% of the matmul peak measured next to it")
    print("| configuration | samples/s | train GFLOP/s | % of matmul peak | samples/s vs. default |")
    print("|---|---|---|---|---|")
    for label, m in results.items():
        print(f"| {label} | {m.samples_per_s:.1f} | {m.gflops:.1f} | {100 * m.ratio:.0f}% | "
              f"{m.samples_per_s / base.samples_per_s:.2f}x |")


if __name__ == "__main__":
    main()
