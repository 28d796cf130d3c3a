"""Classical controllers through the environment: interface, floors and orderings on straight stops."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import abs_env
from abs_env.road import FrictionMap
from abs_env.scenarios import REGISTRY, Scenario
from agents.controllers import CLASSICAL, NoABS, make_controller


def _episode(controller, scenario, obs_mode="estimated", seed=0):
    env = gym.make(abs_env.ENV_ID, scenario=scenario, obs_mode=obs_mode)
    obs, _ = env.reset(seed=seed)
    controller.reset()
    while True:
        action, _ = controller.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info["episode_metrics"]


@pytest.mark.parametrize("scenario", ["straight_dry", "straight_wet"])
def test_abs_controllers_prevent_lock_and_beat_no_abs(scenario):
    no_abs = _episode(NoABS(), scenario)
    assert no_abs["lock_time"] > 1.0
    for name in (c.name for c in CLASSICAL[1:]):
        m = _episode(make_controller(name), scenario)
        assert m["stopped"] == 1.0, name
        assert m["lock_time"] <= 0.1, name
        assert m["efficiency"] > no_abs["efficiency"], name
        assert m["efficiency"] >= (0.80 if name == "rule_based" else 0.85), name


def test_slip_controllers_reach_the_ramp_limited_bound_on_dry_asphalt():
    """The 0.15 s demand ramp costs v0 * ramp / 2 of travel against the ideal stop (SPEC §8), so no
    controller can beat ideal / (ideal + v0 ramp / 2) (drag and rolling resistance aside, which
    help by about 1 %); the best continuous controller, truth-fed, must come within 2 % of it."""
    m = _episode(make_controller("pi_slip", target_slip=0.15), "straight_dry", obs_mode="true")
    bound = m["ideal_distance"] / (m["ideal_distance"] + m["initial_speed"] * 0.15 / 2)
    assert 0.98 * bound <= m["efficiency"] <= 1.01 * bound


def test_rule_based_abs_cycles_through_its_phases():
    controller = make_controller("rule_based")
    env = gym.make(abs_env.ENV_ID, scenario="straight_dry", obs_mode="true")
    obs, _ = env.reset(seed=0)
    seen = set()
    for _ in range(150):
        obs, *_ = env.step(controller.predict(obs)[0])
        seen |= set(controller.phase.tolist())
    assert {1, 2, 3, 4, 7, 8} <= seen


def test_extremum_seeking_moves_the_set_point_towards_each_surface_peak():
    """Started at 0.12 on dry asphalt (peak slip 0.15), the searched front slip moves up towards the
    peak within 1 s; after the dry-to-snow jump the deceleration reaches 95 % of the snow ideal
    within 1 s."""
    from agents.harness import recovery_time

    controller = make_controller("extremum_seeking")
    env = gym.make(abs_env.ENV_ID, scenario="straight_dry", obs_mode="true")
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, *_ = env.step(controller.predict(obs)[0])
    assert 0.13 < np.exp(controller.log_slip[:2]).mean() < 0.3
    controller = make_controller("extremum_seeking")
    env = gym.make(abs_env.ENV_ID, scenario="mu_jump_high_low", obs_mode="true")
    obs, _ = env.reset(seed=0)
    trace = {k: [] for k in ("t", "ax", "mu", "vx")}
    while True:
        obs, _, terminated, truncated, info = env.step(controller.predict(obs)[0])
        for k in trace:
            trace[k].append(np.array(info["true"][k]))
        if terminated or truncated:
            break
    assert recovery_time({k: np.array(v) for k, v in trace.items()}, "snow") <= 1.0


def test_yaw_control_keeps_the_heading_on_split_mu_without_steering():
    """Left wheels on dry asphalt, right on snow, steering held at 0: without yaw control every
    slip controller lets the car spin; with it the heading stays within 5° to the stop."""
    for name in (c.name for c in CLASSICAL[1:]):
        controller = make_controller(name)
        env = gym.make(abs_env.ENV_ID, scenario="split_mu")
        obs, _ = env.reset(seed=0)
        worst = 0.0
        while True:
            obs, _, terminated, truncated, info = env.step(controller.predict(obs)[0])
            worst = max(worst, abs(info["true"]["psi"]))
            if terminated or truncated:
                break
        assert info["episode_metrics"]["lock_time"] <= 0.1, name
        assert worst < np.radians(5.0), f"{name}: heading {np.degrees(worst):.1f} deg"
    spinning = make_controller("pi_slip", k_heading=0.0, k_rate=0.0)
    env = gym.make(abs_env.ENV_ID, scenario="split_mu", obs_mode="true")
    obs, _ = env.reset(seed=0)
    for _ in range(150):
        obs, _, _, _, info = env.step(spinning.predict(obs)[0])
    assert abs(info["true"]["psi"]) > np.radians(20.0)


def test_speed_probe_releases_a_rear_wheel_after_sustained_braking():
    """Under ABS control on low friction with no wheel in the tyre's linear range, a rear wheel
    (alternating) is released; it stays released until its speed stops rising faster than the
    car's (a low slip estimate alone does not end it), or probe_max."""
    from agents.controllers import SpeedProbe

    def obs(slip, speed=10.0, fx=150.0, ax=-0.5, torque=50.0):
        return {"slip": np.asarray(slip, float), "Fx": np.full(4, fx), "ax": ax, "torque": np.full(4, torque),
                "demand": np.full(4, 1500.0), "wheel_speed": np.full(4, speed)}

    probe = SpeedProbe(probe_after=0.05, probe_max=0.03, dt=0.01)
    torques = [probe.apply(obs(np.full(4, 0.12)), np.full(4, 50.0)) for _ in range(20)]
    released = [int(np.flatnonzero(t == 0.0)[0]) if (t == 0.0).any() else -1 for t in torques]
    assert released[:5] == [-1] * 5 and 2 in released and 3 in released  # rear wheels in turn
    # a small slip that disagrees with the force (a saturated tyre) is no anchor; one that agrees is
    probe = SpeedProbe(probe_after=0.05, dt=0.01)
    for _ in range(10):
        out = probe.apply(obs([0.12, 0.12, 0.02, 0.12]), np.full(4, 50.0))
    assert probe.wheel >= 0 and out.min() == 0.0
    probe = SpeedProbe(probe_after=0.05, dt=0.01)
    for _ in range(20):
        out = probe.apply(obs([0.12, 0.12, 0.0, 0.12], fx=0.0, torque=0.0), np.full(4, 50.0))
    assert probe.wheel == -1
    # a released wheel still spinning up (speed rising at 3 m/s² against ax = -0.5) stays released
    probe = SpeedProbe(probe_after=0.01, probe_max=1.0, dt=0.01)
    for k in range(40):
        probe.apply(obs(np.full(4, 0.01), speed=5.0 + 0.03 * k), np.full(4, 50.0))
    assert probe.wheel >= 0
    for k in range(15):
        probe.apply(obs(np.full(4, 0.01), speed=6.2 - 0.005 * k), np.full(4, 50.0))
    assert probe.wheel == -1
    # no probing on high friction or outside ABS control
    probe = SpeedProbe(probe_after=0.01, dt=0.01)
    for _ in range(10):
        probe.apply(obs(np.full(4, 0.12), ax=-8.0), np.full(4, 50.0))
        probe.apply(obs(np.full(4, 0.12)), np.full(4, 1500.0))
    assert probe.wheel == -1
    with pytest.raises(ValueError, match="probe_after"):
        SpeedProbe(probe_after=0.0)
    with pytest.raises(ValueError, match="settle_accel"):
        SpeedProbe(settle_accel=-1.0)


