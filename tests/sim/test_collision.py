"""Hand-placed scenes: what the body hits decides the label."""
import dataclasses

import numpy as np
import pytest

from benchmark.constants import JOINTS, MAX_STEPS
from benchmark.errors import BenchmarkError
from benchmark.sim.body import BodyShape
from benchmark.sim.config import SynthConfig
from benchmark.sim.motion import straight_walk
from benchmark.sim.record import FurnitureItem
from benchmark.sim.rollout import Rollout, SceneSim
from benchmark.sim.scenes import hand_placed_plan
from benchmark.sim.simulate import StartSampler, Steering, run_sequence

CONFIG = SynthConfig(name="t", seed=0, num_scenes=1, sequences_per_scene=1, image_size=32)
BODY = BodyShape(height=1.8, girth=1.0)
WALK = dataclasses.replace(straight_walk(1.2), arm_amp=0.0)     # arms still, so legs or torso lead
GREY = np.array([0.6, 0.6, 0.6, 1.0])


def _box(kind, center, half):
    return FurnitureItem(kind=kind, center=np.array(center, float), half_size=np.array(half, float), yaw=0.0, rgba=GREY)


def _run(items, room=(-1.0, -3.0, 12.0, 3.0), walk=WALK, walls=False):
    plan = hand_placed_plan("hand", room, items, walls=walls)
    with SceneSim(plan, np.random.default_rng(0), image_size=CONFIG.image_size, fov_deg=CONFIG.fov_deg) as sim:
        return run_sequence(sim, CONFIG, "hand_seq_000", BODY, walk, np.array([0.0, 0.0]), 0.0)


def _labels(seq):
    return {JOINTS[j] for j in np.flatnonzero(seq.collision_joints)}


def test_wall_ahead_gives_one_positive_window_on_legs_or_torso():
    seq = _run([_box("wall", (3.0, 0.0, 1.3), (0.05, 2.0, 1.3))])
    assert seq.collision_step is not None and 45 <= seq.collision_step <= 75
    assert [w.col for w in seq.windows] == [1] or [w.col for w in seq.windows] == [0, 1]
    assert _labels(seq) & {"torso", "left_leg", "right_leg", "left_foot", "right_foot"}
    positive = next(w for w in seq.windows if w.col)
    assert positive.joint.tolist() == seq.collision_joints.tolist()
    assert positive.rgb.shape == (6, 5, 32, 32, 3) and positive.depth.shape == (6, 5, 32, 32)
    # The heatmap support lies on the wall: rendered depth there matches the wall's distance.
    assert len(positive.map_pixels) > 0
    v, f, y, x = positive.map_pixels[0]
    dist = 2.95 - positive.cam_pos[v, f, 0]
    forward = -positive.cam_xmat[v, f, :, 2]
    assert abs(positive.depth[v, f, y, x] * forward[0] - dist) < 0.5 * abs(positive.depth[v, f, y, x]) + 0.1


def test_beam_just_below_head_height_hits_only_the_head():
    bottom = BODY.height - 0.1
    seq = _run([_box("beam", (2.5, 0.0, bottom + 0.1), (0.1, 2.0, 0.1))])
    assert seq.collision_step is not None and _labels(seq) == {"head"}


def test_empty_floor_never_collides_though_the_feet_touch_it():
    plan = hand_placed_plan("empty", (-10, -10, 10, 10), [], walls=False)
    with SceneSim(plan, np.random.default_rng(0), image_size=32, fov_deg=90) as sim:
        rollout = Rollout(sim, BODY, dataclasses.replace(WALK, speed=0.6), np.zeros(2), 0.0)
        floor_contacts = 0
        for _ in range(MAX_STEPS):
            assert not rollout.step().collided
            floor_contacts += sim.data.ncon
    assert floor_contacts > 0


def test_contacts_below_the_floor_margin_do_not_count():
    seq = _run([_box("box", (2.0, 0.0, 0.03), (0.3, 1.0, 0.03))])        # a 6 cm step in the way
    assert seq.collision_step is None and seq.num_steps == MAX_STEPS
    assert [w.col for w in seq.windows] == [0] * 9 and seq.windows[-1].start_step == 240


def test_heading_can_be_changed_mid_walk():
    plan = hand_placed_plan("turn", (-10, -10, 10, 10), [], walls=False)
    with SceneSim(plan, np.random.default_rng(0), image_size=32, fov_deg=90) as sim:
        rollout = Rollout(sim, BODY, WALK, np.zeros(2), 0.0)
        rollout.step()
        rollout.step(heading_delta_rad=np.pi / 2)
        for _ in range(10):
            rollout.step()
        rgb, depth = rollout.render(5)
    moved = rollout.pelvis[-1] - rollout.pelvis[1]
    assert moved[1] > 0.3 and abs(moved[0]) < 0.05 and rgb.shape == (6, 32, 32, 3) and depth.shape == (6, 32, 32)


def test_scene_without_free_floor_is_a_user_error():
    plan = hand_placed_plan("full", (0, 0, 3, 3), [_box("box", (1.5, 1.5, 0.5), (1.5, 1.5, 0.5))])
    with pytest.raises(BenchmarkError, match="'full' has no free floor"):
        StartSampler(plan).sample(np.random.default_rng(0), want_m=2.0, min_m=1.0)


def test_steering_walks_around_a_wall_that_stops_a_straight_walk():
    wall = _box("wall", (3.0, 0.0, 1.3), (0.05, 1.0, 1.3))
    plan = hand_placed_plan("steer", (-4, -6, 8, 6), [wall], walls=False)
    with SceneSim(plan, np.random.default_rng(0), image_size=32, fov_deg=90) as sim:
        steered = run_sequence(sim, CONFIG, "s", BODY, WALK, np.zeros(2), 0.0, steer=Steering(StartSampler(plan)))
    assert steered.collision_step is None or steered.collision_step > 150
    assert np.abs(steered.trans[:, 1]).max() > 1.0           # it went around, not through


def test_wall_grazed_side_on_with_elbows_out_hits_the_elbow():
    walk = dataclasses.replace(WALK, arm_amp=0.3, arm_out=0.4)
    plan = hand_placed_plan("graze", (-1.0, -3.0, 12.0, 3.0), [_box("wall", (5.0, 1.0, 1.3), (6.0, 0.05, 1.3))],
                            walls=False)
    with SceneSim(plan, np.random.default_rng(0), image_size=CONFIG.image_size, fov_deg=CONFIG.fov_deg) as sim:
        seq = run_sequence(sim, CONFIG, "graze_seq_000", BODY, walk, np.array([0.0, 0.0]), 0.12, render=False)
    assert seq.collision_step is not None and "left_elbow" in _labels(seq)
    assert not seq.windows    # render=False keeps the labels only


def test_crate_at_shin_height_hits_a_foot():
    seq = _run([_box("crate", (2.0, 0.0, 0.11), (0.2, 1.0, 0.11))])
    assert seq.collision_step is not None
    assert (_labels(seq) & {"left_foot", "right_foot"}
            and _labels(seq) <= {"left_foot", "right_foot", "left_leg", "right_leg"})
