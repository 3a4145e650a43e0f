import numpy as np

from benchmark.sim.cameras import look_xmat, project_points, visible_pixels
from benchmark.sim.record import FurnitureItem
from benchmark.sim.rollout import SceneSim
from benchmark.sim.scenes import hand_placed_plan

EYE = np.array([0.0, 0.0, 1.0])
FORWARD_X = look_xmat(0.0, 0.0)           # looking along +x, up is +z


def test_projection_centre_right_up_behind():
    pts = np.array([[2.0, 0.0, 1.0], [2.0, -1.0, 1.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 1.0]])
    px, depth = project_points(pts, EYE, FORWARD_X, fov_deg=90, size=64)
    assert px[0].tolist() == [32, 32] and np.allclose(depth[:3], 2.0)
    assert px[1, 1] > 32 and px[1, 0] == 32      # -y is to the right when looking along +x
    assert px[2, 0] < 32 and px[2, 1] == 32      # +z is up (row 0 is the top)
    assert px[1, 1] == 48 and depth[3] < 0       # tan = 0.5 is half way to the edge at 90 degrees fov


def test_visible_pixels_occlusion_and_bounds():
    depth_image = np.full((64, 64), 5.0, np.float32)
    depth_image[:, :32] = 1.0                     # a near surface on the left half
    pts = np.array([[3.0, 0.5, 1.0],               # left half, behind the near surface
                    [3.0, -0.5, 1.0],              # right half, in front of the far one
                    [0.5, 0.0, 3.0]])              # outside the field of view
    vis = visible_pixels(pts, EYE, FORWARD_X, depth_image, fov_deg=90, tolerance=0.1)
    px, _ = project_points(pts[1:2], EYE, FORWARD_X, fov_deg=90, size=64)
    assert vis.tolist() == px.tolist()


def test_projection_matches_the_renderer():
    """A red box straight ahead renders where project_points says, at the depth it says."""
    box = FurnitureItem(kind="box", center=np.array([3.0, 0.6, 1.0]), half_size=np.array([0.1, 0.1, 0.1]),
                        yaw=0.0, rgba=np.array([1.0, 0.0, 0.0, 1.0]))
    plan = hand_placed_plan("cam", (-1, -3, 6, 3), [box])
    with SceneSim(plan, np.random.default_rng(0), image_size=64, fov_deg=90) as sim:
        pos = np.repeat(EYE[None], 6, axis=0)
        rgb, depth = sim.render(pos, np.repeat(FORWARD_X[None], 6, axis=0))
    px, d = project_points(np.array([[2.9, 0.6, 1.0]]), EYE, FORWARD_X, fov_deg=90, size=64)
    y, x = px[0]
    assert abs(float(depth[0, y, x]) - d[0]) < 0.02
    front = np.abs(depth[0] - 2.9) < 0.02
    assert front[y, x] and 2 <= front.sum() <= 12             # the projected pixel lies on the box's face
    assert rgb[0, y, x, 0] > 2 * rgb[0, y, x, 1:].max()        # ... and is red
