"""abs_env/ABS-v1: the learning interface (docs/env_card.md) on the shared core, beside an unchanged ABS-v0."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import abs_env
from abs_env import interface as I
from abs_env import observation as O
from abs_env.scenarios import REGISTRY, BrakeDemand, Scenario, max_duration

V0, V1 = abs_env.ENV_ID, abs_env.ENV_ID_V1
SHORT = Scenario("short", "0.5 s of braking at 20 m/s on wet asphalt", 20.0, "wet_asphalt", duration=0.5,
                 brake=BrakeDemand(level=800.0, ramp=0.05))


def _episode(env, policy, seed=0):
    """(observations, rewards, last info) of one episode; policy(obs, env) -> action."""
    obs, info = env.reset(seed=seed)
    out, rewards = [obs], []
    while True:
        obs, r, term, trunc, info = env.step(policy(obs, env))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            return np.array(out), np.array(rewards), info


def _neutral(obs, env):
    return np.full(4, I.NEUTRAL_ACTION, dtype=np.float32)


def test_registration_keeps_v0_and_adds_v1():
    v0, v1 = gym.spec(V0), gym.spec(V1)
    assert (v0.entry_point, v0.vector_entry_point, v0.max_episode_steps) == (
        "abs_env.env:ABSEnv", "abs_env.vector:ABSVectorEnv", None)
    assert (v1.entry_point, v1.vector_entry_point) == ("abs_env.env:make_v1", "abs_env.vector:ABSVectorEnvV1")
    env0, env1 = gym.make(V0), gym.make(V1)
    assert env0.observation_space.shape == (O.OBS_SIZE,) and env0.unwrapped.metadata["render_fps"] == 25
    assert env1.observation_space.shape == (O.OBS_SIZE_V1,) and env1.unwrapped.core.action_mode == "fraction"
    assert type(gym.make_vec(V1, num_envs=2).unwrapped).__name__ == "ABSVectorEnvV1"


@pytest.mark.parametrize("kwargs", [dict(scenario="straight_dry"),
                                    dict(scenario="random", obs_mode="true", action_scale="linear"),
                                    dict(scenario="split_mu", obs_mode="measured", action_mode="valve")])
def test_gymnasium_and_sb3_checkers_pass(kwargs):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(V1, **kwargs)
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(env.unwrapped, warn=False)


def test_the_neutral_action_is_the_stop_without_abs_of_v0():
    """a = +1 passes the driver's demand: the same stop as v0's full-scale action, bit for bit."""
    obs1, _, info1 = _episode(gym.make(V1, scenario="straight_wet"), _neutral, seed=3)
    obs0, _, info0 = _episode(gym.make(V0, scenario="straight_wet"), lambda o, e: np.ones(4, dtype=np.float32), seed=3)
    assert np.array_equal(obs1[:, : O.OBS_SIZE], obs0)
    for key in ("stopping_distance", "efficiency", "lock_time", "heading_change"):
        assert info1[key] == info0[key], key
    assert info1["lock_time"] > 1.0  # no ABS: the wheels lock
    assert np.all(abs_env.decode_obs(obs1)["action"] == 1.0)


def test_action_scale_maps_and_commands():
    f0 = 1.0 / (1.0 + math.sqrt(I.LOG_RANGE))
    assert I.action_to_fraction([-1.0, 0.0, 1.0, 7.0]) == pytest.approx([0.0, f0, 1.0, 1.0])
    assert I.action_to_fraction([-1.0, 0.0, 1.0], "linear") == pytest.approx([0.0, 0.5, 1.0])
    f = np.linspace(0.0, 1.0, 11)
    for scale in I.ACTION_SCALES:
        assert I.action_to_fraction(I.fraction_to_action(f, scale), scale) == pytest.approx(f, abs=1e-12)
    # the torque that holds a wheel on ice (2 % of full demand) takes 3.4 x more of the range than linearly
    ice = [I.fraction_to_action(x) for x in (0.016, 0.024)]
    assert (ice[1] - ice[0]) > 3.0 * (I.fraction_to_action(0.024, "linear") - I.fraction_to_action(0.016, "linear"))
    for scale in I.ACTION_SCALES:
        env = gym.make(V1, scenario="straight_dry", action_scale=scale)
        env.reset(seed=0)
        core = env.unwrapped.core
        a = np.array([-1.0, -0.3, 0.4, 1.0], dtype=np.float32)
        for _ in range(20):  # past the demand ramp
            demand = core._demand[0].copy()
            env.step(a)
            assert core._command[0] == pytest.approx(demand * I.action_to_fraction(a, scale), rel=1e-12)
        assert demand.min() > 0
    with pytest.raises(ValueError, match="action_scale"):
        I.action_to_fraction(0.0, "cubic")


def test_torque_to_action_adapter_replays_a_v0_controller():
    a = I.torque_to_action([0.0, 250.0, 900.0, 3000.0], [1000.0, 1000.0, 0.0, 1000.0])
    assert I.action_to_fraction(a) == pytest.approx([0.0, 0.25, 1.0, 1.0], abs=1e-6)


def test_the_return_ranks_a_shorter_stop_higher():
    """pi_slip (through the torque adapter) stops shorter than no ABS and than a constant 30 % of the
    demand, and its return is the highest of the three."""
    from agents.controllers import make_controller

    def adapter(controller):
        def act(obs, env):
            d = abs_env.decode_obs(obs)
            return I.torque_to_action(controller.act(d), d["demand"])
        return act

    runs = {name: _episode(gym.make(V1, scenario="straight_wet"), policy, seed=1)
            for name, policy in (("pi_slip", adapter(make_controller("pi_slip"))), ("no_abs", _neutral),
                                 ("partial", lambda o, e: np.full(4, I.fraction_to_action(0.3), dtype=np.float32)))}
    ret = {k: r.sum() for k, (_, r, _) in runs.items()}
    dist = {k: info["stopping_distance"] for k, (_, _, info) in runs.items()}
    assert dist["pi_slip"] < min(dist["no_abs"], dist["partial"])
    assert ret["pi_slip"] > max(ret["no_abs"], ret["partial"])
    assert runs["pi_slip"][2]["efficiency"] > 0.95 and runs["pi_slip"][2]["unstable"] == 0.0


def test_max_episode_steps_and_render_fps():
    env = gym.make(V1, scenario="straight_wet")
    assert env.spec.max_episode_steps == round(REGISTRY["straight_wet"].duration / 0.01)
    assert env.unwrapped.metadata["render_fps"] == 100.0
    env = gym.make(V1, scenario="random", control_dt=0.02)
    assert env.spec.max_episode_steps == round(max_duration(REGISTRY["random"]) / 0.02)
    assert env.unwrapped.metadata["render_fps"] == 50.0
    # the environment truncates at the scenario's own duration, TimeLimit at the same step
    _, rewards, info = _episode(gym.make(V1, scenario=SHORT), _neutral)
    assert len(rewards) == 50 and info["stopped"] == 0.0 and "episode_metrics" in info
    venv = gym.make_vec(V1, num_envs=2, scenario="straight_dry", max_episode_steps=5)
    venv.reset(seed=0)
    for step in range(5):
        _, _, term, trunc, infos = venv.step(np.ones((2, 4), dtype=np.float32))
    assert trunc.all() and not term.any() and infos["_episode_metrics"].all()


def test_an_unfinished_stop_is_charged_the_rest_of_it():
    _, rewards, info = _episode(gym.make(V1, scenario=SHORT, obs_mode="true"), _neutral)
    mu = abs_env.road.SURFACES["wet_asphalt"]
    rest = info["true"]["vx"] ** 2 / (2 * mu * 9.81) / info["ideal_distance"]
    assert rewards[-1] - rewards[-2] == pytest.approx(-rest, rel=0.05)


def test_reset_options_are_rejected_and_the_scenario_is_described():
    env = gym.make(V1, scenario="random")
    for options in (None, {}):
        env.reset(seed=0, options=options)
    for bad in ({"scenario": "straight_dry"}, {"x": 1}):
        with pytest.raises(ValueError, match="unknown options"):
            env.reset(seed=0, options=bad)
    with pytest.raises(ValueError, match="unknown options"):
        gym.make_vec(V1, num_envs=2).reset(seed=0, options={"scenario": "straight_dry"})
    _, info = env.reset(seed=12)  # a curved start on ice
    s = env.unwrapped.core.scenarios[0]
    sc = info["scenario"]
    assert sc["name"] == "random" and sc["turn_radius"] == s.turn_radius and sc["road"].startswith("ice")
    assert (sc["speed"], sc["payload"], sc["noise_scale"]) == (s.speed, s.payload, s.noise_scale)
    _, info = gym.make(V1, scenario="mu_jump_high_low").reset(seed=0)
    assert info["scenario"]["road"] == "dry_asphalt; snow where x >= 20 m" and info["scenario"]["turn_radius"] == math.inf


def test_same_seed_same_episode_different_seed_different_noise():
    env = gym.make(V1, scenario="random")
    actions = np.random.default_rng(0).uniform(-1, 1, (100, 4)).astype(np.float32)

    def run(seed):
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            rows.append(np.append(obs, r))
            if term or trunc:
                break
        return rows

    a, b, c = run(5), run(5), run(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b)) and len(a) == len(b)
    assert not np.array_equal(a[1], c[1])


def test_vector_env_equals_single_envs_with_autoreset_and_scenario_infos():
    n = 3
    kwargs = dict(scenario=SHORT)
    venv = gym.make_vec(V1, num_envs=n, **kwargs)
    singles = [gym.make(V1, **kwargs) for _ in range(n)]
    vobs, vinfo = venv.reset(seed=[4, 8, 15])
    starts = [env.reset(seed=s) for env, s in zip(singles, (4, 8, 15))]
    assert np.array_equal(vobs, np.array([o for o, _ in starts]))
    assert list(vinfo["scenario"]["speed"]) == [i["scenario"]["speed"] for _, i in starts]
    rng = np.random.default_rng(2)
    pending = np.zeros(n, dtype=bool)
    resets = 0
    for _ in range(120):
        actions = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
                assert vinfo["_scenario"][i] and vinfo["scenario"]["name"][i] == info["scenario"]["name"]
                resets += 1
            else:
                obs, rew, term, trunc, _ = env.step(actions[i])
                assert "scenario" not in vinfo or not vinfo["_scenario"][i]
            assert np.array_equal(vobs[i], obs)
            assert vrew[i] == pytest.approx(rew, rel=1e-12, abs=1e-12)
            assert (vterm[i], vtrunc[i]) == (term, trunc)
            pending[i] = term or trunc
    assert resets >= n


def test_observation_features_and_no_truth_leak():
    for mode in ("estimated", "true"):
        env = gym.make(V1, scenario="straight_wet", obs_mode=mode)
        env.reset(seed=0)
        a = np.full(4, -0.2, dtype=np.float32)
        for _ in range(40):
            obs, _, _, _, info = env.step(a)
        d = abs_env.decode_obs(obs)
        assert set(d) == {*O.WHEEL_FIELDS, *O.GLOBAL_FIELDS, *O.V1_FIELDS}
        assert d["action"] == pytest.approx(np.full(4, -0.2), abs=1e-6)
        t = info["true"]
        true_mu = np.asarray(t["Fx"]) / np.asarray(t["Fz"])
        assert np.allclose(d["mu_used"], true_mu, atol=1e-5) == (mode == "true")
        assert 0.1 < d["mu_used"].mean() < 1.2


def test_bad_input_raises_clear_errors():
    for kwargs, match in (({"reward_weights": {"utilisation": -1}}, "utilisation"),
                          ({"reward_weights": {"speed": 1}}, "valid: distance, utilisation, lock, slip, yaw, heading, jerk"),
                          ({"action_mode": "torque"}, "valid: fraction, valve"), ({"action_scale": "x"}, "log, linear"),
                          ({"interface": "v0"}, "environment id")):
        with pytest.raises(ValueError, match=match):
            gym.make(V1, **kwargs)
    for kwargs, match in (({"action_scale": "log"}, "ABS-v1 option"), ({"reward_weights": {"utilisation": 1}}, "unknown keys")):
        with pytest.raises(ValueError, match=match):
            gym.make(V0, **kwargs)
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make_vec(V1, num_envs=2, max_episode_steps=0)
    env = gym.make(V1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([np.nan, 0, 0, 0], dtype=np.float32))


@pytest.mark.parametrize("scenario", ["straight_dry", "straight_ice"])
def test_the_lock_charge_is_a_share_of_the_stop_on_every_surface(scenario):
    """Lock weight 1 alone, a locked stop (the neutral action): the return is the locked share of the ideal
    stop's duration, the same scale on dry asphalt (3 s) as on ice (30 s). Locked from the first
    tenths of a second to 3 m/s, a sliding stop lasts t_ideal · μ_peak / μ_slide (STI slides at
    0.8-0.95 of its peak), less the last 3 m/s: between 0.7 and 1.3 of t_ideal, four wheels, weight ¼ each."""
    env = gym.make(V1, scenario=scenario, obs_mode="true",
                   reward_weights={"distance": 0.0, "utilisation": 0.0, "lock": 1.0, "yaw": 0.0, "heading": 0.0})
    _, rewards, info = _episode(env, _neutral)
    assert info["episode_metrics"]["lock_time"] > 1.0
    assert 0.7 <= -rewards.sum() <= 1.3


def test_the_slip_charge_is_the_relative_slip_error_capped_at_one():
    """Slip weight 1 alone, one car at 20 m/s braking on snow (peak slip 0.03): a wheel's charge is
    τ min(|s - s*| / s*, 1): 0 at the peak, half at 1.5 s*, and the full τ from twice the peak on
    (at 0.2 slip as when locked) and for a released wheel."""
    from abs_env import core_kernels as K

    n = 1
    acc = np.zeros((n, K.NA))
    acc[:, K.A_ONSET], acc[:, K.A_IDEAL], acc[:, K.A_SPEED0] = 0.0, 60.0, 20.0
    slips = np.array([[0.03, 0.045, 0.2, 0.0]])
    charge = np.zeros((n, 4))
    f = np.zeros((n, 4))
    K.reward_v1(np.zeros(n), charge, acc, np.zeros(n), f, f, np.zeros(n), np.full((n, 4), 1000.0), np.zeros(n),
                np.zeros(n, dtype=np.int64), np.full(n, 1000, dtype=np.int64),
                0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.01, 2.6, 0.02, 9.81, 0.3, 0.9, 3.0, 0.1,
                np.full((n, 1), 0.3), np.full((n, 1), 0.03), np.zeros((n, 4), dtype=np.int64), np.full(n, 20.0),
                np.zeros(n), np.zeros(n), slips, np.zeros((n, 4)), np.full((n, 4), 3000.0), np.zeros(n))
    tau = 0.01 * 20.0 / (2.0 * 60.0)
    np.testing.assert_allclose(charge[0], tau * np.array([0.0, 0.5, 1.0, 1.0]), rtol=1e-9, atol=1e-15)
