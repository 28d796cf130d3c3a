"""abs-env: a Gymnasium environment for anti-lock braking research.

Importing the package registers ``abs_env/ABS-v0`` (single env ``abs_env.env:ABSEnv``, native
vector env ``abs_env.vector:ABSVectorEnv``). The truth plant is ``abs_env.vehicle``.
"""

import gymnasium as _gym

from abs_env.observation import decode_obs

ENV_ID = "abs_env/ABS-v0"

if ENV_ID not in _gym.registry:
    _gym.register(
        id=ENV_ID,
        entry_point="abs_env.env:ABSEnv",
        vector_entry_point="abs_env.vector:ABSVectorEnv",
        max_episode_steps=None,  # the scenario sets the episode length (the env truncates itself)
    )

__all__ = ["ENV_ID", "decode_obs"]


def __getattr__(name: str):
    """Load the optional submodules on first use (``abs_env.sb3`` imports stable-baselines3 and torch)."""
    if name in ("sb3", "scenarios", "vehicle", "road", "tires"):
        import importlib

        return importlib.import_module(f"abs_env.{name}")
    raise AttributeError(f"module 'abs_env' has no attribute {name!r}")
