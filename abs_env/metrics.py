"""Episode metrics shared by the environment, the harness and the docs (SPEC §8)."""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from abs_env.road import RULE_GRAVITY, RULE_RECT, RULE_Y_LT, rule_under
from abs_env.scenarios import FULL, BrakeDemand, Scenario
from abs_env.tires import TireModel
from abs_env.vehicle.params import GRAVITY, VehicleParams

STOP_SPEED = 0.1
"""Speed (m/s) at which a stop is complete (SPEC §3, §8); the environment compares the ground
speed hypot(vx, vy), so that a car spinning across the road has not stopped."""

IDEAL_DT = 1e-3
"""Time step (s) of the ideal stop's march (SPEC §8: at most 1 ms)."""
IDEAL_MAX_TIME = 3600.0
"""The ideal stop's march ends here (s) if the speed has not fallen to STOP_SPEED (a released brake
with no rolling resistance); the distance covered so far is returned."""

LOCK_LIMIT = 0.1
"""Longest wheel lock (s, any wheel λ > 0.9 above 3 m/s) of a stable run."""
SIDESLIP_LIMIT = 0.15
"""Largest body sideslip |atan(vy/vx)| (rad, above SIDESLIP_SPEED) of a stable run."""
SIDESLIP_SPEED = 5.0
"""Speed (m/s) above which the body sideslip counts."""
LANE_HALF_WIDTH = 1.75
"""Largest lateral deviation (m) of a stable straight stop on uniform friction: half a 3.5 m lane."""
SPLIT_LANE_LIMIT = 3.0
"""Largest lateral deviation (m) of a stable straight stop where friction differs left to right."""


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


@functools.lru_cache(maxsize=1024)
def surface_peak(tire: TireModel, load: float, mu: float, surface: int) -> tuple[float, float]:
    """The tyre's pure-braking peak on a surface at a load (N): its braking slip (> 0) and its peak
    friction coefficient. Cached: the search is numeric and every reset asks again."""
    slip, mu_peak = tire.peak(load, mu, surface)
    return -float(slip), float(mu_peak)


def demand_breakpoints(scenario: Scenario, brake_max: np.ndarray, dt: float = IDEAL_DT) -> tuple[np.ndarray, np.ndarray]:
    """The driver's demand as a piecewise-linear table: times (K,) s, ascending, and torques (K, 4) N m.

    Zero before the first time, the last row held after the last; two rows at one time make a step.
    A :class:`BrakeDemand` is exact in four rows or fewer; a demand given as a function is sampled
    every `dt` over the scenario's duration.
    """
    b = scenario.brake
    if not isinstance(b, BrakeDemand):
        times = np.arange(0.0, scenario.duration + dt, dt)
        return times, np.array([scenario.brake_torque(float(t), brake_max) for t in times])
    level = np.asarray(brake_max, float) if b.level == FULL else np.broadcast_to(np.asarray(b.level, float), (4,))
    level = np.minimum(level, brake_max)
    full_at = b.start + b.ramp
    zero = np.zeros(4)
    if b.release is None:
        return np.array([b.start, full_at]), np.array([zero, level])
    if b.release >= full_at:
        return np.array([b.start, full_at, b.release, b.release]), np.array([zero, level, level, zero])
    cut = level * (b.release - b.start) / b.ramp  # released during the ramp (ramp > 0 here)
    return np.array([b.start, b.release, b.release]), np.array([zero, cut, zero])


@njit(cache=True)
def _demand_at(times, torques, t, i):
    """Wheel i's demand (N m) at time t from the piecewise-linear table (see demand_breakpoints)."""
    k = np.searchsorted(times, t, side="right") - 1
    if k < 0:
        return 0.0
    if k == times.shape[0] - 1:
        return torques[k, i]
    w = (t - times[k]) / (times[k + 1] - times[k])
    return torques[k, i] + w * (torques[k + 1, i] - torques[k, i])


@njit(cache=True)
def _ideal_distance(rules, count, peaks, loads, offsets, heading, radius, times, torques,
                    mass, iw, rw, aero, fr, w_rr, v0, dt, t_max, stop_speed, g):
    """March the perfect-ABS point mass of SPEC §8; returns the distance (m) to stop_speed.

    Each wheel gives the smaller of its demand-limited force (T/R plus rolling resistance, less
    its own inertia's share Iw a/R²) and its peak friction mu_peak,i Fz_i; on a circle the tyres'
    sum is capped by the friction circle. On a slope the loads scale with gravity's component into
    the road and its component along the path joins the drag. Semi-implicit: the
    force at the step's start.
    """
    s = 0.0
    v = v0
    t = 0.0
    c0, s0 = math.cos(heading), math.sin(heading)
    curved = not math.isinf(radius)
    limited = np.zeros(4, dtype=np.bool_)
    demand = np.zeros(4)
    grip = np.zeros(4)
    while v > stop_speed and t < t_max:
        psi = heading + s / radius if curved else heading
        if curved:  # on the initial circle, centre at radius to the left of the start
            cx, cy = radius * math.sin(psi) - radius * s0, -radius * math.cos(psi) + radius * c0
        else:
            cx, cy = s * c0, s * s0
        c, sn = math.cos(psi), math.sin(psi)
        spin = v / rw / w_rr
        rolling = math.tanh(spin) if spin < 20.0 else 1.0
        k = rule_under(rules, count, t, cx, cy)  # the slope under the CG
        normal = rules[k, RULE_GRAVITY + 2]
        grip_sum = 0.0
        for i in range(4):
            px = cx + offsets[i, 0] * c - offsets[i, 1] * sn
            py = cy + offsets[i, 0] * sn + offsets[i, 1] * c
            grip[i] = peaks[rule_under(rules, count, t, px, py)] * loads[i] * normal
            grip_sum += grip[i]
            demand[i] = _demand_at(times, torques, t, i) / rw + fr * loads[i] * normal * rolling
            limited[i] = False
        # N: the drag, less the slope's pull along the path
        resist = aero * v * v - mass * g * (rules[k, RULE_GRAVITY] * c + rules[k, RULE_GRAVITY + 1] * sn)
        for _ in range(5):  # wheels switch to their friction limit one way only: at most 4 passes
            m_eff = mass
            force = resist
            for i in range(4):
                if limited[i]:
                    force += grip[i]
                else:
                    m_eff += iw / (rw * rw)
                    force += demand[i]
            a = force / m_eff
            changed = False
            for i in range(4):
                if not limited[i] and demand[i] - iw * a / (rw * rw) > grip[i]:
                    limited[i] = True
                    changed = True
            if not changed:
                break
        if curved:  # friction circle of the load-weighted mean peak friction
            lateral = v * v / abs(radius)
            long_cap = math.sqrt(max((grip_sum / mass) ** 2 - lateral * lateral, 0.0))
            a = min(a, long_cap + resist / mass)
        step = min(dt, (v - stop_speed) / a) if a > 0.0 else dt
        s += (v - 0.5 * a * step) * step
        v -= a * step
        t += step
    return s


