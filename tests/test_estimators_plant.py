"""The estimators against the 16-DOF truth plant with the default sensors (issue acceptance numbers)."""

import gymnasium as gym
import numpy as np
import pytest

import abs_env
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
