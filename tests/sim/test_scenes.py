import numpy as np

from benchmark.sim.record import FurnitureItem
from benchmark.sim.rollout import SceneSim
from benchmark.sim.scenes import CATALOGUE, hand_placed_plan, pieces_of, random_plan
from benchmark.sim.simulate import StartSampler


def test_catalogue_spans_heights():
    assert len(CATALOGUE) >= 12
    assert {k.category for k in CATALOGUE.values()} == {"low", "mid", "tall", "overhead", "slender"}


def test_random_plans_have_rooms_furniture_and_free_floor():
    for i in range(4):
        plan = random_plan(np.random.default_rng([0, i]), f"scene_{i:04d}", (1, 4), (15, 40))
        assert 1 <= len(plan.rooms) <= 4
        assert 15 <= pieces_of(plan) <= 40
        assert 0.4 < plan.floor_mask.mean() < 0.95
        assert any(it.kind == "wall" for it in plan.items)
        heights = [it.center[2] + it.half_size[2] for it in plan.items if it.kind != "wall"]
        assert min(heights) < 0.6 and max(heights) > 1.7


def test_scene_compiles_with_textures_and_hidden_body():
    plan = random_plan(np.random.default_rng(1), "scene_0001", (2, 2), (15, 15))
    with SceneSim(plan, np.random.default_rng(1), image_size=32, fov_deg=90) as sim:
        assert sim.model.ntex >= len(plan.items) and sim.option.geomgroup[3] == 0
        assert (sim.model.geom_group[sim.part_geoms] == 3).all()


def test_floor_map_blocks_slender_items_but_not_overhead_ones():
    pole = FurnitureItem(kind="pole", center=np.array([1.03, 1.03, 1.3]), half_size=np.array([0.03, 0.03, 1.3]),
                         yaw=0.0, rgba=np.ones(4))
    beam = FurnitureItem(kind="beam", center=np.array([1.5, 2.5, 1.8]), half_size=np.array([1.5, 0.1, 0.1]),
                         yaw=0.0, rgba=np.ones(4))
    plan = hand_placed_plan("p", (0, 0, 3, 3), [pole, beam], walls=False)
    assert not plan.floor_mask[10, 10] and plan.floor_mask[25, 15]


def test_free_length_along_a_corridor():
    wall = FurnitureItem(kind="wall", center=np.array([4.0, 0.0, 1.3]), half_size=np.array([0.05, 3.0, 1.3]),
                         yaw=0.0, rgba=np.ones(4))
    sampler = StartSampler(hand_placed_plan("c", (-2, -3, 6, 3), [wall], walls=False))
    length = sampler.free_length(np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([0.0, np.pi]))
    assert 3.4 <= length[0] <= 3.7          # the wall at 3.95 m, less the 0.35 m start clearance
    assert 1.4 <= length[1] <= 1.7          # the room's edge at -2 m
