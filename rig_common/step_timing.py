"""Step timing shared by every path (direct, ensemble, the ROS nodes)."""


def step_time_s(step_index: int, period_s: float) -> float:
    """Simulation time of a step, computed the same way on every path (integer
    nanoseconds per period, so lock-step ROS and direct runs agree to the bit)."""
    return step_index * round(period_s * 1e9) * 1e-9
