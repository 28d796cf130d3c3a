"""Episode metrics shared by the environment, the harness and the docs (SPEC §8)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from abs_env.road import FrictionMap, rule_under
from abs_env.tires import TireModel
from abs_env.vehicle.params import GRAVITY, VehicleParams

STOP_SPEED = 0.1
"""Speed (m/s) at which a stop is complete (SPEC §3, §8); the environment compares the ground
speed hypot(vx, vy), so that a car spinning across the road has not stopped."""


def stopping_distance(distance: np.ndarray, vx: np.ndarray, onset: int = 0, stop_speed: float = STOP_SPEED) -> float:
    """Distance (m) from sample `onset` to the first crossing of vx below stop_speed, linearly interpolated.

    distance: travelled path length per sample (m); vx: forward speed per sample (m/s).
    Returns NaN if the speed never drops below stop_speed.
    """
    distance = np.asarray(distance, dtype=float)
    vx = np.asarray(vx, dtype=float)
    below = np.flatnonzero(vx[onset:] < stop_speed)
    if below.size == 0:
        return float("nan")
    k = onset + int(below[0])
    if k == onset:
        return 0.0
    frac = (vx[k - 1] - stop_speed) / (vx[k - 1] - vx[k])
    return float(distance[k - 1] + frac * (distance[k] - distance[k - 1]) - distance[onset])


@njit(cache=True)
def _ideal_distance(rules, count, peaks, offsets, heading, v0, dt):
    """March v' = -g mean(peak mu under the wheels), x' = v along the heading from the origin."""
    c, s = math.cos(heading), math.sin(heading)
    x = 0.0
    v = v0
    t = 0.0
    while v > STOP_SPEED:
        mu = 0.0
        for i in range(4):
            px = (x + offsets[i, 0]) * c - offsets[i, 1] * s
            py = (x + offsets[i, 0]) * s + offsets[i, 1] * c
            mu += peaks[rule_under(rules, count, t, px, py)]
        a = GRAVITY * mu / 4.0
        step = min(dt, (v - STOP_SPEED) / a) if a > 0 else dt
        x += (v - 0.5 * a * step) * step
        v -= a * step
        t += step
    return x


def ideal_distance(road: FrictionMap, tire: TireModel, params: VehicleParams, speed: float, heading: float = 0.0) -> float:
    """SPEC §8: the stop from `speed` (m/s) with every wheel at its surface's peak mu (tire model at static load).

    v dv = -g mean_i(mu_peak,i(x)) dx along the initial heading, down to STOP_SPEED; m.
    """
    rules = road.to_array()
    loads = params.static_wheel_loads
    peaks = np.array([tire.peak(float(loads.mean()), row[6], int(row[5]))[1] for row in rules])
    offsets = np.stack([params.corner_x, params.corner_y], axis=1)
    return float(_ideal_distance(rules, len(rules), peaks, offsets, heading, speed, 1e-3))
