"""Measure generation images/s per core at 1 and 2 workers, and WindowDataset samples/s.

    .venv/bin/python scripts/bench_data.py [--tier synth_tiny] [--scenes 4] [--out /tmp/bench_data]

Images are rendered model-input frames: windows x 6 views x 5 frames (RGB and depth come from
one render). The loader figure is items/s through ``WindowDataset.__getitem__`` on one thread.
"""
from __future__ import annotations

import argparse
import dataclasses
import shutil
import time
from pathlib import Path

import torch

from benchmark.constants import NUM_FRAMES, VIEWS
from benchmark.data.format import open_dataset
from benchmark.data.generate import generate_dataset
from benchmark.data.loader import WindowDataset
from benchmark.data.paths import load_tier_config
from benchmark.data.splits import read_split, write_split
from benchmark.sim.config import SynthConfig


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--tier", default="synth_tiny")
    p.add_argument("--scenes", type=int, default=4, help="scenes per run (a prefix of the tier)")
    p.add_argument("--out", type=Path, default=Path("/tmp/bench_data"))
    p.add_argument("--loader-passes", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    base = SynthConfig.from_dict(load_tier_config(args.tier)["generator"])
    config = dataclasses.replace(base, num_scenes=min(args.scenes, base.num_scenes))
    rates = {}
    for workers in (1, 2):
        out = args.out / f"w{workers}"
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.perf_counter()
        generate_dataset(config, out, workers=workers, progress=False)
        dt = time.perf_counter() - t0
        n = open_dataset(out).meta["counts"]["windows"] * len(VIEWS) * NUM_FRAMES
        rates[workers] = n / dt
        print(f"generate {config.name} x{config.num_scenes} scenes, {workers} worker(s): {n} images in {dt:.1f} s "
              f"= {n / dt:.1f} images/s = {n / dt / workers:.1f} images/s per core")
    print(f"speed-up at 2 workers: {rates[2] / rates[1]:.2f}x")
    ds = open_dataset(args.out / "w1")
    split = read_split(write_split(ds, folder=args.out))
    for modality, views in (("rgb", "all"), ("depth", "all"), ("rgb", "root")):
        items = WindowDataset(ds, split, "train", views=views, modality=modality)
        if len(items) == 0:
            items = WindowDataset(ds, split, "test_unseen_scenes", views=views, modality=modality)
        t0 = time.perf_counter()
        count = 0
        for _ in range(args.loader_passes):
            for i in range(len(items)):
                items[i]
                count += 1
        dt = time.perf_counter() - t0
        print(f"loader {modality}/{views} ({ds.image_size[0]} px, sigma 2): {count / dt:.0f} samples/s "
              f"({count} items, 1 thread)")


if __name__ == "__main__":
    main()
