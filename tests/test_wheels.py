"""The wheel-shared learning set-up (abs_env.wheels): wheel views, per-wheel rewards, the agent."""

import numpy as np
import pytest

from abs_env import observation as O
from abs_env import wheels as W
from abs_env.sb3 import ABSVecEnv


def _obs(seed=0, n=3):
    return np.random.default_rng(seed).normal(size=(n, O.OBS_SIZE_V1)).astype(np.float32)


def test_a_wheel_view_holds_its_own_entries_its_axle_partner_and_the_mirrored_car():
    obs = _obs()
    views = W.wheel_observations(obs)
    assert views.shape == (3, 4, W.WHEEL_OBS_SIZE) and views.dtype == np.float32
    for i, partner, side, axle in zip(range(4), (1, 0, 3, 2), (1, -1, 1, -1), (1, 1, -1, -1)):
        own = [obs[:, O.SLICES_V1[name]][:, i] for name in W.OWN_FIELDS]
        np.testing.assert_array_equal(views[:, i, : len(W.OWN_FIELDS)], np.stack(own, axis=1))
        k = len(W.OWN_FIELDS)
        np.testing.assert_array_equal(views[:, i, k], obs[:, O.SLICES_V1["slip"]][:, partner])
        k += len(W.PARTNER_FIELDS)
        for j, name in enumerate(O.GLOBAL_FIELDS):
            sign = side if name in W.MIRRORED else 1
            np.testing.assert_array_equal(views[:, i, k + j], sign * obs[:, O.SLICES_V1[name]])
        assert (views[:, i, -1] == axle).all()
    np.testing.assert_array_equal(W.wheel_observations(obs[1]), views[1])


def test_the_mirror_gives_a_left_wheel_in_a_left_turn_the_view_of_a_right_wheel_in_a_right_turn():
    obs = _obs(1, 1)[0]
    mirrored = obs.copy()
    for name in O.WHEEL_FIELDS + O.V1_FIELDS:  # swap left and right wheels
        mirrored[O.SLICES_V1[name]] = obs[O.SLICES_V1[name]][[1, 0, 3, 2]]
    for name in W.MIRRORED:  # and negate the lateral quantities
        mirrored[O.SLICES_V1[name]] = -obs[O.SLICES_V1[name]]
    np.testing.assert_array_equal(W.wheel_observations(mirrored)[[1, 0, 3, 2]], W.wheel_observations(obs))


@pytest.mark.parametrize("bad", [np.zeros(O.OBS_SIZE), np.zeros((2, 2, O.OBS_SIZE_V1)), np.float32(1.0)])
def test_a_wheel_view_needs_an_abs_v1_observation(bad):
    with pytest.raises(ValueError, match="ABS-v1 observation"):
        W.wheel_observations(bad)


def test_the_four_wheel_rewards_average_to_the_vehicle_reward_and_end_together():
    wheels, vehicles = W.WheelVecEnv(2, scenario="split_mu"), ABSVecEnv(2, interface="v1", scenario="split_mu")
    wheels.core.step_limit = vehicles.core.step_limit = 60  # truncate after 60 steps
    wheels.seed(7), vehicles.seed(7)
    obs_w, obs_v = wheels.reset(), vehicles.reset()
    np.testing.assert_array_equal(obs_w, W.wheel_observations(obs_v).reshape(8, -1))
    rng = np.random.default_rng(0)
    spread, ended = 0.0, False
    for _ in range(60):
        a = rng.uniform(-1, 1, size=(2, 4)).astype(np.float32)
        obs_w, r_w, d_w, info_w = wheels.step(a.reshape(8, 1))
        obs_v, r_v, d_v, info_v = vehicles.step(W.rate_to_action(obs_v, a))
        np.testing.assert_allclose(r_w.reshape(2, 4).mean(axis=1), r_v, rtol=1e-5, atol=1e-6)
        spread = max(spread, float(np.ptp(r_w.reshape(2, 4), axis=1).max()))
        np.testing.assert_array_equal(d_w, np.repeat(d_v, 4))
        for n in np.flatnonzero(d_v):
            ended = True
            for i in range(4):
                info = info_w[4 * n + i]
                assert info["efficiency"] == info_v[n]["efficiency"]
                np.testing.assert_array_equal(info["terminal_observation"],
                                              W.wheel_observations(info_v[n]["terminal_observation"])[i])
    assert ended and spread > 0.0  # the wheels' own charges differ (random actions lock some wheels)


