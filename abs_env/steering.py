"""Front-wheel steering geometry and actuator (compiled helpers of the plant)."""

import math

from numba import njit


@njit(cache=True)
def wheel_angle_commands(delta: float, ackermann: float, wheelbase: float, half_track: float) -> tuple[float, float]:
    """Left and right road-wheel angle commands (rad, > 0 left) for a mean angle delta.

    ackermann = 0 is parallel steer; 1 gives the inner wheel the full Ackermann angle
    about a turn centre on the rear-axle line.
    """
    if ackermann == 0.0 or delta == 0.0:
        return delta, delta
    radius = wheelbase / math.tan(delta)  # signed, > 0 for a left turn
    left = math.atan(wheelbase / (radius - half_track))
    right = math.atan(wheelbase / (radius + half_track))
    return delta + ackermann * (left - delta), delta + ackermann * (right - delta)


@njit(cache=True, inline="always")
def steer_rate(angle: float, command: float, tau: float) -> float:
    """First-order actuator: d(angle)/dt in rad/s with time constant tau (s)."""
    return (command - angle) / tau
