"""``ABSEnv``: the single Gymnasium environment ``abs_env/ABS-v0`` (SPEC §6); ``ABSEnvV1``
(made by :func:`make_v1`): ``abs_env/ABS-v1``, the same core with the learning interface of
``abs_env.interface`` (docs/env_card.md)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from abs_env import interface as I
from abs_env import observation as O
from abs_env.core import TRUE_KEYS, ABSCore

RENDER_MODES = ("rgb_array", "human")


def action_space(action_mode: str) -> spaces.Space:
    """torque: Box(-1, 1, (4,)) mapped to [0, T_max] per wheel; fraction (ABS-v1): Box(-1, 1, (4,)),
    a fraction of the driver's demand; valve: dump/hold/build per wheel."""
    if action_mode in ("torque", "fraction"):
        return spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
    return spaces.MultiDiscrete([3, 3, 3, 3])


def observation_space(size: int = O.OBS_SIZE) -> spaces.Box:
    """The flat observation Box: OBS_SIZE entries (ABS-v0) or the core's ``obs_size`` (OBS_SIZE_V1 for ABS-v1)."""
    return spaces.Box(-O.OBS_LIMIT, O.OBS_LIMIT, shape=(size,), dtype=np.float32)


def check_actions(actions: Any, action_mode: str, num: int) -> np.ndarray:
    """Validate a batch of actions: (num, 4), finite; valve actions integers in {0, 1, 2}.

    Torque actions outside [-1, 1] are clipped (documented); NaN or inf raise ValueError, and so
    do bool, complex, string and object arrays (an action is real numbers: integer or float dtype).
    """
    a = np.asarray(actions)
    if a.dtype.kind not in "iuf":
        raise ValueError(f"action must be real numbers (an integer or float array), got dtype {a.dtype}")
    if a.shape not in ((num, 4),) + (((4,),) if num == 1 else ()):
        raise ValueError(f"action must have shape {(num, 4) if num > 1 else (4,)}, got {a.shape}")
    a = a.reshape(num, 4)
    if action_mode in ("torque", "fraction"):
        a = a.astype(np.float64)
        if not np.isfinite(a).all():
            raise ValueError("action contains NaN or inf")
        return a
    if a.dtype.kind not in "iu" and not (np.isfinite(a).all() and (a == np.round(a)).all()):
        raise ValueError("valve actions must be integers 0 (dump), 1 (hold) or 2 (build)")
    a = a.astype(np.int64)
    if ((a < 0) | (a > 2)).any():
        raise ValueError("valve actions must be 0 (dump), 1 (hold) or 2 (build)")
    return a


def true_info(core: ABSCore, i: int | slice) -> dict[str, np.ndarray]:
    """Truth of env i: views of the step's own truth array (a new one every step, never overwritten)."""
    return {k: core.truth[k][i] for k in TRUE_KEYS}


def estimate_info(core: ABSCore, i: int | slice) -> dict[str, Any]:
    """Estimate of env i: views of the step's own estimate arrays (new every step and at reset, never overwritten)."""
    est = core.est
    out = {k: v[i] for k, v in est.items() if k != "std"}
    out["std"] = {k: v[i] for k, v in est["std"].items()}
    return out


