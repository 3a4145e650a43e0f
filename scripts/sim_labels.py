"""Physics-only label statistics of a tier: positive rate and per-joint share of positives.

    .venv/bin/python scripts/sim_labels.py [--tier synth_small] [--scenes N] [--workers 2]

The same rollouts and labels as ``copilot-bench generate`` (``simulate_scene(render=False)``)
without any rendering, so a whole tier takes about a minute: the loop for tuning the
simulator's label balance before spending ten minutes on a generation.
"""
from __future__ import annotations

import argparse
import time
from multiprocessing import Pool

import numpy as np
from tqdm import tqdm

from benchmark.constants import JOINTS, NUM_JOINTS
from benchmark.data.paths import load_tier_config
from benchmark.sim.config import SynthConfig
from benchmark.sim.label import windows


def scene_counts(args: tuple[SynthConfig, int]) -> np.ndarray:
    """[windows, positives, per-joint positives...] of one scene."""
    from benchmark.sim.simulate import simulate_scene

    config, index = args
    out = np.zeros(2 + NUM_JOINTS, np.int64)
    for seq in simulate_scene(config, index, render=False).sequences:
        labels = [col for _, col in windows(seq.num_steps, seq.collision_step)]
        out[0] += len(labels)
        out[1] += sum(labels)
        out[2:] += sum(labels) * seq.collision_joints.astype(np.int64)
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--tier", default="synth_small")
    p.add_argument("--scenes", type=int, default=None, help="a prefix of the tier's scenes (default: all)")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    config = SynthConfig.from_dict(load_tier_config(args.tier)["generator"])
    n = config.num_scenes if args.scenes is None else min(args.scenes, config.num_scenes)
    t0 = time.perf_counter()
    with Pool(args.workers) as pool:
        parts = list(tqdm(pool.imap_unordered(scene_counts, [(config, i) for i in range(n)]), total=n,
                          desc=f"{args.tier} labels", unit="scene"))
    total = np.sum(parts, axis=0)
    nwin, npos = int(total[0]), int(total[1])
    print(f"{args.tier}, {n} scenes, {time.perf_counter() - t0:.1f} s: {nwin} windows, "
          f"{npos} positive ({100 * npos / max(nwin, 1):.1f} %)")
    print("positives per joint: " + ", ".join(
        f"{j} {c} ({100 * c / max(npos, 1):.1f} %)" for j, c in zip(JOINTS, total[2:].tolist())))


if __name__ == "__main__":
    main()