def test_predict_maps_torque_to_the_action_box():
    env = gym.make(abs_env.ENV_ID, scenario="straight_dry")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.ones(4, dtype=np.float32))
    action, state = NoABS().predict(obs)
    assert state is None and action.dtype == np.float32 and env.action_space.contains(action)
    decoded = abs_env.decode_obs(obs)
    assert np.allclose((action + 1) / 2 * np.array([2500, 2500, 1500, 1500]), decoded["demand"], rtol=1e-5)
    batch, _ = NoABS().predict(np.stack([obs, obs]))
    assert batch.shape == (2, 4)


def test_bad_controller_names_and_parameters():
    with pytest.raises(ValueError, match="valid: no_abs"):
        make_controller("bang_bang")
    with pytest.raises(ValueError, match="target_slip"):
        make_controller("pi_slip", target_slip=0.9)
    with pytest.raises(ValueError, match="a_plus"):
        make_controller("rule_based", a_plus=50.0)
    with pytest.raises(ValueError, match="step_period"):
        make_controller("rule_based", step_period=0)
    with pytest.raises(ValueError, match="reapply_slip < slip_threshold < lock_slip"):
        make_controller("rule_based", lock_slip=0.1)
    with pytest.raises(ValueError, match="step_fraction"):
        make_controller("rule_based", step_fraction=0.0)
    with pytest.raises(ValueError, match="gain"):
        make_controller("extremum_seeking", gain=-1.0)
    with pytest.raises(ValueError, match="slip_min"):
        make_controller("extremum_seeking", slip_min=0.2)


