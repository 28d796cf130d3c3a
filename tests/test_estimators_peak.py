"""Peak friction and mass of the default estimator (``estimators.peak_friction``) in the environment."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import abs_env
from abs_env.scenarios import REGISTRY
from agents.controllers import make_controller
from estimators.peak_friction import BOUND, PeakFriction, PeakFrictionParams


def _stop(scenario, seconds: float, seed: int = 0, estimator: str = "srekf", **faults) -> list[tuple[dict, dict]]:
    """(estimate, truth) of every step of an estimator-fed ``pi_slip`` stop, for ``seconds`` s."""
    env = gym.make(abs_env.ENV_ID, scenario=scenario, estimator=estimator, sensor_faults=faults or None)
    agent = make_controller("pi_slip")
    obs, info = env.reset(seed=seed)
    out = [(info["estimate"], info["true"])]
    while float(info["true"]["t"]) < seconds - 1e-9:
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        out.append((info["estimate"], info["true"]))
        if terminated or truncated:
            break
    env.close()
    return out


@pytest.mark.parametrize("scenario, tol", [("straight_dry", 0.1), ("straight_ice", 0.05)])
def test_mu_peak_converges_one_second_after_braking(scenario, tol):
    est, true = _stop(scenario, 1.0)[-1]
    assert np.abs(est["mu_peak"] - true["mu"]).max() <= tol
    assert np.all((est["mu_peak_std"] > 0) & (est["mu_peak_std"] < 3 * tol))  # the rear's load is uncertain on dry
    assert np.all((est["slip_peak"] > 0) & (est["slip_peak"] < 0.3))


def test_prior_before_braking_and_lower_bound():
    run = _stop("straight_wet", 0.6)
    est0 = run[0][0]
    assert np.allclose(est0["mu_peak"], 1.0) and np.all(est0["mu_peak_std"] >= 0.5)
    for est, true in run[1:]:  # never below the friction in use (the truth's, less the estimate's own noise)
        used = np.abs(true["Fx"]) / true["Fz"]
        assert np.all(est["mu_peak"] >= used - 0.1)


def test_mu_peak_follows_a_friction_jump():
    run = _stop("mu_jump_high_low", 4.0)
    mu = np.array([t["mu"] for _, t in run])
    times = np.array([float(t["t"]) for _, t in run])
    jump = max(times[np.flatnonzero(mu[:, i] < 0.5)[0]] for i in range(4))  # the last wheel on snow
    k = int(np.searchsorted(times, jump + 1.0))
    assert np.abs(run[k][0]["mu_peak"] - mu[k]).max() <= 0.05


def test_lower_bound_holds_below_the_peak():
    """Light braking, far below the peak: no sample moves the estimate but the lower bound."""
    pf = PeakFriction(1, 0.01, params=PeakFrictionParams(mu_prior=0.2, mu_prior_std=0.1))
    ax, vx, Rw = -3.0, 25.0, pf.vehicle.Rw
    omega = np.full(4, vx / Rw * 0.99)
    for k in range(100):
        y = np.array([[ax, 0.0, 0.0, *(omega + k * 0.01 * ax / Rw)]])
        out = pf.step(np.full((1, 4), 300.0), y, np.ones((1, 7), bool), np.full((1, 4), 0.01),
                      np.full((1, 4), 0.002), np.array([vx + k * 0.01 * ax]))
    bound = pf.state[0, BOUND:BOUND + 4]
    assert np.all(bound > 0.2) and np.all(out["mu_peak"][0] >= bound)
    assert np.allclose(out["mu_peak"][0], bound)  # unsaturated: the prior (0.2) lifted to the bound


def test_finite_for_any_input():
    pf = PeakFriction(3, 0.01)
    used = np.ones((3, 7), bool)
    for bad in (np.nan, np.inf, -np.inf, 1e300, -1e300):
        y = np.full((3, 7), 10.0)
        y[1, 3], y[2, 0] = bad, bad
        out = pf.step(np.full((3, 4), bad), y, used, np.full((3, 4), 0.1), np.full((3, 4), bad), np.full(3, 20.0))
        assert all(np.isfinite(v).all() for v in out.values())


def test_finite_with_huge_spikes():
    run = _stop("straight_wet", 1.5, spike=0.05, spike_size=100.0)
    for est, _ in run:
        assert np.isfinite(est["mu_peak"]).all() and np.isfinite(est["mass"])
    assert np.abs(run[-1][0]["mu_peak"] - run[-1][1]["mu"]).max() <= 0.1


@pytest.mark.parametrize("scenario", ["straight_dry", "straight_snow"])
def test_mass_within_ten_percent_with_a_payload(scenario):
    est, _ = _stop(dataclasses.replace(REGISTRY[scenario], payload=300.0), 1.0)[-1]
    assert abs(est["mass"] / (1301.0 + 300.0) - 1.0) <= 0.1
    assert 0.0 < est["mass_std"] < 200.0


def test_other_estimators_report_nan():
    est, _ = _stop("straight_dry", 0.05, estimator="srekf_paper")[-1]
    assert est["mu_peak"].shape == (4,) and np.isnan(est["mu_peak"]).all() and np.isnan(est["mass"])


def test_parameters_are_checked():
    with pytest.raises(ValueError, match="mu_prior"):
        PeakFrictionParams(mu_prior=-1.0)
    with pytest.raises(ValueError, match="num_vehicles"):
        PeakFriction(0, 0.01)
    with pytest.raises(ValueError, match="dt"):
        PeakFriction(1, 0.0)
