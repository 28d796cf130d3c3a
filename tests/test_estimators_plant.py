"""The estimators against the 16-DOF truth plant with the default sensors (issue acceptance numbers)."""

import gymnasium as gym
import numpy as np
import pytest

import abs_env
import estimators as E
from abs_env import paper


def test_observable_variant_bounds_velocity_error_on_a_long_stop():
    observable = paper.long_stop_errors("srekf")
    dead_reckoning = paper.long_stop_errors("srekf_paper")
    assert observable["duration [s]"] >= 15.0
    assert observable["max abs vx error [m/s]"] <= 0.3
    # the paper's measurement set leaves vx unobservable: its error grows through the stop
    assert dead_reckoning["max abs vx error [m/s]"] > 3 * observable["max abs vx error [m/s]"]


def test_locked_wheel_stop_keeps_speed_and_forces():
    """Full braking without ABS on wet asphalt: every wheel locks for ~3 s. A held wheel's
    equation carries no force information (its brake torque is unknown), so the forces come
    from ax, ay, r; the speed stays anchored (before held wheels were modelled: 12 m/s RMSE)."""
    env = gym.make(abs_env.ENV_ID, scenario="straight_wet")
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(np.ones(4, dtype=np.float32))
        if terminated or truncated:
            break
    m = info["episode_metrics"]
    assert m["lock_time"] > 2.0
    assert m["vx_rmse"] < 0.15 and m["Fx_rmse"] < 500.0, (m["vx_rmse"], m["Fx_rmse"])
    assert m["nees_mean"] < 3.0


@pytest.mark.slow
def test_accuracy_on_the_paper_manoeuvre():
    rows = [paper.accuracy(paper.estimator_run("srekf", seed)) for seed in range(3)]
    mean = {k: np.mean([r[k] for r in rows]) for k in rows[0]}
    assert mean["vx RMSE [m/s]"] <= 0.15
    assert mean["Fyf [% of peak]"] <= 15.0 and mean["Fyr [% of peak]"] <= 15.0
    # Fx within 8 % of its peak on every wheel, the rear wheels locked from 1.7 to 2.0 s
    for w in ("fl", "fr", "rl", "rr"):
        assert mean[f"Fx {w} [% of peak]"] <= 8.0, w


@pytest.mark.parametrize("scenario", ["paper", "long stop"])
def test_float32_estimator_follows_float64_on_the_plant(scenario):
    """Test 4 end to end: a float32 SquareRootEKF fed the measurements of the float64 one in the
    environment (the paper manoeuvre, its rear wheels locked for 0.3 s; the 17 s ABS-like stop on
    snow) keeps valid factors and stays within 1e-2 of the float64 std of every state at every
    step. Bound: float32 round-off (6e-8 relative) times the largest state-to-std ratio (≈ 500,
    vx) over a filter memory of some 50 steps (τ / T) gives ≈ 5e-4 σ, a twentieth of it."""
    env = gym.make(abs_env.ENV_ID, scenario="paper" if scenario == "paper" else paper.long_stop_scenario(),
                   estimator="srekf")
    env.reset(seed=0)
    est = env.unwrapped.core.estimator.estimator
    x, S = est.x[0], est.S[0]
    twin = E.SquareRootEKF(variant=est.variant, dtype=np.float32)
    twin.reset(vx0=x[0], vy0=x[1], r0=x[2], omega0=x[3:7], Fx0=x[7:11], Fyf0=x[11], Fyr0=x[12], std0=np.diag(S))
    step64, worst = est.step, []

    def both(brake_torque, y, steer):
        results = step64(brake_torque, y, steer)
        twin.step(brake_torque, y, steer)
        S32 = twin.S[0]
        assert S32.dtype == np.float32 and np.all(np.isfinite(S32))
        assert np.all(np.diag(S32) > 0) and not np.any(np.tril(S32, -1))
        worst.append(np.max(np.abs(twin.x[0] - est.x[0]) / np.sqrt(np.diag(est.P[0]))))
        return results

    est.step = both
    while True:
        *_, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
        if terminated or truncated:
            break
    assert len(worst) >= (300 if scenario == "paper" else 1500)
    assert max(worst) < 1e-2, max(worst)
