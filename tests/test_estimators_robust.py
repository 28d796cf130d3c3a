"""Sensor screening, fault isolation and standstill of the default estimator (estimators.guard).

The paper variant keeps the paper's algorithm: no screening, a non-finite input is a ValueError.
"""

import gymnasium as gym
import numpy as np
import pytest

import abs_env
import estimators as E
from estimators import flops, guard
from agents.controllers import make_controller

Y0 = np.array([-6.0, 0.0, 0.0, 57.0, 57.0, 57.0, 57.0])  # m/s², m/s², rad/s, rad/s ×4
TB = np.full(4, 1200.0)  # N m


def _run(est, steps, spike_at=None, spike=None, seed=0, y0=Y0, steer=0.0, tb=TB):
    """Step ``est`` (one vehicle) on noisy measurements of a steady stop; the sample ``spike_at``
    replaced by ``spike`` (7,). Returns the estimator's last outputs."""
    rng = np.random.default_rng(seed)
    out = None
    for k in range(steps):
        y = y0 + rng.normal(0.0, [0.05, 0.05, 0.005, 0.1, 0.1, 0.1, 0.1])
        if y0[3] > 0.0:
            y[3:] -= k * 0.19  # the wheels decelerate with the car (−6 m/s² / Rw)
        if k == spike_at:
            y = spike
        out = est.step(tb[None], y[None], np.array([steer]))
    return out


def _fresh(**kw):
    est = E.SquareRootEKF(**kw)
    est.reset(vx0=Y0[3] * 0.33 / (1 - 0.1), omega0=Y0[3:])
    return est


def test_gate_rejects_a_spike_and_counts_it():
    clean, spiked = _fresh(), _fresh()
    a = _run(clean, 60)
    y = Y0.copy()
    y[3] += 100.0  # 1000 sensor σ on omega_fl
    b = _run(spiked, 60, spike_at=30, spike=y)
    assert spiked.rejected[0] >= clean.rejected[0] + 1
    assert abs(b["vx"][0] - a["vx"][0]) < 0.05 and abs(b["omega"][0, 0] - a["omega"][0, 0]) < 0.5
    assert spiked.sensor_ok.all()  # one spike is no fault


