"""The default estimator in closed loop on low friction: the speed estimate must stay bounded.

On snow and ice a braked tyre runs at large slip for a small force, so the linear slip-stiffness
relation of the velocity link does not hold there; with every wheel braked no wheel anchors the
speed and the estimate is dead reckoning from ax. Its error is then bounded by the accelerometer
bias (SPEC §4: bias σ = 0.02 m/s², constant per episode) integrated over time: |e(t)| ≤ 3 σ_b t
plus a settling allowance. A link that keeps pulling the speed towards the wheel speeds, or a
locked wheel that drags the estimate below zero, breaks that envelope.
"""

import gymnasium as gym
import numpy as np
import pytest

import abs_env
from abs_env.sensors import SensorConfig
from agents.controllers import make_controller

BIAS = SensorConfig().accel_bias_sigma  # m/s²
ALLOWANCE = 0.3  # m/s: initial-speed uncertainty plus noise, before the bias dominates


def _speed_errors(scenario: str, controller: str, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    env = gym.make(abs_env.ENV_ID, scenario=scenario)
    agent = make_controller(controller)
    obs, info = env.reset(seed=seed)
    t, vx, vx_hat = [], [], []
    while True:
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        t.append(info["true"]["t"])
        vx.append(info["true"]["vx"])
        vx_hat.append(info["estimate"]["vx"])
        if terminated or truncated:
            return np.array(t), np.array(vx), np.array(vx_hat)


@pytest.mark.parametrize("scenario", ["straight_snow", "straight_ice"])
@pytest.mark.parametrize("controller", ["no_abs", "pi_slip"])
def test_speed_estimate_stays_inside_the_dead_reckoning_envelope(scenario, controller):
    t, vx, vx_hat = _speed_errors(scenario, controller, seed=0)
    moving = vx > 1.0
    bound = ALLOWANCE + 3.0 * BIAS * t[moving]
    error = np.abs(vx_hat[moving] - vx[moving])
    worst = int(np.argmax(error - bound))
    assert (vx_hat >= -1e-9).all(), f"negative speed estimate {vx_hat.min():.2f} m/s"
    assert (error <= bound).all(), (
        f"{scenario}/{controller}: |vx_hat - vx| = {error[worst]:.2f} m/s at t = {t[moving][worst]:.2f} s "
        f"exceeds the dead-reckoning envelope {bound[worst]:.2f} m/s")
