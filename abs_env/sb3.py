"""Stable-Baselines3 ``VecEnv`` over the batched core: ``PPO("MlpPolicy", abs_env.sb3.make_vec_env(...))``.

SB3 semantics: ``reset()`` returns observations only, ``step`` returns (obs, rewards, dones,
infos) with same-step autoreset: when an episode ends, ``obs`` already holds the next
episode's first observation and ``infos[i]["terminal_observation"]`` the last one;
``infos[i]["TimeLimit.truncated"]`` marks truncation. At episode end the info also carries
the metrics of SPEC §8 (``stopping_distance``, ``efficiency``, ...), for
``VecMonitor(info_keywords=...)``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from abs_env.core import ABSCore
from abs_env.env import action_space, check_actions, observation_space

DEFAULT_INFO_KEYWORDS = ("stopping_distance", "efficiency", "lock_time", "slip_rmse")


class ABSVecEnv(VecEnv):
    """N environments on one batched core, with SB3's VecEnv interface; kwargs as ``ABSEnv``."""

    def __init__(self, num_envs: int = 8, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.core = ABSCore(int(num_envs), **kwargs)
        self.render_mode = None  # the batched core does not render
        super().__init__(int(num_envs), observation_space(self.core.obs_size), action_space(self.core.action_mode))
        self._seeds: list[int | None] = [None] * self.num_envs
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._actions = None

    def reset(self) -> np.ndarray:
        self._rngs = [seeding.np_random(s)[0] for s in self._seeds]
        self._seeds = [None] * self.num_envs
        self.core.reset(np.arange(self.num_envs), self._rngs)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.core.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        a = check_actions(self._actions, self.core.action_mode, self.num_envs)
        rewards, terminated, truncated, metrics = self.core.step(a, np.ones(self.num_envs, dtype=bool))
        done = terminated | truncated
        obs = self.core.obs.copy()
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(done)
        for i in ended:
            info = infos[i]
            info["terminal_observation"] = obs[i].copy()
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            info.update({k: float(v[i]) for k, v in metrics.items()})
        if ended.size:
            self.core.reset(ended, [self._rngs[i] for i in ended])
            obs[ended] = self.core.obs[ended]
        return obs, rewards.astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return self._seeds

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The core's attribute (shared by all environments), else the adapter's own (``render_mode``)."""
        owner = self.core if hasattr(self.core, attr_name) else self
        return [getattr(owner, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.core, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self.core, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_vec_env(num_envs: int = 8, seed: int | None = None, monitor: bool = True,
                 info_keywords: Sequence[str] = DEFAULT_INFO_KEYWORDS, **env_kwargs: Any) -> VecEnv:
    """The SB3 vector env (wrapped in ``VecMonitor`` for episode statistics unless monitor=False)."""
    venv: VecEnv = ABSVecEnv(num_envs, **env_kwargs)
    if seed is not None:
        venv.seed(seed)
    if monitor:
        venv = VecMonitor(venv, info_keywords=tuple(info_keywords))
    return venv
