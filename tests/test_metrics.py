"""SPEC §8's ideal stop against closed forms and an independent integration; the instability rule."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from abs_env import metrics as M
from abs_env.road import SURFACES, FrictionMap
from abs_env.scenarios import REGISTRY, BrakeDemand, Scenario
from abs_env.tires import get_tire
from abs_env.vehicle import VehicleParams
from abs_env.vehicle.params import GRAVITY

TIRE = get_tire("sti")
CAR = VehicleParams.paper_sedan()
TORQUE = 300.0  # N m per wheel: 4 T / R = 3.6 kN, far below the dry road's 15 kN


def _constant_demand(speed: float = 25.0) -> Scenario:
    return Scenario("constant", "constant demand", speed, "dry_asphalt", duration=60.0,
                    brake=BrakeDemand(level=TORQUE, ramp=0.0))


def test_demand_below_the_friction_limit_gives_the_closed_form():
    """Without drag and rolling resistance the deceleration is constant, 4 T/R over m + 4 Iw/R²
    (the wheels' rotating inertia), and the march's update is exact for a constant deceleration."""
    car = CAR.replace(drag_coefficient=0.0, rolling_resistance=0.0)
    s = _constant_demand()
    r = car.wheel_radius
    a = 4 * TORQUE / r / (car.mass + 4 * car.wheel_inertia / r**2)
    assert M.ideal_distance(s, TIRE, car) == pytest.approx((s.speed**2 - M.STOP_SPEED**2) / (2 * a), rel=1e-9)


def test_drag_and_rolling_resistance_follow_an_independent_integration():
    """The same stop with the plant's drag (½ ρ Cd A v²) and rolling resistance (fr Fz tanh(ω/ω0) at
    each wheel's static load), integrated by scipy's adaptive RK45 to 1e-10: the march's first-order
    error at 1 ms steps is below 1e-4 of the distance."""
    s = _constant_demand()
    r, car = CAR.wheel_radius, CAR
    aero = 0.5 * car.air_density * car.drag_coefficient * car.frontal_area
    fz = car.static_wheel_loads.sum()

    def rhs(_, y):
        v = y[1]
        force = 4 * TORQUE / r + car.rolling_resistance * fz * math.tanh(v / r / car.rolling_resistance_speed) + aero * v * v
        return [v, -force / (car.mass + 4 * car.wheel_inertia / r**2)]

    stop = lambda _, y: y[1] - M.STOP_SPEED  # noqa: E731
    stop.terminal = True
    sol = solve_ivp(rhs, (0.0, 100.0), [0.0, s.speed], events=stop, rtol=1e-10, atol=1e-10)
    expected = float(sol.y_events[0][0][0])
    ideal = M.ideal_distance(s, TIRE, car)
    no_resistance = M.ideal_distance(s, TIRE, car.replace(drag_coefficient=0.0, rolling_resistance=0.0))
    assert ideal == pytest.approx(expected, rel=1e-4)
    assert ideal < 0.95 * no_resistance  # the resistances matter at this demand: the check can fail


def test_full_demand_stops_at_the_peak_friction_after_the_ramp():
    """Full demand with no ramp and no resistances: each wheel is friction-limited from the first
    instant, so the stop is v0²/(2 mu_peak g); the 0.15 s ramp adds less than v0 * 0.15."""
    car = CAR.replace(drag_coefficient=0.0, rolling_resistance=0.0)
    v0 = 100 / 3.6
    mu = float(TIRE.peak(3000.0, SURFACES["dry_asphalt"], 0)[1])
    step = Scenario("step", "full, no ramp", v0, "dry_asphalt", duration=10.0, brake=BrakeDemand(ramp=0.0))
    floor = (v0**2 - M.STOP_SPEED**2) / (2 * mu * GRAVITY)
    assert M.ideal_distance(step, TIRE, car) == pytest.approx(floor, rel=1e-6)
    ramped = M.ideal_distance(REGISTRY["straight_dry"], TIRE, car)
    assert floor + 0.5 * v0 * 0.15 * 0.2 < ramped < floor + v0 * 0.15


def test_split_and_jump_maps_take_each_wheel_under_its_own_surface():
    """Split friction: the two sides' peaks add, so the stop lies between the two uniform stops at
    the load-weighted mean (the sides carry equal static load); a jump to snow lengthens the stop."""
    car = CAR.replace(drag_coefficient=0.0, rolling_resistance=0.0)
    v0 = 100 / 3.6
    mu = {k: float(TIRE.peak(3000.0, SURFACES[k], i)[1]) for i, k in ((0, "dry_asphalt"), (5, "snow"))}
    split = Scenario("s", "split", v0, FrictionMap.split("dry_asphalt", "snow"), duration=30.0, brake=BrakeDemand(ramp=0.0))
    mean_mu = 0.5 * (mu["dry_asphalt"] + mu["snow"])
    assert M.ideal_distance(split, TIRE, car) == pytest.approx((v0**2 - M.STOP_SPEED**2) / (2 * mean_mu * GRAVITY), rel=1e-6)
    jump = Scenario("j", "jump", v0, FrictionMap.mu_jump("dry_asphalt", "snow", 20.0), duration=30.0, brake=BrakeDemand(ramp=0.0))
    # to 20 m at the dry peak (with the front axle on snow from 20 - Lf, the rear from 20 + Lr), then snow
    d = M.ideal_distance(jump, TIRE, car)
    v20 = math.sqrt(v0**2 - 2 * mu["dry_asphalt"] * GRAVITY * 20.0)
    assert d == pytest.approx(20.0 + (v20**2 - M.STOP_SPEED**2) / (2 * mu["snow"] * GRAVITY), rel=0.02)


def test_a_curved_start_is_limited_by_the_friction_circle():
    """On a circle the tyres' longitudinal share is sqrt((mu g)² - (v²/R)²): the stop is longer than
    the straight one, and no longer than the straight stop at that initial share held throughout."""
    car = CAR.replace(drag_coefficient=0.0, rolling_resistance=0.0)
    v0, radius = 20.0, 100.0
    mu = float(TIRE.peak(3000.0, SURFACES["dry_asphalt"], 0)[1])
    kw = dict(duration=10.0, brake=BrakeDemand(ramp=0.0))
    straight = M.ideal_distance(Scenario("a", "straight", v0, "dry_asphalt", **kw), TIRE, car)
    curved = M.ideal_distance(Scenario("b", "curved", v0, "dry_asphalt", turn_radius=radius, **kw), TIRE, car)
    worst = (v0**2 - M.STOP_SPEED**2) / (2 * math.sqrt((mu * GRAVITY) ** 2 - (v0**2 / radius) ** 2))
    assert straight < curved < worst


@pytest.mark.parametrize("demand", [
    BrakeDemand(), BrakeDemand(level=700.0, ramp=0.0, release=2.0), BrakeDemand(level=(100.0, 200.0, 300.0, 400.0), ramp=0.5, start=0.2),
    BrakeDemand(level=900.0, ramp=1.0, start=0.1, release=0.6), BrakeDemand(level=5000.0, ramp=0.2),
])
def test_demand_table_matches_the_driver(demand):
    """The piecewise-linear table of a BrakeDemand reproduces BrakeDemand.torque on a fine grid."""
    s = Scenario("d", "demand", 20.0, "dry_asphalt", duration=3.0, brake=demand)
    times, torques = M.demand_breakpoints(s, CAR.brake_max)
    for t in np.arange(0.0, 3.0, 0.0037):
        k = np.searchsorted(times, t, side="right") - 1
        table = np.zeros(4) if k < 0 else torques[k] if k == len(times) - 1 else (
            torques[k] + (t - times[k]) / (times[k + 1] - times[k]) * (torques[k + 1] - torques[k]))
        np.testing.assert_allclose(table, demand.torque(t, CAR.brake_max), atol=1e-9)


def test_a_demand_function_is_sampled():
    car = CAR.replace(drag_coefficient=0.0, rolling_resistance=0.0)
    as_function = Scenario("f", "function", 25.0, "dry_asphalt", duration=60.0, brake=lambda t: np.full(4, TORQUE))
    assert M.ideal_distance(as_function, TIRE, car) == pytest.approx(M.ideal_distance(_constant_demand(), TIRE, car), rel=1e-6)


def test_lane_limits_and_the_instability_rule():
    assert M.lane_limit(REGISTRY["straight_dry"]) == M.LANE_HALF_WIDTH
    assert M.lane_limit(REGISTRY["mu_jump_high_low"]) == M.LANE_HALF_WIDTH
    assert M.lane_limit(REGISTRY["split_mu"]) == M.SPLIT_LANE_LIMIT
    assert M.lane_limit(REGISTRY["braking_in_turn"]) == math.inf
    half = Scenario("p", "patch on the left", 20.0, FrictionMap.patches("dry_asphalt", [(5, 30, 0.0, 10.0, "ice")]), duration=5.0)
    whole = Scenario("q", "patch across", 20.0, FrictionMap.patches("dry_asphalt", [(5, 30, -10.0, 10.0, "ice")]), duration=5.0)
    assert M.lane_limit(half) == M.SPLIT_LANE_LIMIT and M.lane_limit(whole) == M.LANE_HALF_WIDTH
    lock, slip, lateral = np.array([0.0, 0.11, 0.0, 0.0, 0.1]), np.array([0.0, 0.0, 0.16, 0.0, 0.15]), np.array([0.0, 0.0, 0.0, 1.8, 1.75])
    assert M.unstable(lock, slip, lateral, np.full(5, M.LANE_HALF_WIDTH)).tolist() == [False, True, True, True, False]


@pytest.mark.parametrize("rise", [-0.1, 0.1])
def test_on_a_grade_the_ideal_stop_takes_the_slope_pull_and_the_lighter_load(rise):
    """A 10 % down- and uphill: demand below the friction limit gives v0²/(2a) with
    a = (4 T/R + m g sin γ) / (m + 4 Iw/R²); full demand without ramp the locked-wheel closed form
    v0² / (2 g (mu cos γ + sin γ)), the loads being those of g cos γ."""
    car = CAR.replace(drag_coefficient=0.0, rolling_resistance=0.0)
    grade = math.atan(rise)
    r = car.wheel_radius
    s = Scenario("c", "constant on a grade", 25.0, "dry_asphalt", duration=60.0, grade=grade,
                 brake=BrakeDemand(level=TORQUE, ramp=0.0))
    a = (4 * TORQUE / r + car.mass * GRAVITY * math.sin(grade)) / (car.mass + 4 * car.wheel_inertia / r**2)
    assert M.ideal_distance(s, TIRE, car) == pytest.approx((s.speed**2 - M.STOP_SPEED**2) / (2 * a), rel=1e-9)
    mu = float(TIRE.peak(3000.0, SURFACES["dry_asphalt"], 0)[1])
    full = Scenario("f", "full on a grade", 25.0, "dry_asphalt", duration=60.0, grade=grade, brake=BrakeDemand(ramp=0.0))
    a = GRAVITY * (mu * math.cos(grade) + math.sin(grade))
    assert M.ideal_distance(full, TIRE, car) == pytest.approx((25.0**2 - M.STOP_SPEED**2) / (2 * a), rel=1e-6)


def test_a_patch_with_its_own_grade_sets_the_slope_only_where_it_lies():
    """A downhill patch from x = 20 m on: the stop matches the level one up to there, then the
    pull adds; the rule without a slope of its own keeps the base's (level)."""
    car = CAR.replace(drag_coefficient=0.0, rolling_resistance=0.0)
    kw = dict(duration=60.0, brake=BrakeDemand(ramp=0.0))
    level = M.ideal_distance(Scenario("l", "level", 25.0, "dry_asphalt", **kw), TIRE, car)
    road = FrictionMap("dry_asphalt", (("x_ge", (20.0, 0, 0, 0), "dry_asphalt", -math.atan(0.1), 0.0),))
    patched = M.ideal_distance(Scenario("p", "downhill from 20 m", 25.0, road, **kw), TIRE, car)
    same = FrictionMap("dry_asphalt", (("x_ge", (20.0, 0, 0, 0), "dry_asphalt"),))
    assert M.ideal_distance(Scenario("s", "level rule", 25.0, same, **kw), TIRE, car) == pytest.approx(level, rel=1e-12)
    mu = float(TIRE.peak(3000.0, SURFACES["dry_asphalt"], 0)[1])
    v20 = math.sqrt(25.0**2 - 2 * mu * GRAVITY * 20.0)
    grade = -math.atan(0.1)
    expected = 20.0 + (v20**2 - M.STOP_SPEED**2) / (2 * GRAVITY * (mu * math.cos(grade) + math.sin(grade)))
    assert patched == pytest.approx(expected, rel=1e-3)
    assert patched > level
