"""abs-env: a Gymnasium environment for anti-lock braking research.

Importing the package registers ``abs_env/ABS-v0`` (single env ``abs_env.env:ABSEnv``, native
vector env ``abs_env.vector:ABSVectorEnv``) and ``abs_env/ABS-v1``, the same core with the
learning interface of ``abs_env.interface`` (single env ``abs_env.env:make_v1``, an
``ABSEnvV1`` in ``TimeLimit``; native vector env ``abs_env.vector:ABSVectorEnvV1``; the design and
its measurements: docs/env_card.md). The truth plant is ``abs_env.vehicle``.

A process that has not imported the package (a spawn or forkserver worker) resolves the ids with
the module named in them: ``gym.make("abs_env:abs_env/ABS-v0")`` (or ``"abs_env:abs_env/ABS-v1"``)
imports ``abs_env`` first; Gymnasium 1.x has no registration entry point that would do it.
"""

from importlib import metadata as _metadata

import gymnasium as _gym

from abs_env.observation import decode_obs

try:
    __version__ = _metadata.version("abs-env")
except _metadata.PackageNotFoundError:  # a source tree on sys.path that is not installed
    __version__ = "0.0.0+unknown"

ENV_ID = "abs_env/ABS-v0"
ENV_ID_V1 = "abs_env/ABS-v1"

if ENV_ID not in _gym.registry:
    _gym.register(
        id=ENV_ID,
        entry_point="abs_env.env:ABSEnv",
        vector_entry_point="abs_env.vector:ABSVectorEnv",
        max_episode_steps=None,  # the scenario sets the episode length (the env truncates itself)
    )
if ENV_ID_V1 not in _gym.registry:
    _gym.register(
        id=ENV_ID_V1,
        entry_point="abs_env.env:make_v1",  # adds TimeLimit at the scenario's longest episode
        vector_entry_point="abs_env.vector:ABSVectorEnvV1",
        max_episode_steps=None,  # depends on the scenario and control_dt: set by make_v1 (env.spec.max_episode_steps)
    )
    # ABS-v0 stays on purpose (the shipped policy acts in its interface). Gymnasium warns on every
    # gym.make of an id whose name has a higher registered version ("ABS-v0 is out of date", a
    # DeprecationWarning: an error under -W error); it finds that version through spec.version,
    # so the v1 spec does not declare one. Both ids resolve as usual.
    _gym.registry[ENV_ID_V1].version = None

__all__ = ["ENV_ID", "ENV_ID_V1", "__version__", "decode_obs"]

from abs_env.kernel_cache import refresh as _refresh_kernels  # noqa: E402

_refresh_kernels()  # before any kernel runs: a cache of other sources is dropped (abs_env.kernel_cache)


def __getattr__(name: str):
    """Load the optional submodules on first use (``abs_env.sb3`` imports stable-baselines3 and torch)."""
    if name in ("sb3", "scenarios", "vehicle", "road", "tires"):
        import importlib

        return importlib.import_module(f"abs_env.{name}")
    raise AttributeError(f"module 'abs_env' has no attribute {name!r}")
