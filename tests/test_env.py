"""The Gymnasium environment: API checks, determinism, vector env, bad input, metrics, SB3."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import abs_env
from abs_env import observation as O
from abs_env.core import METRIC_KEYS
from abs_env.road import SURFACES
from abs_env.scenarios import NAMED, BrakeDemand, Scenario, SteerProfile
from abs_env.vehicle import GRAVITY

ID = abs_env.ENV_ID


def _run(env, actions, seed=0):
    obs, info = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(np.concatenate([obs, [r]]))
        if term or trunc:
            break
    return np.array(out[1:]), info


@pytest.mark.parametrize("scenario", NAMED)
def test_gymnasium_and_sb3_checkers_pass(scenario):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    for obs_mode in ("estimated", "measured", "true"):
        for action_mode in ("torque", "valve"):
            env = gym.make(ID, scenario=scenario, obs_mode=obs_mode, action_mode=action_mode)
            gym_check(env.unwrapped, skip_render_check=True)
            sb3_check(env.unwrapped, warn=False)
            env.close()


def test_render_rgb_array_frame():
    env = gym.make(ID, scenario="split_mu", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros(4, dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 10  # something is drawn
    env.close()


def test_same_seed_same_trajectory_different_seed_different_noise():
    env = gym.make(ID, scenario="random")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (150, 4)).astype(np.float32)
    a, _ = _run(env, actions, seed=3)
    b, _ = _run(env, actions, seed=3)
    c, _ = _run(env, actions, seed=4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[: len(c)][:5], c[: len(a)][:5])


def test_vector_env_equals_single_envs_with_autoreset():
    n = 8
    kwargs = dict(scenario="random")
    venv = gym.make_vec(ID, num_envs=n, **kwargs)
    assert type(venv.unwrapped).__name__ == "ABSVectorEnv"
    singles = [gym.make(ID, **kwargs) for _ in range(n)]
    rng = np.random.default_rng(1)
    vobs, _ = venv.reset(seed=100)
    sobs = [env.reset(seed=100 + i)[0] for i, env in enumerate(singles)]
    assert np.array_equal(vobs, np.array(sobs))
    pending = np.zeros(n, dtype=bool)
    resets = 0
    for _ in range(400):
        actions = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, _ = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # next-step autoreset: this step resets env i
                obs, _ = env.reset()
                rew, term, trunc = 0.0, False, False
                resets += 1
            else:
                obs, rew, term, trunc, _ = env.step(actions[i])
            assert np.allclose(vobs[i], obs, rtol=1e-12, atol=1e-12)
            assert vrew[i] == pytest.approx(rew, rel=1e-12, abs=1e-12)
            assert (vterm[i], vtrunc[i]) == (term, trunc)
            pending[i] = term or trunc
    assert resets > 0


def test_bad_input_raises_clear_errors():
    env = gym.make(ID)
    env.reset(seed=0)
    for bad in (np.array([np.nan, 0, 0, 0]), np.array([np.inf, 0, 0, 0])):
        with pytest.raises(ValueError, match="NaN or inf"):
            env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    obs, *_ = env.step(np.full(4, 5.0))  # outside the box: clipped to 1 (documented)
    assert env.unwrapped.core._action[0] == pytest.approx(np.ones(4))
    for kwargs, match in (({"scenario": "moon"}, "valid: paper"), ({"tire": "x"}, "sti"), ({"estimator": "kf"}, "srekf"),
                          ({"obs_mode": "x"}, "estimated"), ({"action_mode": "x"}, "torque"),
                          ({"control_dt": 0.0015}, "multiple"), ({"noise_scale": -1}, "noise_scale"),
                          ({"reward_weights": {"speed": 1}}, "distance"), ({"sensor_faults": {"drop": 1}}, "dropout")):
        with pytest.raises(ValueError, match=match):
            gym.make(ID, **kwargs)
    valve = gym.make(ID, action_mode="valve")
    valve.reset(seed=0)
    with pytest.raises(ValueError, match="valve"):
        valve.step(np.array([0, 1, 2, 3]))


def test_true_mode_carries_truth_and_estimated_mode_differs():
    for mode in ("true", "estimated"):
        env = gym.make(ID, scenario="straight_wet", obs_mode=mode)
        env.reset(seed=0)
        for _ in range(30):
            obs, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        d = abs_env.decode_obs(obs)
        t = info["true"]
        f32 = 2e-7 * O.OBS_LIMIT  # float32 rounding of a normalised value, in normalised units
        close = {k: np.allclose(d[k] / O.SCALES[k], np.asarray(t[k]) / O.SCALES[k], atol=f32) for k in ("slip", "Fx", "vx", "r")}
        assert all(close.values()) == (mode == "true"), (mode, close)


def test_infos_handed_out_are_not_changed_by_later_steps_or_resets():
    env = gym.make(ID, scenario="straight_wet")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
    kept = {part: {k: np.array(v, copy=True) for k, v in info[part].items() if k != "std"} for part in ("true", "estimate")}
    env.step(np.zeros(4, dtype=np.float32))
    env.reset(seed=1)
    for part, values in kept.items():
        for k, v in values.items():
            assert np.array_equal(np.asarray(info[part][k]), v), (part, k)


def test_consecutive_infos_share_no_array_for_any_estimator():
    """Gymnasium's passive checker warns when the data of consecutive calls share memory."""
    from abs_env.estimation import ESTIMATORS

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for estimator in ESTIMATORS:
            env = gym.make(ID, scenario="paper", estimator=estimator)
            env.reset(seed=0)
            for _ in range(2):
                env.step(np.zeros(4, dtype=np.float32))


