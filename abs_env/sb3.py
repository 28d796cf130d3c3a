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

from abs_env.core import METRIC_KEYS, ABSCore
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

    def _indices(self, indices) -> list[int]:
        """SB3's indices (None: all, an int, or an iterable of ints) as a list, each checked to be in range."""
        out = list(self._get_indices(indices))
        for i in out:
            if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.num_envs:
                raise ValueError(f"indices: {i!r} is not an environment index in 0..{self.num_envs - 1}")
        return [int(i) for i in out]

    def _owner(self, name: str):
        return self.core if hasattr(self.core, name) else self

    def _all(self, indices, what: str, name: str) -> list[int]:
        """The indices, which must cover every environment: the attributes and methods are the shared core's."""
        idx = self._indices(indices)
        if set(idx) != set(range(self.num_envs)):
            raise ValueError(f"{what} {name!r} with indices={indices!r}: the {self.num_envs} environments share one "
                             "batched core, so its attributes and methods act on all of them; pass indices=None")
        return idx

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The core's attribute (shared by all environments), else the adapter's own (``render_mode``)."""
        owner = self._owner(attr_name)
        return [getattr(owner, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute of the shared core (else of the adapter) for every environment; a ValueError for a
        partial set of indices, which the shared core cannot honour."""
        self._all(indices, "set_attr", attr_name)
        setattr(self._owner(attr_name), attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Call a method of the shared core once (it acts on every environment); its result once per index. A
        ValueError for a partial set of indices."""
        idx = self._all(indices, "env_method", method_name)
        result = getattr(self.core, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def check_info_keywords(info_keywords: Sequence[str]) -> tuple[str, ...]:
    """The episode metrics (``abs_env.core.METRIC_KEYS``) for ``VecMonitor`` as a tuple; others are a
    ValueError here, not at the first episode end."""
    if isinstance(info_keywords, str):
        raise ValueError(f"info_keywords must be a sequence of metric names, not the string {info_keywords!r}")
    info_keywords = tuple(info_keywords)
    bad = [k for k in info_keywords if k not in METRIC_KEYS]
    if bad:
        raise ValueError(f"info_keywords: unknown {bad}; valid: {', '.join(METRIC_KEYS)}")
    return info_keywords


def make_vec_env(num_envs: int = 8, seed: int | None = None, monitor: bool = True,
                 info_keywords: Sequence[str] = DEFAULT_INFO_KEYWORDS, **env_kwargs: Any) -> VecEnv:
    """The SB3 vector env (wrapped in ``VecMonitor`` for episode statistics unless monitor=False).

    info_keywords: episode metrics (``abs_env.core.METRIC_KEYS``) that ``VecMonitor`` records."""
    info_keywords = check_info_keywords(info_keywords)
    venv: VecEnv = ABSVecEnv(num_envs, **env_kwargs)
    if seed is not None:
        venv.seed(seed)
    if monitor:
        venv = VecMonitor(venv, info_keywords=tuple(info_keywords))
    return venv
