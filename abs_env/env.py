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
    """Braking of one 16-DOF vehicle with noisy sensors and the square-root EKF in the loop.

    Keyword arguments (YAML / ``--env-kwargs`` friendly):
    scenario: a name of ``abs_env.scenarios.REGISTRY`` or a ``Scenario``; tire: sti, pac2002,
    burckhardt, dugoff; obs_mode: estimated, measured, true; estimator: srekf (default, the
    paper's filter with the velocity link), srekf_paper, ekf, ukf, wheel_speed; action_mode:
    torque, valve; control_dt (s, 0.001-0.02, a multiple of physics_dt); physics_dt (s);
    noise_scale (0-10); sensor_faults (dict of ``abs_env.sensors.SensorFaults`` fields);
    reward_weights (dict: distance, lock, yaw, jerk); render_mode: rgb_array, human.
    Numbers may be any real type (numpy scalars included); bools, strings and complex values
    are a ValueError. ``reset`` accepts no options (unknown keys are a ValueError). A refused
    reset or step (bad action, bad option) changes nothing; an error raised midway through a
    step (the estimator, a custom scenario's function) leaves the env needing ``reset()``:
    further steps raise RuntimeError (see :class:`abs_env.core.ABSCore`).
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
    """``abs_env/ABS-v1``: :class:`ABSEnv` with the learning interface of ``abs_env.interface``
    (docs/env_card.md). Keyword arguments as ABSEnv, except: action_mode ``fraction`` (default: a
    in [-1, 1] commands the fraction f(a) of the driver's demand, +1 passes it) or ``valve``;
    action_scale ``log`` (default) or ``linear``; reward_weights keys of
    :class:`abs_env.interface.RewardWeightsV1`. The observation appends the last action and each
    wheel's Fx / Fz (``abs_env.observation.OBS_SIZE_V1``); ``reset`` accepts no options and returns
    the episode's scenario in ``info["scenario"]``; ``metadata["render_fps"]`` is the control rate.
    ``gym.make`` wraps it in ``TimeLimit(max_episode_steps)`` (:func:`make_v1`).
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
