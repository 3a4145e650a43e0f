"""Window and horizon arithmetic (docs/spec.md §2), as pure functions so the rule is testable alone."""
from __future__ import annotations

from benchmark.constants import HORIZON, STRIDE, WINDOW


def window_label(start: int, num_steps: int, collision_step: int | None) -> int | None:
    """1 / 0 for a kept window starting at ``start``, None when the window is not kept.

    A window's 30 steps must lie in the rollout and strictly before the collision. Without
    a collision its 30-step horizon must lie in the rollout too, else its label is unknown.
    Positive when the collision falls within the 30 steps after the window's last step.
    """
    end = start + WINDOW                     # first step after the window
    if start < 0 or end > num_steps:
        return None
    if collision_step is None:
        return 0 if end + HORIZON <= num_steps else None
    if collision_step < end:
        return None
    return int(collision_step < end + HORIZON)


def windows(num_steps: int, collision_step: int | None) -> list[tuple[int, int]]:
    """(start step, col) of every kept window, stride 30 from step 0."""
    out = []
    for start in range(0, num_steps, STRIDE):
        col = window_label(start, num_steps, collision_step)
        if col is not None:
            out.append((start, col))
    return out
