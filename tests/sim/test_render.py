"""One-pass RGB-D rendering equals mujoco.Renderer's two passes, bit for bit, on every tier's first scene."""
import numpy as np
import pytest

from benchmark.data.paths import load_tier_config, tier_names
from benchmark.errors import BenchmarkError
from benchmark.sim.config import SynthConfig
from benchmark.sim.motion import sample_walk
from benchmark.sim.render import RGBDRenderer, TwoPassRenderer
from benchmark.sim.rollout import Rollout, SceneSim
from benchmark.sim.scenes import random_plan
from benchmark.sim.simulate import MAX_RAY_M, StartSampler, sample_body, scene_id

SYNTH_TIERS = [t for t in tier_names() if load_tier_config(t).get("kind") == "synth"]
WALKS, STEPS, EVERY = 3, 60, 10


def test_every_synth_tier_is_covered():
    assert {"synth_tiny", "synth_small", "synth_full"} <= set(SYNTH_TIERS)


@pytest.mark.parametrize("tier", SYNTH_TIERS)
def test_one_pass_frames_equal_the_two_pass_frames(tier):
    """Walks through scene 0 of the tier, each rendered pose drawn both ways (dataset frames come from the first)."""
    config = SynthConfig.from_dict(load_tier_config(tier)["generator"])
    rng = np.random.default_rng([config.seed, 0])                 # as simulate_scene builds scene 0
    plan = random_plan(rng, scene_id(0), config.rooms, config.furniture)
    sampler = StartSampler(plan)
    with SceneSim(plan, rng, image_size=config.image_size, fov_deg=config.fov_deg) as sim:
        two_pass = TwoPassRenderer(sim.model, sim.image_size, sim.option)
        frames = 0
        for k in range(WALKS):
            walk_rng = np.random.default_rng([config.seed, 0, k + 1])
            shape, walk = sample_body(walk_rng, config), sample_walk(walk_rng, config.speed, config.turn_rate_deg)
            start, heading = sampler.sample(walk_rng, want_m=MAX_RAY_M, min_m=1.0)
            rollout = Rollout(sim, shape, walk, start, heading)
            for _ in range(STEPS):
                rollout.step()
            for step in range(0, STEPS, EVERY):
                rgb, depth = rollout.render(step)                 # leaves this step's poses in sim.data
                rgb_ref, depth_ref = two_pass.render(sim.data)
                assert rgb.dtype == rgb_ref.dtype and depth.dtype == depth_ref.dtype
                assert rgb.tobytes() == rgb_ref.tobytes(), f"{tier} walk {k} step {step}: RGB differs"
                assert float(np.abs(depth - depth_ref).max()) == 0.0, f"{tier} walk {k} step {step}: depth differs"
                assert depth.tobytes() == depth_ref.tobytes()
                frames += 1
        two_pass.close()
    assert frames == WALKS * STEPS // EVERY


def test_renderer_errors():
    config = SynthConfig.from_dict(load_tier_config("synth_tiny")["generator"])
    rng = np.random.default_rng([config.seed, 0])
    plan = random_plan(rng, scene_id(0), config.rooms, config.furniture)
    with SceneSim(plan, rng, image_size=32, fov_deg=90) as sim:
        too_big = r"image size 300 exceeds the scene's offscreen buffer \(256x256\); valid: 1..256"
        for cls in (RGBDRenderer, TwoPassRenderer):
            with pytest.raises(BenchmarkError, match=too_big):
                cls(sim.model, 300, sim.option)
        renderer = RGBDRenderer(sim.model, 32, sim.option)
        rgb, depth = renderer.render(sim.data)
        assert rgb.shape == (sim.model.ncam, 32, 32, 3) and depth.shape == (sim.model.ncam, 32, 32)
        renderer.close()
        renderer.close()                                          # a second close is a no-op
        with pytest.raises(RuntimeError, match="render called after close"):
            renderer.render(sim.data)
