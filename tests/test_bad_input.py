"""Bad input (issue 26): every refused call raises the expected error naming the argument, and
leaves no half-applied state: the state afterwards equals a fresh object's bit for bit, and a
following valid call gives what it gives on a fresh object. Plus a property-based test that draws
scenario and env arguments from their documented ranges and beyond."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import abs_env
from abs_env import metrics as M
from abs_env.core import ABSCore
from abs_env.env import ABSEnv, check_actions
from abs_env.observation import decode_obs
from abs_env.road import SURFACES, FrictionMap
from abs_env.scenarios import MIN_SPEED, BrakeDemand, Scenario, SteerProfile
from abs_env.sensors import SensorFaults
from abs_env.vehicle import Vehicle, VehicleParams
from abs_env.vehicle.simulate import simulate

V0, V1 = abs_env.ENV_ID, abs_env.ENV_ID_V1
P = VehicleParams.paper_sedan()
HEAVY = P.replace(mass=P.mass + 900.0)


def _scenario(**kw):
    args = dict(name="s", description="", speed=20.0, road="dry_asphalt", duration=2.0)
    args.update(kw)
    return Scenario(**args)


def _running_car() -> Vehicle:
    car = Vehicle(num_vehicles=2)
    car.reset(speed=[20.0, 25.0], road=["dry_asphalt", "snow"])
    car.step(np.full((2, 4), 300.0), np.zeros(2), substeps=20)
    return car


def _stepped(car: Vehicle) -> Vehicle:
    car.step(np.full((2, 4), 800.0), np.array([0.01, -0.01]), substeps=20)
    return car


# ---------------------------------------------------------------- refused calls: (call, exception, word)
CASES = {
    # Scenario
    "scenario speed at STOP_SPEED": (lambda: _scenario(speed=0.1), ValueError, "speed"),
    "scenario speed in (0, 0.1)": (lambda: _scenario(speed=0.05), ValueError, "speed"),
    "scenario speed a string": (lambda: _scenario(speed="20"), ValueError, "speed"),
    "scenario speed a bool": (lambda: _scenario(speed=True), ValueError, "speed"),
    "scenario speed complex": (lambda: _scenario(speed=20 + 0j), ValueError, "speed"),
    "scenario turn_radius nan": (lambda: _scenario(turn_radius=math.nan), ValueError, "turn_radius"),
    "scenario turn_radius inf": (lambda: _scenario(turn_radius=math.inf), ValueError, "turn_radius"),
    "scenario heading nan": (lambda: _scenario(heading=math.nan), ValueError, "heading"),
    "scenario payload string": (lambda: _scenario(payload="100"), ValueError, "payload"),
    "scenario duration nan": (lambda: _scenario(duration=math.nan), ValueError, "duration"),
    "scenario passthrough string": (lambda: _scenario(passthrough="yes"), ValueError, "passthrough"),
    "BrakeDemand level 'max'": (lambda: BrakeDemand(level="max"), ValueError, "level"),
    "BrakeDemand level shape 3": (lambda: BrakeDemand(level=(1.0, 2.0, 3.0)), ValueError, "level"),
    "BrakeDemand ramp string": (lambda: BrakeDemand(ramp="0.1"), ValueError, "ramp"),
    "SteerProfile angle nan": (lambda: SteerProfile(angle=math.nan), ValueError, "angle"),
    "brake function shape (3,)": (lambda: _scenario(brake=lambda t: np.ones(3)), ValueError, "brake"),
    "brake function strings": (lambda: _scenario(brake=lambda t: ["1"] * 4), ValueError, "brake"),
    "brake function negative": (lambda: _scenario(brake=lambda t: -1.0), ValueError, "brake"),
    "brake not callable": (lambda: _scenario(brake=5.0), ValueError, "brake"),
    "steer function string": (lambda: _scenario(steer=lambda t: "0.1"), ValueError, "steer"),
    "steer function None": (lambda: _scenario(steer=lambda t: None), ValueError, "steer"),
    "steer function nan": (lambda: _scenario(steer=lambda t: math.nan), ValueError, "steer"),
    # SensorFaults
    "spike_size inf": (lambda: SensorFaults(spike_size=math.inf), ValueError, "spike_size"),
    "spike_size 1e300": (lambda: SensorFaults(spike_size=1e300), ValueError, "spike_size"),
    "spike_size nan": (lambda: SensorFaults(spike_size=math.nan), ValueError, "spike_size"),
    "latency True": (lambda: SensorFaults(latency=True), ValueError, "latency"),
    "latency 1.0": (lambda: SensorFaults(latency=1.0), ValueError, "latency"),
    "stuck unknown name": (lambda: SensorFaults(stuck="axx"), ValueError, "stuck"),
    "stuck not names": (lambda: SensorFaults(stuck=(1, 2)), ValueError, "stuck"),
    "stuck_time nan": (lambda: SensorFaults(stuck_time=math.nan), ValueError, "stuck_time"),
    "dropout string": (lambda: SensorFaults(dropout="0.1"), ValueError, "dropout"),
    "sensor_faults dict stuck 'ax' chars": (lambda: SensorFaults.from_dict({"stuck": "a"}), ValueError, "stuck"),
    # FrictionMap
    "FrictionMap(True)": (lambda: FrictionMap(True), ValueError, "base"),
    "FrictionMap(None)": (lambda: FrictionMap(None), ValueError, "base"),
    "FrictionMap complex mu": (lambda: FrictionMap(0.5 + 0j), ValueError, "base"),
    "inverted patch x": (lambda: FrictionMap.patches("dry_asphalt", [(30, 5, -10, 10, "ice")]), ValueError, "x0 < x1"),
    "inverted patch y": (lambda: FrictionMap.patches("dry_asphalt", [(5, 30, 10, -10, "ice")]), ValueError, "y0 < y1"),
    "rules not a sequence": (lambda: FrictionMap("dry_asphalt", 5), ValueError, "rules"),
    "rule not a triple": (lambda: FrictionMap("dry_asphalt", (("x_ge", (1, 0, 0, 0)),)), ValueError, "rule"),
    "rule args not numbers": (lambda: FrictionMap("dry_asphalt", (("x_ge", "abcd", "ice"),)), ValueError, "x_ge"),
    "rule args bool": (lambda: FrictionMap("dry_asphalt", (("x_ge", (True, 0, 0, 0), "ice"),)), ValueError, "x_ge"),
    "rule kind unknown": (lambda: FrictionMap("dry_asphalt", (("z_ge", (1, 0, 0, 0), "ice"),)), ValueError, "z_ge"),
    "rule surface bool": (lambda: FrictionMap("dry_asphalt", (("x_ge", (1, 0, 0, 0), False),)), ValueError, "surface"),
    # environment constructor numbers
    "control_dt bool": (lambda: ABSEnv(control_dt=True), ValueError, "control_dt"),
    "control_dt string": (lambda: ABSEnv(control_dt="0.01"), ValueError, "control_dt"),
    "noise_scale complex": (lambda: ABSEnv(noise_scale=1 + 0j), ValueError, "noise_scale"),
    "physics_dt numpy bool": (lambda: ABSEnv(physics_dt=np.bool_(True)), ValueError, "physics_dt"),
    # actions
    "action bool": (lambda: check_actions(np.ones(4, dtype=bool), "torque", 1), ValueError, "action"),
    "action complex": (lambda: check_actions(np.ones(4, dtype=complex), "torque", 1), ValueError, "action"),
    "action strings": (lambda: check_actions(["1", "0", "0", "0"], "torque", 1), ValueError, "action"),
    "valve action bool": (lambda: check_actions(np.ones(4, dtype=bool), "valve", 1), ValueError, "action"),
    "valve action strings": (lambda: check_actions(np.array(["1"] * 4), "valve", 1), ValueError, "action"),
    # reset options
    "v0 reset options unknown": (lambda: gym.make(V0).reset(seed=0, options={"scenario": "straight_ice"}),
                                 ValueError, "unknown options"),
    "v0 reset options not a dict": (lambda: gym.make(V0).reset(seed=0, options=["scenario"]), ValueError, "options"),
    "v0 vector reset options": (lambda: gym.make_vec(V0, num_envs=2).reset(seed=0, options={"noise": 2}),
                                ValueError, "unknown options"),
    # plant and simulate
    "Vehicle num_vehicles True": (lambda: Vehicle(num_vehicles=True), ValueError, "num_vehicles"),
    "Vehicle physics_dt string": (lambda: Vehicle(physics_dt="0.001"), ValueError, "physics_dt"),
    "Vehicle.step substeps True": (lambda: _running_car().step(np.zeros((2, 4)), substeps=True), ValueError, "substeps"),
    "Vehicle.step drive 1e300": (lambda: _running_car().step(np.zeros((2, 4)), drive_torque=1e300), ValueError,
                                 "drive_torque"),
    "Vehicle.step brake strings": (lambda: _running_car().step(np.full((2, 4), "1")), ValueError, "brake_torque"),
    "Vehicle.step before reset": (lambda: Vehicle().step(np.zeros(4)), RuntimeError, "reset()"),
    "Vehicle.step partly reset": (lambda: _partly_reset().step(np.zeros((2, 4))), RuntimeError, "reset()"),
    "Vehicle.reset speed string": (lambda: Vehicle().reset(speed="20"), ValueError, "speed"),
    "simulate duration nan": (lambda: simulate(_running_car(), math.nan), ValueError, "duration"),
    "simulate duration -1": (lambda: simulate(_running_car(), -1.0), ValueError, "duration"),
    "simulate until_stopped nan": (lambda: simulate(_running_car(), 1.0, until_stopped=math.nan), ValueError,
                                   "until_stopped"),
    "simulate drive 1e300": (lambda: simulate(_running_car(), 0.1, drive=1e300), ValueError, "drive_torque"),
    "simulate control_dt string": (lambda: simulate(_running_car(), 0.1, control_dt="0.01"), ValueError, "control_dt"),
    "decode_obs scalar": (lambda: decode_obs(0.0), ValueError, "shape"),
    "decode_obs wrong size": (lambda: decode_obs(np.zeros(7)), ValueError, "entries"),
}


def _partly_reset() -> Vehicle:
    car = Vehicle(num_vehicles=2)
    car.reset(speed=10.0, indices=[1])
    return car


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_refused_with_a_clear_error(name):
    call, exc, word = CASES[name]
    with pytest.raises(exc) as info:
        call()
    assert word.lower() in str(info.value).lower(), f"{name}: {info.value}"


# ---------------------------------------------------------------- accepted: numpy scalars and friends
ACCEPTED = {
    "control_dt np.float32": lambda: ABSEnv(control_dt=np.float32(0.01), physics_dt=np.float64(1e-3)),
    "physics_dt np.float32": lambda: ABSEnv(physics_dt=np.float32(1e-3), control_dt=0.005),
    "noise_scale np.int64": lambda: ABSEnv(noise_scale=np.int64(2)),
    "road mu np.float32": lambda: FrictionMap(np.float32(0.5)),
    "road mu np.int64": lambda: _scenario(road=np.int64(1)),
    "scenario fields numpy": lambda: _scenario(speed=np.float32(20.0), payload=np.int64(100), turn_radius=np.float64(200.0),
                                               heading=np.float32(0.1), noise_scale=np.float16(1.0)),
    "latency np.int64": lambda: SensorFaults(latency=np.int64(1)),
    "stuck a bare name": lambda: SensorFaults(stuck="ax"),
    "stuck a list": lambda: SensorFaults.from_dict({"stuck": ["ax", "r"]}),
    "spike_size numpy": lambda: SensorFaults(spike_size=np.float32(50.0)),
    "Vehicle physics_dt numpy": lambda: Vehicle(physics_dt=np.float32(1e-3)),
    "v0 reset options empty": lambda: gym.make(V0).reset(seed=0, options={}),
    "valve actions uint8": lambda: check_actions(np.ones(4, dtype=np.uint8), "valve", 1),
}


@pytest.mark.parametrize("name", list(ACCEPTED))
def test_real_numbers_of_any_type_are_accepted(name):
    ACCEPTED[name]()


def test_normalised_values():
    assert SensorFaults(stuck="ax").stuck == ("ax",)
    assert SensorFaults(stuck=["ax", "r"]).stuck == ("ax", "r")
    assert SensorFaults.from_dict({"stuck": "ax"}).stuck == ("ax",)
    assert type(SensorFaults(latency=np.int64(1)).latency) is int
    s = _scenario(speed=np.float32(20.0))
    assert type(s.speed) is float and s.speed == 20.0
    assert MIN_SPEED == M.STOP_SPEED


# ---------------------------------------------------------------- state cases
def _car_state(car: Vehicle) -> dict:
    return {"state": car.state, "time": car._time.copy(), "p": car._p.copy(), "roads": car._roads.copy(),
            "counts": car._road_counts.copy(), "mass": [p.mass for p in car.vehicle_params],
            "maps": list(car._maps), "steer": car._steer.copy()}


def _assert_same(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes(), k
        else:
            assert a[k] == b[k], k


REFUSED_RESETS = {
    "road bogus with params": dict(road="bogus", params=HEAVY),
    "road bogus for one": dict(road=["ice", "bogus"], params=[HEAVY, HEAVY]),
    "partial reset, road bool": dict(road=True, params=HEAVY, indices=[1]),
    "speed out of range": dict(speed=[10.0, 80.0], road="ice", params=HEAVY),
    "speed string": dict(speed="20", road="ice"),
    "heading nan": dict(heading=[0.0, math.nan], road="ice", params=HEAVY),
    "steer too far": dict(steer=2.0, road="ice"),
    "params not VehicleParams": dict(params=[HEAVY, "heavy"], road="ice"),
    "params wrong count": dict(params=[HEAVY], road="ice"),
    "indices out of range": dict(indices=[0, 2], road="ice", params=HEAVY),
    "indices bool": dict(indices=np.array([True, False]), road="ice"),
}


@pytest.mark.parametrize("name", list(REFUSED_RESETS))
def test_refused_vehicle_reset_changes_nothing(name):
    car, fresh = _running_car(), _running_car()
    with pytest.raises(ValueError):
        car.reset(**REFUSED_RESETS[name])
    _assert_same(_car_state(car), _car_state(fresh))
    _assert_same(_car_state(_stepped(car)), _car_state(_stepped(fresh)))  # and the next valid step agrees
    car.reset(speed=15.0, road="wet_asphalt", indices=[1])
    fresh.reset(speed=15.0, road="wet_asphalt", indices=[1])
    _assert_same(_car_state(_stepped(car)), _car_state(_stepped(fresh)))


def test_refused_simulate_changes_nothing():
    car, fresh = _running_car(), _running_car()
    for bad in (dict(duration=-1.0), dict(duration=0.1, drive=1e300), dict(duration=0.1, brake=np.full(3, 1.0))):
        with pytest.raises(ValueError):
            simulate(car, **bad)
        _assert_same(_car_state(car), _car_state(fresh))
    a, b = simulate(car, 0.2, brake=np.full(4, 500.0)), simulate(fresh, 0.2, brake=np.full(4, 500.0))
    for k in a:
        assert a[k].tobytes() == b[k].tobytes(), k


def _episode(env, seed, steps=30):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for t in range(steps):
        obs, r, term, trunc, _ = env.step(np.full(4, 0.3 * np.sin(t), dtype=np.float32))
        out.append(np.append(obs, np.float32(r)))
        if term or trunc:
            break
    return np.concatenate(out)


@pytest.mark.parametrize("env_id", [V0, V1])
def test_refused_env_reset_and_step_change_nothing(env_id):
    env, fresh = gym.make(env_id), gym.make(env_id)
    for e in (env, fresh):
        e.reset(seed=4)
        for _ in range(5):
            e.step(np.zeros(4, dtype=np.float32))
    for bad in (lambda: env.reset(seed=9, options={"scenario": "straight_ice"}),
                lambda: env.step(np.full(4, np.nan)), lambda: env.step(np.ones(4, dtype=bool)),
                lambda: env.step(np.ones(3))):
        with pytest.raises(ValueError):
            bad()
    core, ref = env.unwrapped.core, fresh.unwrapped.core
    _assert_same(_car_state(core.car), _car_state(ref.car))
    assert core.obs.tobytes() == ref.obs.tobytes() and core._acc.tobytes() == ref._acc.tobytes()
    assert _episode(env, 5).tobytes() == _episode(fresh, 5).tobytes()


class _Switch:
    """A steering function that raises while `broken` (from t = 0.05 s), a valid one otherwise."""

    def __init__(self):
        self.broken = True

    def __call__(self, t):
        if self.broken and t > 0.05:
            raise ValueError("the steering function failed")
        return 0.01


@pytest.mark.parametrize("env_id", [V0, V1])
def test_a_step_that_raises_midway_marks_the_env_for_reset(env_id):
    steer = _Switch()
    scenario = _scenario(steer=steer)
    env = gym.make(env_id, scenario=scenario)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="steering function failed"):
        for _ in range(20):
            env.step(np.zeros(4, dtype=np.float32))
    for _ in range(2):  # refused, and keeps refusing, with the reason
        with pytest.raises(RuntimeError, match=r"reset\(\)") as info:
            env.step(np.zeros(4, dtype=np.float32))
        assert "steering function failed" in str(info.value)
    steer.broken = False
    fresh = gym.make(env_id, scenario=scenario)
    assert _episode(env, 3).tobytes() == _episode(fresh, 3).tobytes()


def test_vector_env_raising_step_needs_a_full_reset():
    steer = _Switch()
    venv = gym.make_vec(V0, num_envs=2, scenario=_scenario(steer=steer))
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        for _ in range(20):
            venv.step(np.zeros((2, 4), dtype=np.float32))
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        venv.step(np.zeros((2, 4), dtype=np.float32))
    steer.broken = False
    fresh = gym.make_vec(V0, num_envs=2, scenario=_scenario(steer=steer))
    runs = []
    for v in (venv, fresh):
        obs, _ = v.reset(seed=1)
        rows = [obs]
        for _ in range(10):
            obs, r, *_ = v.step(np.full((2, 4), 0.2, dtype=np.float32))
            rows += [obs, r.astype(np.float32)[:, None]]
        runs.append(np.concatenate(rows, axis=1).tobytes())
    assert runs[0] == runs[1]


def test_refused_core_reset_changes_nothing():
    """A fixed scenario whose circle the tyres cannot hold is refused at reset, before any write."""
    impossible = _scenario(speed=36.0, road="ice", duration=5.0, turn_radius=11465.0)
    core, ref = ABSCore(1), ABSCore(1)
    for c in (core, ref):
        c.reset(np.array([0]), [np.random.default_rng(0)])
    core.scenario = impossible
    with pytest.raises(ValueError):
        core.reset(np.array([0]), [np.random.default_rng(1)])
    assert core.failed is None
    _assert_same(_car_state(core.car), _car_state(ref.car))
    assert core.obs.tobytes() == ref.obs.tobytes()


def test_reward_never_divides_by_zero():
    """Just above STOP_SPEED the ideal distance is tiny: rewards stay finite."""
    env = gym.make(V0, scenario=_scenario(speed=MIN_SPEED + 1e-9, duration=0.5))
    env.reset(seed=0)
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
        assert np.isfinite(r) and np.isfinite(obs).all()
        if term or trunc:
            break


# ---------------------------------------------------------------- property-based
SURFACE_NAMES = sorted(SURFACES)
PHYSICS_DT = 0.001
VALID_CONTROL_DT = [k * PHYSICS_DT for k in (1, 2, 5, 10, 20)]

VALID = {
    "speed": st.floats(MIN_SPEED, 70.0, exclude_min=True),
    "surface": st.one_of(st.sampled_from(SURFACE_NAMES), st.floats(0.01, 2.0)),
    "payload": st.floats(0.0, 1000.0),
    "noise_scale": st.floats(0.0, 10.0),
    "control_dt": st.sampled_from(VALID_CONTROL_DT),
    "radius": st.one_of(st.none(), st.floats(10.0, 2000.0)),
}
INVALID = {
    "speed": st.sampled_from([0.0, MIN_SPEED, 0.05, -1.0, 70.5, math.nan, math.inf, "20", True, 20 + 0j]),
    "surface": st.sampled_from(["bogus", 0.0, 3.0, math.nan, True, None]),
    "payload": st.sampled_from([-1.0, 1001.0, math.nan, "100"]),
    "noise_scale": st.sampled_from([-0.1, 11.0, math.inf, False]),
    "control_dt": st.sampled_from([0.0015, 0.03, 0.0, -0.01, "0.01", np.bool_(True)]),
    "radius": st.sampled_from([5.0, -5.0, math.nan, math.inf, "100"]),
}
CORRUPT = [None] * len(INVALID) + list(INVALID)  # half the draws valid, the others with one field out of range


def _valid(speed, surface, payload, noise_scale, control_dt, radius) -> bool:
    """The documented ranges, restated independently of the code under test."""
    real = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)  # noqa: E731
    return (real(speed) and MIN_SPEED < speed <= 70.0
            and ((isinstance(surface, str) and surface in SURFACES) or (real(surface) and 0.01 <= surface <= 2.0))
            and real(payload) and 0.0 <= payload <= 1000.0
            and real(noise_scale) and 0.0 <= noise_scale <= 10.0
            and real(control_dt) and control_dt in VALID_CONTROL_DT
            and (radius is None or (real(radius) and abs(radius) >= 10.0)))


def _mu(surface) -> float:
    return SURFACES[surface] if isinstance(surface, str) else float(surface)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), sign=st.sampled_from([-1.0, 1.0]))
def test_property_valid_draws_run_and_invalid_ones_are_refused(data, sign):
    corrupt = data.draw(st.sampled_from(CORRUPT), label="corrupt")
    args = {k: data.draw(INVALID[k] if k == corrupt else VALID[k], label=k) for k in VALID}
    speed, surface, payload, noise_scale, control_dt, radius = (args[k] for k in VALID)
    valid = corrupt is None
    assert valid == _valid(speed, surface, payload, noise_scale, control_dt, radius)
    if valid and radius is not None:
        # a circle the car can hold: lateral acceleration at most half the peak friction, and not on
        # roads where drag alone exceeds what the tyres carry (steady_turn refuses those by design)
        if _mu(surface) < 0.3 or speed > 35.0:
            radius = None
        else:
            radius = sign * max(radius, speed**2 / (0.5 * _mu(surface) * 9.81))
    # the plant's reset with the same speed and road: refused (its own range is [0, 70] m/s) or
    # applied, never half-applied
    car, fresh = _running_car(), _running_car()
    try:
        car.reset(speed=speed, road=surface, params=HEAVY, indices=[0])
    except ValueError:
        _assert_same(_car_state(car), _car_state(fresh))
    if not valid:
        with pytest.raises(ValueError):
            scenario = Scenario("p", "", speed, surface, duration=3.0, payload=payload, turn_radius=radius)
            gym.make(V0, scenario=scenario, noise_scale=noise_scale, control_dt=control_dt, physics_dt=PHYSICS_DT)
        return
    scenario = Scenario("p", "", speed, surface, duration=3.0, payload=payload, turn_radius=radius)
    for env_id in (V0, V1):
        env = gym.make(env_id, scenario=scenario, noise_scale=noise_scale, control_dt=control_dt, physics_dt=PHYSICS_DT)
        obs, info = env.reset(seed=0)
        assert np.isfinite(obs).all()
        for t in range(50):
            obs, r, term, trunc, info = env.step(np.full(4, np.sin(t), dtype=np.float32))
            assert np.isfinite(obs).all() and np.isfinite(r)
            for group in ("true", "estimate"):
                for k, v in info[group].items():
                    if isinstance(v, dict):
                        assert all(np.isfinite(x).all() for x in v.values()), (group, k)
                    else:
                        assert np.isfinite(v).all(), (group, k)
            if term or trunc:
                assert all(np.isfinite(v) for v in info["episode_metrics"].values())
                break
