import numpy as np

from benchmark.constants import SMPL22, VIEWS
from benchmark.sim.body import HEAD_TOP, BodyShape, J, joint_positions, part_segments
from benchmark.sim.cameras import camera_poses
from benchmark.sim.motion import DT, Walker, straight_walk


def test_skeleton_has_the_body_height_and_the_stance_foot_on_the_floor():
    shape = BodyShape(height=1.9, girth=1.0)
    walker = Walker(shape, straight_walk(1.0), np.zeros(2), 0.0, phase=0.0)   # left leg in mid-swing
    joints = joint_positions(shape, walker.pose())
    assert joints.shape == (len(SMPL22), 3)
    top = joints[J["head"], 2] + HEAD_TOP * shape.scale
    assert abs(top - 1.9) < 0.05
    assert 0.0 < joints[J["right_foot"], 2] < 0.05 < 0.1 < joints[J["left_foot"], 2]    # stance foot down
    assert joints[J["left_hip"], 1] > joints[J["right_hip"], 1]
    a, b, radius = part_segments(shape, joints)
    assert len(a) == len(b) == len(radius) and (np.linalg.norm(b - a, axis=1) > 0).all()


def test_gait_swings_limbs_in_counter_phase_and_limb_cameras_follow():
    shape = BodyShape(height=1.7, girth=1.0)
    walker = Walker(shape, straight_walk(1.2), np.zeros(2), 0.0)
    pitches, knee_x = [], []
    for _ in range(30):
        walker.advance()
        pose = walker.pose()
        joints = joint_positions(shape, pose)
        _, xmat = camera_poses(shape, pose, joints)
        pitches.append(-xmat[:, 2, 2])                     # forward z: sine of each camera's pitch
        knee_x.append(joints[J["left_knee"], 0] - joints[J["right_knee"], 0])
    pitches = np.array(pitches)
    assert np.ptp(pitches[:, VIEWS.index("pelvis")]) < 1e-9
    assert np.ptp(pitches[:, VIEWS.index("left_wrist")]) > 0.2 and np.ptp(pitches[:, VIEWS.index("right_knee")]) > 0.2
    assert min(knee_x) < -0.1 < 0.1 < max(knee_x)
    assert abs(walker.xy[0] - 30 * DT * 1.2) < 1e-9