class ABSEnv(gym.Env):
    """Braking of one 16-DOF vehicle with noisy sensors and the square-root EKF in the loop: ``abs_env/ABS-v0``.

    ## Description

    The agent is the anti-lock braking (ABS) controller of a passenger car (the car of Samadi &
    Nikravesh, *Vehicle Velocity and Tire-Road Friction Force Estimation*) that the driver brakes
    hard. A 16-degree-of-freedom vehicle with an analytical tyre model plays the real car; its
    sensors are noisy, and an estimator (by default the paper's square-root EKF) turns them into
    the observation. One control step (`control_dt`, 10 ms by default):

        action -> brake command -> min(command, driver demand) -> brake actuators
               -> plant (control_dt / physics_dt RK4 substeps) -> sensors -> estimator -> observation

    ABS can only take pressure away, so the brakes never get more than the driver's demand (the
    `paper` scenario passes the demand through unmodulated and ignores the action: an estimator
    test). The reward, the episode metrics and `info["true"]` come from the plant's truth, which
    the observation never sees unless `obs_mode="true"`; `info["estimate"]` holds the
    estimator's output and its standard deviations (`info["estimate"]["std"]`).

    `ABS-v0` is the first interface, in which the classical controllers of
    `agents.controllers` and the shipped RL policy act. For reinforcement learning from scratch,
    `ABS-v1` (:class:`ABSEnvV1`) has an action map, observation features and a reward chosen for it.

    ```python
    import gymnasium as gym
    import numpy as np
    import abs_env                                   # registers abs_env/ABS-v0 and abs_env/ABS-v1

    env = gym.make("abs_env/ABS-v0", scenario="straight_wet")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.ones(4, dtype=np.float32))  # +1: no ABS
    print(abs_env.decode_obs(obs)["slip"], info["true"]["vx"], info["estimate"]["vx"])
    ```

    ## Action Space

    `action_mode="torque"` (default): `Box(-1, 1, (4,), float32)`, one entry per wheel (fl, fr,
    rl, rr). a maps linearly to a brake command on [0, T_max]: command = (a + 1) / 2 · T_max, with
    T_max = `vehicle_params.brake_max_front` (2500 N m) at the front and `brake_max_rear` (1500 N m)
    at the rear; the brakes get min(command, demand). Values outside [-1, 1] are clipped; NaN or
    inf raise `ValueError`, and so do bool, complex, string and object arrays.

    **The neutral action is a = +1**: the command T_max is never below the demand, so the driver's
    demand passes unchanged (a stop without ABS). a = -1 releases the brake; a = 0 commands T_max / 2.

    `action_mode="valve"`: `MultiDiscrete([3, 3, 3, 3])`, per wheel 0 = dump (-30 kN m/s), 1 = hold,
    2 = build (+15 kN m/s) of the brake command, which stays on [0, T_max] and starts at 0 at reset;
    the neutral action is 2 (build until the command exceeds the demand). Valve actions must be the
    integers 0, 1 or 2.

    ## Observation Space

    `Box(-10, 10, (30,), float32)`: six per-wheel blocks of four (fl, fr, rl, rr), then six
    global entries. Each entry is its physical value divided by the scale below (nominal constants
    of the paper car, independent of payload), clipped to ±10 (reached only under faults);
    `abs_env.decode_obs(obs)` undoes the scaling and names the entries. The source of each entry
    depends on `obs_mode`:

    | name | unit | `estimated` (default) | `measured` | `true` |
    |---|---|---|---|---|
    | slip | - | estimator | from the fastest wheel's speed | truth |
    | Fx | N | estimator (> 0 retarding) | wheel torque balance (Tb + Iw dω/dt) / R | truth |
    | wheel_speed | m/s | estimator (R ω) | sensor (R ω) | truth (R ω) |
    | wheel_accel | m/s² | difference of wheel_speed | difference | difference |
    | torque | N m | brake pressure sensor | brake pressure sensor | actuator |
    | demand | N m | driver's demand | driver's demand | driver's demand |
    | vx | m/s | estimator | fastest wheel | truth |
    | vy | m/s | estimator | 0 | truth |
    | r | rad/s | estimator | gyro | truth |
    | ax | m/s² | accelerometer | accelerometer | truth |
    | ay | m/s² | accelerometer | accelerometer | truth |
    | steer | rad | steering sensor | steering sensor | truth |

    Sensors (`abs_env.sensors.SensorConfig`, every σ times `noise_scale` and the scenario's own
    noise scale): wheel speeds σ = 0.1 rad/s, quantised to 0.01 rad/s; ax, ay σ = 0.05 m/s² plus a
    per-episode bias of σ = 0.02 m/s²; yaw rate σ = 0.005 rad/s plus a bias of σ = 0.002 rad/s;
    steering quantised to 1 mrad; brake torque 1 % + 5 N m.

    ## Rewards

    Per control step, from truth (`abs_env.core.RewardWeights`, set by `reward_weights={...}`,
    each weight a finite number >= 0):

        r = - distance · Δs / d_ideal
            - lock     · (wheels with slip > 0.9 above 3 m/s) · dt
            - yaw      · |r - r_intended| · dt
            - jerk     · Σ_i (a_i - a_i,prev)²

    Δs is the distance travelled in the step (counted from brake onset), d_ideal the stop of a
    perfect ABS under the same driver (docs/metrics.md), r_intended the yaw rate of the linear
    bicycle model for the driver's steering, and a the action on [-1, 1] (valve mode: command /
    T_max). With the defaults the return of a stop is about -stopping_distance / d_ideal.

    ## Starting State

    `reset(seed=...)` draws the episode's scenario (a fixed scenario is the same every episode;
    `random` draws surface and friction map, speed, payload, curve and noise scale) and the
    sensor biases from the env's generator. The car starts at the scenario's speed and heading on
    its friction map, wheels rolling freely, driving straight or (with a `turn_radius`) on the
    steady circle the plant is trimmed to, with the steering held there; the brake command is 0
    and the estimator starts from the mean wheel speed. The driver's demand follows the scenario
    (full braking: a 0.15 s ramp to each wheel's T_max from t = 0). `reset` accepts no options
    (`options` None or `{}`; any key is a `ValueError`): the scenario and everything else are
    constructor keywords. The named scenarios:

    ## Episode End

    - **Termination**: the car has stopped: ground speed hypot(vx, vy) < 0.1 m/s (a car spinning
      across the road has not stopped).
    - **Truncation**: the episode reaches the scenario's duration (round(duration / control_dt)
      steps; table above). The registered `max_episode_steps` is None, because the env truncates
      itself; `gym.make(..., max_episode_steps=N)` adds the usual `TimeLimit`.
    - The last step's `info["episode_metrics"]` (and the same keys flat in that `info`, for
      `Monitor(info_keywords=...)`) holds `abs_env.core.METRIC_KEYS`: `stopped`,
      `stopping_distance`, `ideal_distance`, `efficiency` (d_ideal / stopping distance, 0 if not
      stopped), `slip_rmse`, `lock_time`, `max_yaw_rate_error`, `lateral_deviation`,
      `heading_change`, `max_sideslip`, `unstable`, the estimator RMSEs, `duration`,
      `initial_speed`, and `nis_mean`, `nis_ratio` (NIS over its expectation), `nees_mean` for
      covariance estimators (docs/metrics.md).
    - A `step` after the episode ended raises `RuntimeError` until `reset()`. A refused step or
      reset (bad action, bad option) changes nothing; an error raised midway through a step (the
      estimator, a custom scenario's function) leaves the env needing `reset()`: further steps
      raise `RuntimeError` (see :class:`abs_env.core.ABSCore`).

    ## Arguments

    Keyword arguments of `gym.make("abs_env/ABS-v0", ...)` (YAML / `--env-kwargs` friendly). A bad
    value raises `ValueError` naming the valid ones. Numbers may be any real type (numpy scalars
    included); bools, strings and complex values are a `ValueError`.

    | argument | valid range | meaning |
    |---|---|---|
    | scenario | `paper`, `straight_dry`, `straight_wet`, `straight_snow`, `straight_ice`, `braking_in_turn`, `split_mu`, `mu_jump_high_low`, `mu_jump_low_high`, `random`, or an `abs_env.scenarios.Scenario` (speed in (0.1, 70] m/s, duration in (0, 600] s) | the manoeuvre: start, road, driver inputs, duration (Starting State) |
    | tire | `sti`, `pac2002`, `burckhardt`, `dugoff` | the plant's tyre model |
    | obs_mode | `estimated`, `measured`, `true` | source of the observation (Observation Space) |
    | estimator | `srekf`, `srekf_paper`, `ekf`, `ukf`, `wheel_speed` | `srekf`: the paper's square-root EKF with the velocity link; `srekf_paper`: exactly the paper's measurements; `ekf`, `ukf`: filterpy baselines; `wheel_speed`: the industrial wheel-speed reference velocity (no covariance) |
    | action_mode | `torque`, `valve` | Action Space |
    | control_dt | 0.001-0.02 s, a whole multiple of `physics_dt` | control step |
    | physics_dt | 0.0001-0.005 s | plant integration step (RK4) |
    | noise_scale | 0-10 | factor on every sensor noise σ (0: noise-free sensors) |
    | sensor_faults | None or a dict of `abs_env.sensors.SensorFaults` fields: `dropout`, `spike` probabilities in [0, 1]; `spike_size` 0-100 σ; `stuck` a channel name or a list of them; `stuck_time` >= 0 s; `latency` 0 or 1 | sensor faults (table below) |
    | reward_weights | None or a dict with keys `distance`, `lock`, `yaw`, `jerk`, each a finite number >= 0 | reward weights (Rewards, with the defaults) |
    | vehicle_params | None or an `abs_env.vehicle.VehicleParams` (each field range-checked; table below) | the car; payloads of a scenario are added to it |
    | action_scale | must be left out (an `ABS-v1` keyword) | - |
    | render_mode | None, `rgb_array`, `human` | Rendering |

    ## Vector Environment

    `gymnasium.make_vec("abs_env/ABS-v0", num_envs=N, **kwargs)` builds the native
    `abs_env.vector.ABSVectorEnv`: one batched plant, sensor and estimator call per step for all N
    cars, next-step autoreset, infos as dicts of arrays with `_key` masks; it takes the keywords
    above except `render_mode`. Batches of 64 and more split over numba's threads; smaller ones (a
    `gym.make` env among them) run on the calling thread, so `vectorization_mode="async"` and SB3's
    `SubprocVecEnv` work with fork and spawn (name the module in the id for spawned workers:
    `"abs_env:abs_env/ABS-v0"`). `abs_env.sb3.make_vec_env(num_envs, seed, **kwargs)` gives a
    Stable-Baselines3 `VecEnv` (same-step autoreset with `terminal_observation`) in `VecMonitor`.

    ## Rendering

    `render_mode="rgb_array"`: `render()` returns a (540, 960, 3) uint8 frame: a top view with the
    wheels coloured by slip (green rolling, red locked) and traces of speed, slip and Fx, true
    (solid) beside estimated (dashed). `render_mode="human"` draws the same into a window after
    every step. `metadata["render_fps"]` is 25.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 25}

    interface = "v0"

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: {', '.join(RENDER_MODES)}")
        if "interface" in kwargs:
            raise ValueError("interface is chosen by the environment id (abs_env/ABS-v0 or abs_env/ABS-v1)")
        self.core = ABSCore(1, interface=self.interface, **kwargs)
        self.render_mode = render_mode
        self.action_space = action_space(self.core.action_mode)
        self.observation_space = observation_space(self.core.obs_size)
        self._renderer = None
        self._done = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """options: None or {} (abs_env.interface.RESET_OPTIONS, the rule ABS-v1 shares); unknown keys raise ValueError."""
        I.check_reset_options(options, f"abs_env/ABS-{self.interface}")
        super().reset(seed=seed)
        self.core.reset(np.array([0]), [self.np_random])
        self._done = False
        if self.render_mode is not None:
            self._renderer_for().clear()
            self._renderer_for().record()
        return self.core.obs[0].copy(), {"true": true_info(self.core, 0), "estimate": estimate_info(self.core, 0)}

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        a = check_actions(action, self.core.action_mode, 1)
        reward, terminated, truncated, metrics = self.core.step(a, np.ones(1, dtype=bool))
        info: dict[str, Any] = {"true": true_info(self.core, 0), "estimate": estimate_info(self.core, 0)}
        if terminated[0] or truncated[0]:
            self._done = True
            episode = {k: float(v[0]) for k, v in metrics.items()}
            info["episode_metrics"] = episode
            info.update(episode)  # flat too, for Monitor(info_keywords=...)
        if self.render_mode is not None:
            self._renderer_for().record()
            if self.render_mode == "human":
                self.render()
        return self.core.obs[0].copy(), float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self):
        """rgb_array: an (540, 960, 3) uint8 frame; human: draws into a window; None without render_mode."""
        if self.render_mode is None:
            return None
        return self._renderer_for().draw()

    def _renderer_for(self):
        if self._renderer is None:
            from abs_env.render import Renderer

            self._renderer = Renderer(self.core, human=self.render_mode == "human")
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class ABSEnvV1(ABSEnv):
    """``abs_env/ABS-v1``: :class:`ABSEnv` with the learning interface of ``abs_env.interface``.

    ## Description

    The same braking problem as `ABS-v0` (plant, sensors, estimator, scenarios, episode metrics)
    with an interface chosen, by the measurements in docs/env_card.md, for reinforcement learning
    from scratch: the action is a fraction of the driver's demand on a log scale, the observation
    adds the last action and each wheel's friction use, and the reward is dense.
    `gym.make("abs_env/ABS-v1")` returns this env in `TimeLimit` (:func:`make_v1`), so that
    `env.spec.max_episode_steps` is set. A classical controller's `act()` (a v0 torque) drives it
    through `abs_env.interface.torque_to_action(torque, demand)`.

    ```python
    import gymnasium as gym
    import numpy as np
    import abs_env
    from abs_env.interface import NEUTRAL_ACTION

    env = gym.make("abs_env/ABS-v1", scenario="straight_wet")
    print(env.spec.max_episode_steps)                 # 700: the scenario's 7 s at 10 ms
    obs, info = env.reset(seed=0)
    print(info["scenario"]["road"])                   # the drawn scenario
    obs, reward, terminated, truncated, info = env.step(np.full(4, NEUTRAL_ACTION, dtype=np.float32))
    print(abs_env.decode_obs(obs)["mu_used"])         # v1 adds "action" and "mu_used"

    venv = gym.make_vec("abs_env/ABS-v1", num_envs=8, scenario="random")   # native, batched
    obs, infos = venv.reset(seed=0)
    print(obs.shape)                                  # (8, 38)
    ```

    ## Action Space

    `action_mode="fraction"` (default): `Box(-1, 1, (4,), float32)`, one entry per wheel (fl, fr,
    rl, rr). Each a (clipped to [-1, 1]) commands the fraction f(a) of the driver's current demand,
    command = demand · f(a), on a log scale (`action_scale="log"`, the default):

        u = (a + 1) / 2,    f = (K**u - 1) / (K - 1),    K = abs_env.interface.LOG_RANGE = 10
        (action_scale="linear": f = u)

    **The neutral action is a = +1** (`abs_env.interface.NEUTRAL_ACTION`): it passes the driver's
    demand exactly (a stop without ABS; bit for bit v0's stop with action +1). a = -1 releases the
    brake; a = 0 commands 1 / (1 + √10) = 0.240 of the demand (1/2 on the linear scale). The command
    never exceeds the demand. `abs_env.interface.action_to_fraction` and `fraction_to_action`
    convert.

    `action_mode="valve"`: as `ABS-v0`'s valve mode, `MultiDiscrete([3, 3, 3, 3])`.

    ## Observation Space

    `Box(-10, 10, (38,), float32)`: `ABS-v0`'s 30 entries (indices 0-29, unchanged), then eight
    more; `abs_env.decode_obs` decodes both sizes and adds `action` and `mu_used` here:

    | name | unit | `estimated` (default) | `measured` | `true` |
    |---|---|---|---|---|
    | action | - | the last action on [-1, 1] (+1 at reset; valve mode: command / T_max) | the same | the same |
    | mu_used | - | observed Fx over Fz from the static load and the measured ax (at least 10 % of static load) | the same, with the measured Fx | the plant's Fx / Fz |

    ## Rewards

    Per control step, from truth (`abs_env.interface.RewardWeightsV1`, set by
    `reward_weights={...}`, each weight a finite number >= 0):

        r = - distance    · Δs / d_ideal
            - τ · ( utilisation · ¼ Σ_i shortfall_i
                  + lock        · ¼ (wheels with slip > 0.9 above 3 m/s)
                  + slip        · ¼ Σ_i slip_error_i
                  + yaw         · |r - r_intended|
                  + heading     · |ψ_err| )
            - jerk        · Σ_i (a_i - a_i,prev)²
            - distance    · v² / (2 μ̄_peak g) / d_ideal   (once, on the last step of an episode truncated before the stop)

        τ = dt / t_ideal,   t_ideal = 2 d_ideal / v0   (the step's share of the ideal stop's duration)
        shortfall_i = clip(1 - Fx_i / min(μ_peak,i Fz_i, T_demand,i / R_w), 0, 1)   while braking, to the stop
        slip_error_i = min(|s_i - s*_i| / s*_i, 1)   while wheel i is braked, to the stop
        ψ_err = ∫ (r - r_intended) dt

    μ_peak,i and s*_i are the peak friction and peak slip of the tyre on the surface under wheel i,
    and μ̄_peak the mean peak friction. The slip term is shaping, 0 by default (the wheel-shared
    training of docs/rl.md sets it to 5 and lock to 5). The
    τ-weighted terms are fractions of the stop, so that a stop's return has one scale on every
    surface. With the defaults the return of a good stop is about -1 / efficiency; a stop without
    ABS costs -40 (dry) to -51 (snow), almost all of it lock.

    ## Starting State

    As `ABS-v0`, per scenario. The "last action" observation is +1 (the neutral action) at reset,
    and `reset` returns the episode's drawn scenario in `info["scenario"]`: `name`, `description`,
    `speed` (m/s), `heading`, `road` (e.g. `"dry_asphalt; snow where x >= 20 m"`), `turn_radius`
    (m, inf when straight), `payload` (kg), `noise_scale` (the scenario's times the env's) and
    `duration` (s). `reset` accepts no options, as in `ABS-v0`.

    ## Episode End

    Termination and the metrics as `ABS-v0`. `gym.make` wraps the env in
    `TimeLimit(max_episode_steps)`, with max_episode_steps = round(longest duration of the scenario
    / `control_dt`) (`abs_env.scenarios.max_duration`; last column of the scenario table); the env
    itself still truncates each episode at its drawn scenario's own duration, which is never later.
    An episode truncated before the stop is charged the rest of the stop (Rewards).
    `gym.make(..., max_episode_steps=N)` adds the usual outer `TimeLimit`.

    ## Arguments

    Every keyword of `ABS-v0` works as there, except:

    | argument | valid range | meaning |
    |---|---|---|
    | action_mode | `fraction`, `valve` | Action Space (v0's `torque` is a `ValueError`) |
    | action_scale | `log`, `linear` | the map from action to fraction of demand (Action Space) |
    | reward_weights | None or a dict with keys `distance`, `utilisation`, `lock`, `slip`, `yaw`, `heading`, `jerk`, each a finite number >= 0 | reward weights (Rewards, with the defaults) |

    ## Vector Environment

    `gymnasium.make_vec("abs_env/ABS-v1", num_envs=N, **kwargs)` builds the native
    `abs_env.vector.ABSVectorEnvV1`. It takes `max_episode_steps=N` itself and truncates at the
    lesser of N and the scenario's duration, with metrics; `info["scenario"]` comes in the infos of
    its reset and of every step that autoresets an environment (a dict of arrays with `_scenario`
    masks). Its observations, rewards and flags equal the single envs' for the same seeds.

    ## Rendering

    As `ABS-v0`, with `metadata["render_fps"]` = 1 / `control_dt` (100 by default).

    ## Version History

    | version | changes |
    |---|---|
    | v1 | action as a fraction of the driver's demand on a log scale (neutral +1); 38 observations (v0's 30, then the last action and Fx / Fz); a dense reward with friction use, heading and an unfinished-stop charge; `spec.max_episode_steps` through `TimeLimit`; `render_fps` = control rate; `info["scenario"]` at reset (docs/env_card.md) |
    | v0 | initial version; unchanged and still registered: the classical controllers and the shipped policy act in it |
    """

    interface = "v1"
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 100.0}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__(render_mode=render_mode, **kwargs)
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.core.control_dt}
        self.max_episode_steps = self.core.max_episode_steps

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)
        info["scenario"] = self.core.scenario_info(0)
        return obs, info


def make_v1(**kwargs: Any) -> gym.Env:
    """Entry point of ``abs_env/ABS-v1``: :class:`ABSEnvV1` in ``TimeLimit`` at its scenario's longest
    episode, so that ``env.spec.max_episode_steps`` is set (the environment also truncates each
    episode at its drawn scenario's own duration, which is never later)."""
    env = ABSEnvV1(**kwargs)
    return TimeLimit(env, env.max_episode_steps)