def test_compare_harness_writes_csv_table_and_plots(tmp_path):
    import csv

    from abs_env.core import METRIC_KEYS
    from agents.harness import compare

    out = compare(["no_abs", "pi_slip"], ["srekf"], ["estimated"], ["straight_wet"], seeds=2, out_dir=tmp_path,
                  progress=False)
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4
    assert {"controller", "estimator", "obs_mode", "scenario", "seed", *METRIC_KEYS} <= set(rows[0])
    eff = {r["controller"]: float(r["efficiency"]) for r in rows if r["seed"] == "0"}
    assert eff["pi_slip"] > eff["no_abs"]
    assert "| pi_slip | srekf | estimated |" in (out / "results.md").read_text()
    for name in ("efficiency.png", "traces.png"):
        assert (out / name).stat().st_size > 1000
    with pytest.raises(ValueError, match="valid"):
        compare(["bang_bang"], ["srekf"], ["estimated"], ["straight_wet"], seeds=1, out_dir=tmp_path)


def test_slip_controllers_do_not_lock_on_ice_estimator_fed():
    """On ice every braked tyre is saturated, so the speed estimate would dead-reckon for the
    whole 28 s stop; the speed probe keeps it anchored, and the slip loops hand over to the
    driver only at 2 m/s: no wheel locks above 3 m/s (SPEC §8), the issue-5 limit being 0.1 s."""
    from agents.harness import run_cell

    for name in ("pi_slip", "extremum_seeking"):
        rows, _ = run_cell(name, "srekf", "estimated", "straight_ice", range(3))
        assert max(r["lock_time"] for r in rows) <= 0.1, name


def test_rule_based_abs_does_not_lock_on_ice_estimator_fed():
    """On ice a released wheel spins up at only a few m/s² and an over-braked one decelerates
    slower than -a: the friction-scaled reference ramp and steps, the support points, the lock
    guard and the re-apply slip keep every wheel unlocked above 3 m/s (SPEC §8) to the stop."""
    from agents.harness import run_cell

    rows, _ = run_cell("rule_based", "srekf", "estimated", "straight_ice", range(3))
    assert max(r["lock_time"] for r in rows) <= 0.1
    assert all(r["stopped"] == 1.0 for r in rows)


def test_rule_based_reference_speed_follows_free_rolling_wheels_down():
    """A reference above the car (all wheels released, rolling at the measured ax) is pulled down
    to the wheels by support points instead of ramping at the small measured deceleration."""
    controller = make_controller("rule_based")
    speed = 20.0
    for k in range(30):
        speed -= 0.2 * 0.01
        v_ref = controller._reference_speed(np.full(4, speed), -0.2)
        if k == 0:
            controller.v_ref = 22.0  # 2 m/s too high
    assert abs(v_ref - speed) < 0.01


@pytest.mark.parametrize("scenario", ["straight_dry", "straight_wet"])
def test_pi_slip_does_not_lock_with_a_payload_estimator_fed(scenario):
    """The estimator knows only the nominal mass: with the ``random`` scenario's largest payload
    (300 kg) the wheel dynamics give forces too large for it, so unless the ``ax`` measurement
    keeps the force sum at the measured deceleration the dead-reckoned speed falls faster than the
    car and the slip loop, fed a low estimate, over-brakes (0.19 s of lock on wet asphalt with the
    earlier, looser ``sigma_ax`` of 0.1 m/s²)."""
    loaded = dataclasses.replace(REGISTRY[scenario], payload=300.0)
    m = _episode(make_controller("pi_slip"), loaded)
    assert m["stopped"] == 1.0
    assert m["lock_time"] <= 0.1


def test_speed_probe_runs_on_medium_friction_with_a_payload():
    """Wet cobblestone (μ 0.38) brakes at about 3.7 m/s²: with 300 kg the estimator does not know
    of, its dead-reckoned speed drifts over the 8 s stop, and with the probe limited to below
    3 m/s² the estimator-fed PI locked 0.27–0.34 s near the end (four noise seeds)."""
    road = FrictionMap.mu_jump("dry_concrete", "wet_cobblestone", 10.0)
    loaded = Scenario("cobblestone_payload", "", 30.0, road, duration=13.0, payload=300.0)
    m = _episode(make_controller("pi_slip"), loaded)
    assert m["stopped"] == 1.0
    assert m["lock_time"] <= 0.1
