"""``ABSVectorEnv``: the native vector environment behind ``gymnasium.make_vec("abs_env/ABS-v0", num_envs=N)``;
``ABSVectorEnvV1`` the one of ``abs_env/ABS-v1`` (the learning interface of ``abs_env.interface``).

All N environments share one batched core (one plant, sensor and estimator call per step).
Autoreset is next-step (Gymnasium's default): the step after an episode ends resets that
environment, ignores its action and returns its first observation with reward 0.
Infos are dicts of arrays with ``_key`` masks, as Gymnasium's vector environments return them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from abs_env import interface as I
from abs_env.core import TRUE_KEYS, ABSCore
from abs_env.env import action_space, check_actions, observation_space


class ABSVectorEnv(VectorEnv):
    """N braking environments in lock-step; keyword arguments as :class:`abs_env.env.ABSEnv`."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    interface = "v0"

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, max_episode_steps: int | None = None,
                 **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("the native vector env does not render; use gym.make(..., render_mode=...) per env")
        if "interface" in kwargs:
            raise ValueError("interface is chosen by the environment id (abs_env/ABS-v0 or abs_env/ABS-v1)")
        self.core = ABSCore(int(num_envs), interface=self.interface, **kwargs)
        self.num_envs = int(num_envs)
        self.single_action_space = action_space(self.core.action_mode)
        self.single_observation_space = observation_space(self.core.obs_size)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._needs_reset = np.ones(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every environment; seed: an int (env i gets seed + i), a list of N seeds, or None;
        options: None or {} (abs_env.interface.check_reset_options: unknown keys raise ValueError)."""
        I.check_reset_options(options, f"abs_env/ABS-{self.interface}")
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: expected {n} seeds, got {len(seeds)}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self.core.reset(np.arange(n), self._rngs)
        self._needs_reset[:] = False
        return self.core.obs.copy(), self._infos(np.ones(n, dtype=bool))

    def step(self, actions):
        n = self.num_envs
        a = check_actions(actions, self.core.action_mode, n)
        active = ~self._needs_reset
        rewards, terminated, truncated, metrics = self.core.step(a, active)
        resetting = np.flatnonzero(self._needs_reset)
        if resetting.size:
            self.core.reset(resetting, [self._rngs[i] for i in resetting])
        rewards = np.where(active, rewards, 0.0)
        terminated = terminated & active
        truncated = truncated & active
        infos = self._infos(np.ones(n, dtype=bool))
        done = terminated | truncated
        if done.any():
            infos["episode_metrics"] = metrics
            infos["_episode_metrics"] = done
            for k, v in metrics.items():
                infos[k] = v
                infos[f"_{k}"] = done
        self._needs_reset = done
        return self.core.obs.copy(), rewards.astype(np.float64), terminated, truncated, infos

    def _infos(self, mask: np.ndarray) -> dict[str, Any]:
        core = self.core
        est = core.est
        estimate = {k: v.copy() for k, v in est.items() if k != "std"}
        estimate["std"] = {k: v.copy() for k, v in est["std"].items()}
        return {"true": {k: np.array(core.truth[k]) for k in TRUE_KEYS}, "_true": mask,
                "estimate": estimate, "_estimate": mask}


class ABSVectorEnvV1(ABSVectorEnv):
    """``gymnasium.make_vec("abs_env/ABS-v1", num_envs=N)``: keyword arguments as
    :class:`abs_env.env.ABSEnvV1`; max_episode_steps (default: the scenario's longest episode)
    truncates every episode no later than that many steps. ``reset`` accepts no options; the
    infos of a reset, and of the steps that autoreset an environment, carry ``scenario`` (a dict of
    arrays, masked by ``_scenario``) as the single environment's reset info does."""

    interface = "v1"

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, max_episode_steps: int | None = None,
                 **kwargs: Any) -> None:
        super().__init__(num_envs, render_mode, None, **kwargs)
        if max_episode_steps is not None:
            if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) \
                    or max_episode_steps < 1:
                raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
            self.core.step_limit = int(max_episode_steps)
        self.max_episode_steps = min(self.core.max_episode_steps, self.core.step_limit or self.core.max_episode_steps)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.core.control_dt}

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        obs, infos = super().reset(seed=seed, options=options)
        return obs, self._scenario_infos(infos, range(self.num_envs))

    def step(self, actions):
        resetting = np.flatnonzero(self._needs_reset)
        obs, rewards, terminated, truncated, infos = super().step(actions)
        return obs, rewards, terminated, truncated, self._scenario_infos(infos, resetting)

    def _scenario_infos(self, infos: dict, indices) -> dict:
        for i in indices:
            infos = self._add_info(infos, {"scenario": self.core.scenario_info(int(i))}, int(i))
        return infos
