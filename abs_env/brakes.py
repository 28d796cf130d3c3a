"""Brake actuator and stiction-correct brake torque (compiled helpers of the plant).

The actuator turns a commanded torque into a torque capacity Tb >= 0 through a
saturation [0, Tmax], a first-order lag and a rate limit. The torque a brake actually
applies opposes the wheel's spin and never exceeds Tb; at (near) zero spin it is the
torque needed to hold the wheel, so a brake can stop a wheel but never drive it backwards.
"""

from numba import njit


@njit(cache=True, inline="always")
def actuator_rate(capacity: float, command: float, t_max: float, tau: float, rate_limit: float) -> float:
    """d(capacity)/dt in N m/s: lag of time constant tau (s) towards clip(command, 0, t_max), rate-limited."""
    target = min(max(command, 0.0), t_max)
    rate = (target - capacity) / tau
    return min(max(rate, -rate_limit), rate_limit)


@njit(cache=True, inline="always")
def applied_torque(net_torque: float, omega: float, capacity: float, inertia: float, hold_time: float) -> float:
    """Brake torque (N m, same sign as the spin it opposes) for a wheel with spin omega (rad/s).

    net_torque is the sum of all other torques on the wheel (N m). The holding torque is the
    one that would bring omega to zero with time constant hold_time (Karnopp-type regularised
    stiction); it is limited to the capacity, so a rotating wheel sees the full capacity and
    a stopped wheel is held whenever the capacity suffices.
    """
    hold = net_torque + inertia * omega / hold_time
    return min(max(hold, -capacity), capacity)
