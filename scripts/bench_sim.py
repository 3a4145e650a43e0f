"""Generation speed: full ``simulate_scene`` vs a bare MuJoCo render loop of the same frames.

Both run in this process on the same scene after a warm-up (the first renders compile
shaders); the bare loop is the faster of two runs and leaves out building the scene and
creating its GL context, which ``simulate_scene`` pays. Images are RGB-D frames (one RGB plus one depth render each).

    .venv/bin/python scripts/bench_sim.py --tier synth_tiny --scene 0
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from tqdm import tqdm

from benchmark.data.paths import load_tier_config
from benchmark.sim.config import SynthConfig
from benchmark.sim.rollout import SceneSim, mujoco
from benchmark.sim.scenes import random_plan
from benchmark.sim.simulate import scene_id, simulate_scene


def bare_loop(config: SynthConfig, index: int, cam_pos: np.ndarray, cam_xmat: np.ndarray) -> float:
    """Seconds to render every (view, frame) pose with update_scene + render RGB + render depth."""
    rng = np.random.default_rng([config.seed, index])
    plan = random_plan(rng, scene_id(index), config.rooms, config.furniture)
    sim = SceneSim(plan, rng, image_size=config.image_size, fov_deg=config.fov_deg)
    renderer = mujoco.Renderer(sim.model, config.image_size, config.image_size)
    d = sim.data

    def render_all(poses: np.ndarray, xmats: np.ndarray) -> None:
        for pos, xmat in zip(poses, xmats):
            d.cam_xpos[:] = pos
            d.cam_xmat[:] = xmat.reshape(-1, 9)
            for v in range(len(pos)):
                renderer.update_scene(d, camera=v, scene_option=sim.option)
                renderer.render()
                renderer.enable_depth_rendering()
                renderer.render()
                renderer.disable_depth_rendering()

    render_all(cam_pos[:5], cam_xmat[:5])            # this context's first renders compile shaders
    t0 = time.perf_counter()
    render_all(tqdm(cam_pos, desc="bare", leave=False), cam_xmat)
    seconds = time.perf_counter() - t0
    renderer.close()
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tier", default="synth_tiny")
    parser.add_argument("--scene", type=int, default=0)
    parser.add_argument("--sequences", type=int, default=None, help="override sequences_per_scene")
    args = parser.parse_args()
    doc = load_tier_config(args.tier)["generator"]
    if args.sequences is not None:
        doc["sequences_per_scene"] = args.sequences
    config = SynthConfig.from_dict(doc)
    simulate_scene(SynthConfig.from_dict({**doc, "sequences_per_scene": 1}), args.scene)   # warm-up
    t0 = time.perf_counter()
    result = simulate_scene(config, args.scene)
    full = time.perf_counter() - t0
    windows = [w for s in result.sequences for w in s.windows]
    # [N * T, V, ...]: every rendered (frame, all views) pose, in generation order.
    cam_pos = np.concatenate([w.cam_pos.transpose(1, 0, 2) for w in windows])
    cam_xmat = np.concatenate([w.cam_xmat.transpose(1, 0, 2, 3) for w in windows])
    images = cam_pos.shape[0] * cam_pos.shape[1]
    bare = min(bare_loop(config, args.scene, cam_pos, cam_xmat) for _ in range(2))
    timings = ", ".join(f"{k} {v:.2f} s" for k, v in result.timings.items())
    print(f"tier {args.tier} scene {args.scene}: {len(result.sequences)} sequences, {len(windows)} windows, "
          f"{images} RGB-D images at {config.image_size}px")
    print(f"bare render loop: {images / bare:.0f} images/s ({bare:.2f} s)")
    print(f"simulate_scene:   {images / full:.0f} images/s ({full:.2f} s; {timings})")
    print(f"ratio simulate/bare time: {full / bare:.2f}x")


if __name__ == "__main__":
    main()
