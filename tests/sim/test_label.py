from benchmark.sim.label import window_label, windows


def test_collision_window_is_positive_only_within_horizon():
    # Window [0, 30): positive for collisions at steps 30..59, negative from 60 on.
    assert window_label(0, 31, 30) == 1
    assert window_label(0, 60, 59) == 1
    assert window_label(0, 61, 60) == 0


def test_window_must_end_before_collision_and_inside_rollout():
    assert window_label(30, 60, 59) is None      # collision inside the window
    assert window_label(30, 59, None) is None    # window runs past the rollout
    assert window_label(-1, 300, None) is None


def test_no_collision_needs_the_whole_horizon():
    assert window_label(240, 300, None) == 0
    assert window_label(270, 300, None) is None


def test_windows_of_rollouts():
    assert windows(300, None) == [(s, 0) for s in range(0, 241, 30)]
    assert windows(100, 99) == [(0, 0), (30, 0), (60, 1)]   # exactly one positive per collision
    assert windows(30, 29) == []
    assert windows(31, 30) == [(0, 1)]
