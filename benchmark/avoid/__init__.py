"""The closed-loop collision-avoidance controller (paper Sec. 5.4, Algorithm 1)."""