@pytest.mark.parametrize("bad", [1e300, -1e300, np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("channel", [0, 2, 3, "steer", "brake"])
def test_any_sample_leaves_the_state_finite_and_is_counted(bad, channel):
    est = _fresh(num_vehicles=2)
    Tb, y, d = np.tile(TB, (2, 1)), np.tile(Y0, (2, 1)), np.zeros(2)
    y[:, 3:] += np.array([[0.1, -0.1, 0.05, 0.0]])  # not all repeats
    est.step(Tb, y, d)
    before = est.rejected.copy()
    if channel == "steer":
        d = np.array([bad, 0.0])
    elif channel == "brake":
        Tb = Tb.copy()
        Tb[0, 1] = bad
    else:
        y = y.copy()
        y[0, channel] = bad
    out = est.step(Tb, y + 0.01, d)
    for _ in range(3):
        out = est.step(Tb, y + np.random.default_rng(1).normal(0, 0.05, y.shape), np.zeros(2))
    assert np.isfinite(est.x).all() and np.isfinite(est.S).all()
    assert all(np.isfinite(v).all() for k, v in out.items() if k != "std")
    counted = est.rejected - before
    assert counted[0] >= counted[1] + 1  # vehicle 1 has the same samples without the bad one


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_lane_blocks_screen_like_one_vehicle(dtype):
    """A batch in lane blocks gates as one vehicle at a time does (a spike on vehicle 3)."""
    rng = np.random.default_rng(2)
    N = 9
    one = [E.SquareRootEKF(dtype=dtype) for _ in range(N)]
    many = E.SquareRootEKF(num_vehicles=N, dtype=dtype)
    for e in one:
        e.reset(vx0=19.0)
    many.reset(vx0=19.0)
    for k in range(20):
        y = np.tile(Y0, (N, 1)) + rng.normal(0, 0.05, (N, 7))
        if k == 10:
            y[3, 4] = 300.0
        many.step(np.tile(TB, (N, 1)), y, np.zeros(N))
        for v, e in enumerate(one):
            e.step(TB[None], y[v:v + 1], np.zeros(1))
    np.testing.assert_array_equal(many.rejected, [e.rejected[0] for e in one])
    tol = 1e-9 if dtype == np.float64 else 1e-3
    np.testing.assert_allclose(many.x, np.vstack([e.x for e in one]), rtol=tol, atol=tol)


@pytest.mark.parametrize("steer", [0.0, 0.05, -0.3])
def test_no_invented_forces_at_standstill(steer):
    """At rest with the brakes held (steered or not) the estimate carries no tyre force."""
    est = E.SquareRootEKF()
    est.reset(vx0=0.0)
    rest = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    out = _run(est, 300, y0=rest, steer=steer, tb=np.full(4, 1000.0))
    assert np.abs(out["Fx"]).max() < 400.0, out["Fx"]  # before: up to 8 kN at δ = -0.3 rad
    assert abs(out["Fyf"][0]) < 400.0 and abs(out["Fyr"][0]) < 400.0, (out["Fyf"], out["Fyr"])


def test_stuck_wheel_speed_is_flagged_and_the_car_stops_without_lock():
    """omega_fl frozen from 1 s on wet asphalt, estimator-fed pi_slip (issue 23's case)."""
    env = gym.make(abs_env.ENV_ID, scenario="straight_wet", sensor_faults={"stuck": ("omega_fl",), "stuck_time": 1.0})
    agent = make_controller("pi_slip")
    obs, info = env.reset(seed=0)
    assert info["estimate"]["sensor_ok"].shape == (12,) and info["estimate"]["sensor_ok"].all()
    flagged = None
    while True:
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        ok, t = info["estimate"]["sensor_ok"], float(info["true"]["t"])
        if flagged is None and not ok[3]:
            flagged = t
        if terminated or truncated:
            break
    m = info["episode_metrics"]
    assert flagged is not None and 1.0 <= flagged <= 1.3, flagged
    assert ok[[0, 1, 2, 4, 5, 6, 7, 8, 9, 10, 11]].all()  # only the stuck channel
    assert terminated and m["lock_time"] <= 0.1 and m["vx_rmse"] <= 0.25, m
    assert info["estimate"]["rejected"] > 0
    assert 0.1 < m["nis_ratio"] < 2.0 and np.isfinite(m["nis_ratio"])


def test_paper_variant_is_the_papers_algorithm():
    """No screening: all channels ok, nothing rejected, every row used, a NaN still raises, and
    the counted flops are those of the paper's step."""
    est = E.SquareRootEKF(variant="paper")
    est.reset(vx0=19.0)
    y = Y0.copy()
    y[3] += 100.0  # a spike goes in as it is
    est.step(TB[None], y[None], np.zeros(1))
    assert est.sensor_ok.all() and est.rejected[0] == 0 and est.channels_used[0] == 7
    with pytest.raises(ValueError, match="y contains NaN"):
        est.step(TB[None], np.full((1, 7), np.nan), np.zeros(1))
    assert flops.count_srekf_step("paper")["total"] == 10_111
    assert flops.count_sqrt_step("literal")["total"] == 38_820


def test_guard_parameters_are_checked():
    with pytest.raises(ValueError, match="gate_sigma"):
        E.EstimatorParams(gate_sigma=0.0)
    with pytest.raises(ValueError, match="fault_samples"):
        E.EstimatorParams(fault_samples=float("nan"))
    assert len(guard.CHANNELS) == 12


@pytest.mark.parametrize("argv, word", [(["--first-seed", "-1"], "--first-seed"), (["--seeds", "0"], "--seeds")])
def test_the_robustness_command_refuses_bad_seeds_by_name(argv, word, capsys):
    from estimators import robustness

    with pytest.raises(SystemExit):
        robustness.main(argv)
    assert word in capsys.readouterr().err