def test_a_rate_moves_the_last_fraction_of_the_demand_by_up_to_RATE_a_step():
    from abs_env.interface import action_to_fraction, fraction_to_action

    obs = np.zeros((3, O.OBS_SIZE_V1), dtype=np.float32)
    obs[:, O.SLICES_V1["action"]] = fraction_to_action(np.array([[1.0, 0.5, 0.1, 0.0]]))
    rates = np.array([[-1.0, 1.0, 0.0, -0.5], [1.0, -1.0, 2.0, 1.0], [0.0, 0.0, -3.0, 0.5]])
    got = action_to_fraction(W.rate_to_action(obs, rates))
    want = np.clip(np.array([[1.0, 0.5, 0.1, 0.0]]) + W.RATE * np.clip(rates, -1, 1), 0, 1)
    np.testing.assert_allclose(got, want, atol=1e-6)
    with pytest.raises(ValueError, match="one entry per wheel"):
        W.rate_to_action(obs, rates[:, :3])


def test_the_wheel_env_refuses_another_interface_or_action_mode_and_a_wrong_action_count():
    with pytest.raises(ValueError, match="interface must be 'v1'"):
        W.WheelVecEnv(1, interface="v0")
    with pytest.raises(ValueError, match="action_mode must be 'fraction'"):
        W.WheelVecEnv(1, action_mode="valve")
    with pytest.raises(ValueError, match="action_scale must be 'log'"):
        W.WheelVecEnv(1, action_scale="linear")
    env = W.WheelVecEnv(1, scenario="straight_dry")
    env.reset()
    with pytest.raises(ValueError, match="one entry per wheel"):
        env.step(np.zeros(3))


def test_an_agent_applies_a_wheel_shared_policy_to_each_wheel():
    from stable_baselines3 import PPO

    from agents.rl import RLAgent

    env = W.make_wheel_vec_env(1, seed=0, scenario="straight_wet")
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, seed=0, device="cpu")
    agent = RLAgent(model)
    assert agent.wheel_shared and agent.interface == "v1" and agent.env_id == "abs_env/ABS-v1"
    obs = np.clip(_obs(2, 5), -1, 1)
    action, _ = agent.predict(obs)
    assert action.shape == (5, 4)
    per_wheel, _ = model.predict(W.wheel_observations(obs).reshape(20, -1), deterministic=True)
    np.testing.assert_array_equal(action, W.rate_to_action(obs, per_wheel.reshape(5, 4)))
    np.testing.assert_array_equal(agent.predict(obs[3])[0], action[3])


def test_abs_env_train_trains_the_shipped_wheel_shared_section_in_vehicle_steps(tmp_path):
    import csv

    from agents.rl import RLAgent
    from agents.train import load_hyperparams, train

    assert load_hyperparams("ppo")["wheel_shared"] is True
    out = train("ppo", scenario="straight_dry", timesteps=512, num_envs=2, out=tmp_path / "w", eval_freq=512,
                eval_seeds=1, eval_scenarios=("straight_dry",), checkpoint_freq=0, progress=False)
    agent = RLAgent.load(out / "model.zip")
    assert agent.wheel_shared and agent.model.num_timesteps == 4 * 512  # four wheel samples per vehicle step
    rows = list(csv.DictReader((out / "evaluations.csv").open()))
    assert [int(r["timesteps"]) for r in rows] == [512]


def test_wheel_shared_training_refuses_abs_v0_and_imitation(tmp_path):
    import yaml

    from agents.train import load_hyperparams, train

    with pytest.raises(ValueError, match="imitate: a wheel-shared policy"):
        train("ppo", timesteps=8, out=tmp_path / "a", imitate="pi_slip")
    path = tmp_path / "h.yml"
    path.write_text(yaml.safe_dump({"abs_env/ABS-v0": {**load_hyperparams("ppo", env_id="abs_env/ABS-v0"),
                                                       "wheel_shared": True}}))
    with pytest.raises(ValueError, match="wheel_shared: true .only for abs_env/ABS-v1"):
        train("ppo", timesteps=8, out=tmp_path / "b", hyperparams=path, env_id="abs_env/ABS-v0")
