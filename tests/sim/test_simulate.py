import numpy as np

from benchmark.constants import INPUT_FRAMES, VIEWS
from benchmark.sim.config import SynthConfig
from benchmark.sim.simulate import simulate_scene

CONFIG = SynthConfig(name="t", seed=5, num_scenes=1, sequences_per_scene=2, image_size=32, furniture=(15, 20))


def test_simulate_scene_is_deterministic_and_typed():
    a, b = simulate_scene(CONFIG, 3), simulate_scene(CONFIG, 3)
    assert a.plan.scene_id == "scene_0003" and a.sequences
    assert {"physics", "render", "total"} <= set(a.timings)
    for sa, sb in zip(a.sequences, b.sequences, strict=True):
        assert sa.sequence_id.startswith("scene_0003_seq_") and 30 <= sa.num_steps <= 300
        assert sa.joints.shape == (sa.num_steps, 22, 3) and sa.trans.shape == (sa.num_steps, 3)
        assert np.array_equal(sa.joints, sb.joints) and np.array_equal(sa.contact_points, sb.contact_points)
        for wa, wb in zip(sa.windows, sb.windows, strict=True):
            assert wa.rgb.shape == (len(VIEWS), len(INPUT_FRAMES), 32, 32, 3) and wa.rgb.dtype == np.uint8
            assert wa.depth.dtype == np.float32 and wa.map_pixels.shape[1] == 4
            assert np.array_equal(wa.rgb, wb.rgb) and np.array_equal(wa.depth, wb.depth)
            assert np.array_equal(wa.map_pixels, wb.map_pixels)
            assert (wa.col == 1) == bool(wa.joint.any())
    # Limb cameras see something else than the pelvis camera.
    w = a.sequences[0].windows[0]
    assert not np.array_equal(w.rgb[VIEWS.index("left_knee")], w.rgb[VIEWS.index("pelvis")])
