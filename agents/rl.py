"""Reinforcement-learning braking agent with the common controller interface (SPEC §9).

``RLAgent`` wraps a Stable-Baselines3 model and the observation statistics of the
``VecNormalize`` it was trained under: ``predict`` takes the environment's raw observation
(one or a batch) and returns actions in [-1, 1]; ``act`` takes the decoded observation
(``abs_env.decode_obs``) and returns the brake torque command (4,) in N m, like every
classical controller. The interface (``ABS-v0``: 30 observations and torque actions; ``ABS-v1``:
38 observations and actions as a fraction of the driver's demand) is read from the model's
observation space: ``env_id`` names the environment the policy acts in.
``load_pretrained()`` loads the policy shipped in ``agents/pretrained``.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Literal

import numpy as np

import abs_env
from abs_env import interface as I
from abs_env import observation as O
from abs_env import wheels as W
from abs_env.vehicle import VehicleParams

BRAKE_MAX = VehicleParams.paper_sedan().brake_max  # N m per wheel: the torque action's full scale
PRETRAINED_DIR = Path(__file__).with_name("pretrained")
ALGOS = ("ppo", "sac")


def _algo_class(algo: str):
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    if algo not in classes:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    return classes[algo]


def _algo_of(model_path: Path) -> str:
    """ppo or sac, from the algorithm parameters stored in an SB3 model file."""
    from stable_baselines3.common.save_util import load_from_zip_file

    try:
        data, _, _ = load_from_zip_file(model_path, device="cpu", load_data=True)
    except Exception as err:  # a zip SB3 cannot read: say which file
        raise ValueError(f"model_path: {model_path} is not a Stable-Baselines3 model ({err})") from err
    if "buffer_size" in data and "target_entropy" in data:
        return "sac"
    if "n_steps" in data and "clip_range" in data:
        return "ppo"
    raise ValueError(f"model_path: {model_path} is neither a PPO nor a SAC model; valid algos: {', '.join(ALGOS)}")


def vecnormalize_beside(model_path: str | Path) -> Path:
    """The VecNormalize statistics saved with a model file of a run folder: ``best_model.zip`` pairs
    with ``best_vecnormalize.pkl``, a checkpoint ``rl_model_<N>_steps.zip`` with
    ``rl_model_vecnormalize_<N>_steps.pkl``, any other ``<name>.zip`` with ``vecnormalize.pkl``."""
    import re

    model_path = Path(model_path)
    if model_path.name == "best_model.zip":
        return model_path.with_name("best_vecnormalize.pkl")
    m = re.fullmatch(r"(.*)_(\d+)_steps\.zip", model_path.name)
    if m:
        return model_path.with_name(f"{m.group(1)}_vecnormalize_{m.group(2)}_steps.pkl")
    return model_path.with_name("vecnormalize.pkl")


def vecnormalize_candidates(model_path: str | Path) -> list[Path]:
    """Where the VecNormalize statistics of a model file may be, in the order searched: the file
    of SB3 and ``abs-env train`` run folders (:func:`vecnormalize_beside`), then RL Zoo's
    ``<run>/<env>/vecnormalize.pkl``, ``<env>`` being the model's name (the final model
    ``<run>/<env>.zip``) or, in a run folder ``<env>_<N>``, its env part (``best_model.zip``, checkpoints)."""
    model_path = Path(model_path)
    run = model_path.parent
    paths = [vecnormalize_beside(model_path), run / model_path.stem / "vecnormalize.pkl"]
    env, _, run_id = run.name.rpartition("_")
    if env and run_id.isdigit():
        paths.append(run / env / "vecnormalize.pkl")
    return list(dict.fromkeys(paths))


def find_vecnormalize(model_path: str | Path) -> Path:
    """The first of :func:`vecnormalize_candidates` that exists; ValueError naming them all if none does."""
    paths = vecnormalize_candidates(model_path)
    for path in paths:
        if path.is_file():
            return path
    raise ValueError(f"no VecNormalize statistics found for {model_path}; searched {', '.join(map(str, paths))}. "
                     "Pass the file (abs-env evaluate --vecnormalize PATH, RLAgent.load(model, vecnormalize=PATH)) "
                     "or, for a model trained without observation normalisation, --no-vecnormalize "
                     "(vecnormalize=False)")


def _read_vecnormalize(path: Path):
    """The ``VecNormalize`` pickled in ``path`` (ValueError if it holds anything else)."""
    from stable_baselines3.common.vec_env import VecNormalize

    try:
        with path.open("rb") as f:
            vn = pickle.load(f)
    except Exception as err:  # not a pickle, or of a class this environment lacks: say which file
        raise ValueError(f"vecnormalize: {path} is not a VecNormalize file ({err})") from err
    if not isinstance(vn, VecNormalize):
        raise ValueError(f"vecnormalize: {path} holds a {type(vn).__name__}, not a VecNormalize")
    return vn


class RLAgent:
    """A trained SB3 policy acting on the environment's observation.

    model: an SB3 algorithm (PPO or SAC); obs_rms: the ``VecNormalize.obs_rms`` it was trained
    with (None if it was trained without observation normalisation); clip_obs and epsilon as
    in ``VecNormalize``.
    """

    name = "rl"

    def __init__(self, model, obs_rms=None, clip_obs: float = 10.0, epsilon: float = 1e-8) -> None:
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)

    @classmethod
    def load(cls, model_path: str | Path, vecnormalize: str | Path | Literal[False] | None = None,
             algo: str | None = None) -> "RLAgent":
        """Load a model file with the VecNormalize statistics it was trained under.

        vecnormalize: the statistics file; None finds it beside the model (:func:`find_vecnormalize`:
        ValueError naming the paths searched if it is in none); False for a model trained without
        observation normalisation. algo: ppo or sac; None reads it from the saved policy class.
        """
        model_path = Path(model_path)
        if not model_path.is_file():
            raise ValueError(f"model_path: no such file {model_path}")
        if vecnormalize is None:
            vn_path = find_vecnormalize(model_path)
        elif vecnormalize is False:
            vn_path = None
        else:
            vn_path = Path(vecnormalize)
            if not vn_path.is_file():
                raise ValueError(f"vecnormalize: no such file {vn_path}")
        model = _algo_class(algo or _algo_of(model_path)).load(model_path, device="cpu")
        return cls(model) if vn_path is None else cls.normalised(model, _read_vecnormalize(vn_path))

    @classmethod
    def normalised(cls, model, vn) -> "RLAgent":
        """The agent of ``model`` with the observation statistics of the ``VecNormalize`` ``vn`` (None: none)."""
        if vn is None:
            return cls(model)
        return cls(model, vn.obs_rms if vn.norm_obs else None, vn.clip_obs, vn.epsilon)

    @property
    def wheel_shared(self) -> bool:
        """Whether the policy is one wheel's law (``abs_env.wheels``: a wheel view in, that wheel's action
        out), applied to each of the four wheels."""
        return self.model.observation_space.shape[-1] == W.WHEEL_OBS_SIZE

    @property
    def interface(self) -> str:
        """"v1" for a policy trained on ``abs_env/ABS-v1`` (38 observations, or wheel-shared), else "v0"."""
        return "v1" if self.wheel_shared or self.model.observation_space.shape[-1] == O.OBS_SIZE_V1 else "v0"

    @property
    def env_id(self) -> str:
        """The environment id the policy acts in (``abs_env.ENV_ID`` or ``abs_env.ENV_ID_V1``)."""
        return abs_env.ENV_ID_V1 if self.interface == "v1" else abs_env.ENV_ID

    def reset(self) -> None:
        """The policy is memoryless: nothing to forget."""

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training (VecNormalize's transform)."""
        obs = np.asarray(obs, dtype=np.float32)
        if self.obs_rms is None:
            return obs
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, observation: np.ndarray, state=None, episode_start=None, deterministic: bool = True):
        """SB3 policy interface on the environment's observation (one or a batch): actions (4,) or (N, 4) in
        [-1, 1] and the (unused) state. A wheel-shared policy acts on each wheel's view of it, and its rates
        become ABS-v1 actions (``abs_env.wheels.rate_to_action``)."""
        if not self.wheel_shared:
            action, _ = self.model.predict(self.normalise(observation), deterministic=deterministic)
            return np.clip(action, -1.0, 1.0).astype(np.float32), state
        views = W.wheel_observations(observation)
        rate, _ = self.model.predict(self.normalise(views.reshape(-1, W.WHEEL_OBS_SIZE)), deterministic=deterministic)
        return W.rate_to_action(observation, np.asarray(rate).reshape(views.shape[:-1])), state

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Brake torque command (4,) in N m from the decoded observation (``abs_env.decode_obs`` of the
        policy's own environment: an ABS-v1 policy needs the v1 entries ``action`` and ``mu_used``)."""
        v1 = self.interface == "v1"
        slices, scale = (O.SLICES_V1, O.SCALE_VECTOR_V1) if v1 else (O.SLICES, O.SCALE_VECTOR)
        missing = sorted(set(slices) - set(obs))
        if missing:
            raise ValueError(f"act: the observation lacks {missing} (an {self.env_id} policy needs its own "
                             "environment's observation)")
        flat = np.zeros(scale.size)
        for name, where in slices.items():
            flat[where] = obs[name]
        flat = np.clip(flat / scale, -O.OBS_LIMIT, O.OBS_LIMIT)
        action = self.predict(flat)[0].astype(float)
        if v1:
            return I.action_to_fraction(action) * np.asarray(obs["demand"], dtype=float)
        return (action + 1.0) / 2.0 * BRAKE_MAX


def load_pretrained(directory: str | Path = PRETRAINED_DIR) -> RLAgent:
    """The policy shipped with the package (``agents/pretrained/model.zip`` + ``vecnormalize.pkl``)."""
    return RLAgent.load(Path(directory) / "model.zip")

