"""Per-vehicle resets of every estimator (used by the environment's autoreset)."""

import numpy as np
import pytest

import estimators

CLASSES = [estimators.SquareRootEKF, estimators.FilterpyEKF, estimators.FilterpyUKF, estimators.ReferenceVelocity]


@pytest.mark.parametrize("cls", CLASSES)
def test_partial_reset_leaves_the_other_vehicles_alone(cls):
    est = cls(num_vehicles=3)
    est.reset(vx0=20.0)
    y = np.tile([-3.0, 0.0, 0.0, 58.0, 58.0, 57.0, 57.0], (3, 1))
    for _ in range(5):
        out = est.step(np.full((3, 4), 500.0), y, np.zeros(3))
    before = {k: np.array(v) for k, v in out.items() if k in ("vx", "Fx")}
    est.reset(vx0=np.array([5.0]), omega0=np.full((1, 4), 5.0 / 0.33), indices=[1])
    fresh = cls(num_vehicles=3)
    fresh.reset(vx0=20.0)
    for _ in range(5):
        fresh.step(np.full((3, 4), 500.0), y, np.zeros(3))
    a = est.step(np.full((3, 4), 500.0), y, np.zeros(3))
    b = fresh.step(np.full((3, 4), 500.0), y, np.zeros(3))
    for k in ("vx", "Fx"):
        assert np.array_equal(np.asarray(a[k])[[0, 2]], np.asarray(b[k])[[0, 2]]), k
    assert not np.allclose(np.asarray(a["vx"])[1], np.asarray(b["vx"])[1])
    assert before["vx"].shape == (3,)
    with pytest.raises(ValueError, match="indices"):
        est.reset(vx0=1.0, indices=[7])


@pytest.mark.parametrize("estimator", ["srekf", "ekf", "wheel_speed"])
def test_an_environment_reset_on_a_circle_starts_the_estimate_at_the_gyro_yaw_rate(estimator):
    """braking_in_turn starts on a 100 m circle at 20 m/s (r = 0.2 rad/s): the reset observation's
    yaw rate is the gyro's first sample, the one a measured observation shows, not 0."""
    import gymnasium as gym

    import abs_env

    seen = {}
    for mode in ("estimated", "measured"):
        env = gym.make("abs_env/ABS-v1", scenario="braking_in_turn", obs_mode=mode, estimator=estimator)
        obs, info = env.reset(seed=3)
        seen[mode] = float(abs_env.decode_obs(obs)["r"])
    assert seen["estimated"] == pytest.approx(seen["measured"], abs=1e-6)
    assert seen["estimated"] == pytest.approx(0.2, abs=0.02)  # gyro noise 0.005 rad/s, bias 0.002 rad/s