def ideal_distance(scenario: Scenario, tire: TireModel, params: VehicleParams, delay: float = 0.0) -> float:
    """SPEC §8: the stop (m) of a perfect ABS under the scenario's driver, from brake onset at t = 0.

    A point mass of the car's mass (``params``, payload included) starts at the scenario's speed
    and heading and follows the initial line or circle. Each wheel i retards with the smaller of
    (a) its demand T_i(t)/Rw plus its rolling resistance fr Fz_i, the wheel's rotating inertia
    Iw/Rw² added to the mass, and (b) mu_peak,i(x) Fz_i (the tyre model's peak at the static load
    of the surface under the wheel); on a circle of radius R the tyres' sum is at most
    m sqrt((mu_bar g)² - (v²/R)²); the plant's aerodynamic drag acts as in the plant. On a sloped
    road (the slope under the CG, ``abs_env.road``) the loads are those of gravity's component
    into the road, g cos(grade) cos(bank), and its component along the path, m g (-sin(grade) cos ψ
    - cos(grade) sin(bank) sin ψ), pulls the car on. Marched in IDEAL_DT steps down to STOP_SPEED
    (or IDEAL_MAX_TIME).

    delay (s, >= 0): the demand reaches the wheels this much later (0 for the metric). With the
    brake's time constant plus half a control period it bounds what the environment's actuation
    allows: a first-order lag follows a ramp ``brake_time_constant`` late, and the demand is held
    over each control step, on average half a step late.
    """
    if not (isinstance(delay, (int, float)) and 0.0 <= delay <= 10.0):
        raise ValueError(f"delay must be a number of seconds in [0, 10], got {delay!r}")
    road = scenario.friction_map
    rules = road.to_array()
    loads = params.static_wheel_loads
    peaks = np.array([surface_peak(tire, float(loads.mean()), row[6], int(row[5]))[1] for row in rules])
    offsets = np.stack([params.corner_x, params.corner_y], axis=1)
    times, torques = demand_breakpoints(scenario, params.brake_max)
    times = times + delay
    radius = math.inf if scenario.turn_radius is None else float(scenario.turn_radius)
    aero = 0.5 * params.air_density * params.drag_coefficient * params.frontal_area
    return float(_ideal_distance(rules, len(rules), peaks, loads, offsets, scenario.heading, radius, times, torques,
                                 params.mass, params.wheel_inertia, params.wheel_radius, aero,
                                 params.rolling_resistance, params.rolling_resistance_speed, scenario.speed,
                                 IDEAL_DT, IDEAL_MAX_TIME, STOP_SPEED, GRAVITY))


def lane_limit(scenario: Scenario) -> float:
    """Largest lateral deviation (m) of a stable run: LANE_HALF_WIDTH on a straight start over
    uniform friction, SPLIT_LANE_LIMIT where friction differs left to right (a ``y_lt`` rule, or a
    patch that does not span the lane), inf on a circle (the car turns with the road)."""
    if scenario.turn_radius is not None:
        return math.inf
    for row in scenario.friction_map.to_array()[1:]:
        kind = int(row[0])
        if kind == RULE_Y_LT or (kind == RULE_RECT and (row[3] > -LANE_HALF_WIDTH or row[4] < LANE_HALF_WIDTH)):
            return SPLIT_LANE_LIMIT
    return LANE_HALF_WIDTH


def unstable(lock_time: np.ndarray, max_sideslip: np.ndarray, lateral_deviation: np.ndarray,
             lane: np.ndarray) -> np.ndarray:
    """True where a run failed whatever its efficiency: a wheel locked longer than LOCK_LIMIT, the
    car skidded or spun (sideslip above SIDESLIP_LIMIT), or it left its lane (deviation above `lane`,
    see :func:`lane_limit`)."""
    return (np.asarray(lock_time) > LOCK_LIMIT) | (np.asarray(max_sideslip) > SIDESLIP_LIMIT) | (
        np.asarray(lateral_deviation) > np.asarray(lane))