def test_locked_wheel_stop_metrics():
    """No ABS, full demand: all wheels lock; the stop is within 3 % of v²/(2 mu_slide g)."""
    env = gym.make(ID, scenario="straight_dry", obs_mode="true")
    _, info = _run(env, [np.ones(4, dtype=np.float32)] * 2000)
    m = info["episode_metrics"]
    assert set(m) == set(METRIC_KEYS)
    assert all(np.isfinite(v) for v in m.values())
    core = env.unwrapped.core
    mu_slide = core.car.tire.slide_mu(core.base_params.static_wheel_loads[0], SURFACES["dry_asphalt"], 0)
    v0 = 100 / 3.6
    assert m["stopped"] == 1.0
    assert m["stopping_distance"] == pytest.approx(v0**2 / (2 * mu_slide * GRAVITY), rel=0.03)
    mu_peak = core.car.tire.peak(core.base_params.static_wheel_loads.mean(), SURFACES["dry_asphalt"], 0)[1]
    # the ideal (SPEC §8) decelerates at most at mu_peak g plus drag, and loses at most the 0.15 s ramp
    p = core.base_params
    drag = 0.5 * p.air_density * p.drag_coefficient * p.frontal_area * v0**2 / p.mass
    friction_stop = (v0**2 - 0.1**2) / (2 * mu_peak * GRAVITY)
    assert (v0**2 - 0.1**2) / (2 * (mu_peak * GRAVITY + drag)) < m["ideal_distance"] < friction_stop + v0 * 0.15
    assert m["efficiency"] == pytest.approx(m["ideal_distance"] / m["stopping_distance"])
    assert m["lock_time"] > 1.0


def test_user_scenario_and_episode_length():
    scenario = Scenario("mine", "custom", 15.0, 0.6, duration=0.5, brake=BrakeDemand(level=300.0, ramp=0.05),
                        steer=SteerProfile(angle=0.02, start=0.2))
    env = gym.make(ID, scenario=scenario)
    env.reset(seed=0)
    steps = 0
    while True:
        *_, term, trunc, info = env.step(np.ones(4, dtype=np.float32))
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and steps == 50
    assert "episode_metrics" in info and info["stopped"] == 0.0


@pytest.mark.slow
def test_million_random_steps_stay_finite():
    n = 250
    total = 0
    for scenario in NAMED:
        venv = gym.make_vec(ID, num_envs=n, scenario=scenario)
        venv.reset(seed=7)
        rng = np.random.default_rng(0)
        for _ in range(400):
            obs, rew, term, trunc, info = venv.step(rng.uniform(-1, 1, (n, 4)).astype(np.float32))
            assert np.isfinite(obs).all() and np.isfinite(rew).all()
            for part in (info["true"], info["estimate"], info["estimate"]["std"], info.get("episode_metrics", {})):
                for k, v in part.items():
                    if isinstance(v, np.ndarray) and v.dtype.kind == "f":
                        assert np.isfinite(v).all(), k
            total += n
    assert total >= 1_000_000


def test_ppo_smoke_run_through_the_sb3_adapter():
    from stable_baselines3 import PPO

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3 warns when it cannot read the environments' render_mode
        venv = abs_env.sb3.make_vec_env(num_envs=4, seed=0, scenario="straight_wet")
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 4)


def test_a_car_sliding_sideways_has_not_stopped():
    """Termination uses the ground speed: vx ≈ 0 while sliding sideways at 5 m/s is no stop."""
    from abs_env.vehicle import layout as L

    env = gym.make(ID, scenario="straight_dry", obs_mode="true")
    env.reset(seed=0)
    car = env.unwrapped.core.car
    state = car.state
    state[0, L.U], state[0, L.V] = 0.05, 5.0
    state[0, L.OMEGA : L.OMEGA + 4] = 0.05 / 0.33
    car.set_state(state)
    *_, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
    assert not terminated and not truncated


def test_curved_random_starts_settle_on_their_circle_and_an_impossible_circle_raises():
    """Random seed 12 starts on a circle on ice: the trim must hold it without spinning a wheel."""
    from abs_env.vehicle import VehicleParams
    from abs_env.vehicle.trim import steady_turn

    env = gym.make(ID, scenario="random", obs_mode="true")
    _, info = env.reset(seed=12)
    s = env.unwrapped.core.scenarios[0]
    assert s.turn_radius is not None and s.friction_map.base == "ice"
    t = info["true"]
    assert abs(t["vx"] - s.speed) <= 0.02 * s.speed
    assert abs(t["r"] - s.speed / s.turn_radius) <= 0.005
    assert np.abs(t["slip"]).max() < 0.05
    with pytest.raises(ValueError, match="steady circle"):
        steady_turn(VehicleParams.paper_sedan(), "sti", 20.0, 50.0, "ice")  # 8 m/s² on ice


def test_a_randomised_circle_the_car_cannot_hold_is_drawn_again_and_a_fixed_one_raises():
    """At 36 m/s on ice drag and rolling resistance exceed what the tyres carry, so no trim holds
    even a wide circle: a randomised start is drawn again, a fixed scenario raises at reset."""
    from abs_env.scenarios import RandomScenario

    impossible = Scenario("wide_ice", "", 36.0, "ice", duration=5.0, turn_radius=11465.0)
    straight = Scenario("straight_ice", "", 20.0, "ice", duration=5.0)

    class FirstImpossible(RandomScenario):
        def __init__(self) -> None:
            self.draws = 0

        def sample(self, rng):
            self.draws += 1
            return impossible if self.draws == 1 else straight

    scenario = FirstImpossible()
    env = gym.make(ID, scenario=scenario)
    env.reset(seed=0)
    assert scenario.draws == 2 and env.unwrapped.core.scenarios[0].turn_radius is None
    with pytest.raises(ValueError, match="steady circle"):
        gym.make(ID, scenario=impossible).reset(seed=0)
