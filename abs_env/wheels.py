"""One braking law shared by the four wheels: every wheel of an ``ABS-v1`` vehicle as its own agent.

A wheel-shared policy maps one wheel's view of the car to that wheel's action. :class:`WheelVecEnv`
runs N vehicles on one batched core and shows Stable-Baselines3 4 N environments, one per wheel,
so that one small network is trained on four samples per vehicle step and learns a law that does
not depend on which wheel it drives. :func:`wheel_observations` turns ABS-v1 observations into
wheel views and :func:`rate_to_action` the policy's actions into ABS-v1 actions;
``agents.rl.RLAgent`` applies a wheel-shared policy to a vehicle through both.

Action: a rate of the brake fraction. ABS-v1 commands a fraction f of the driver's demand
(``abs_env.interface``); a wheel-shared action b in [-1, 1] moves it,

    f = clip(f_last + RATE * b, 0, 1),

f_last being the fraction of the last step, which the ABS-v1 observation carries (its ``action``
entries; 1, the driver's demand, at reset). b = 0 holds the brake, b > 0 builds, b < 0 dumps, as
an ABS valve does; the same law holds a wheel at its peak slip on every surface, where a fraction
that does must differ from dry asphalt (about 0.8) to ice (about 0.04). The policy stays a
function of the observation: no state outside the environment.

Wheel view (float32, WHEEL_OBS_SIZE = 18 entries, from the ABS-v1 observation of the vehicle,
scales as in ``abs_env.observation``):

| index | entries |
|---|---|
| 0–7 | the wheel's own slip, Fx, wheel_speed, wheel_accel, torque, demand, action, mu_used |
| 8–10 | the same-axle wheel's slip, action and mu_used |
| 11–16 | vx, vy, r, ax, ay, steer, with vy, r, ay and steer negated for a right-hand wheel |
| 17 | +1 on the front axle, -1 on the rear |

The negation mirrors the car for the right-hand wheels: a left wheel in a left turn and a right
wheel in a right turn see the same view. Reward of wheel i: the vehicle's ABS-v1 reward, with
the vehicle's mean wheel charge (utilisation shortfall and lock, ``RewardWeightsV1``) replaced
by wheel i's own, so that the four wheels' rewards average to the vehicle's.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from abs_env import observation as O
from abs_env.interface import action_to_fraction, fraction_to_action
from abs_env.sb3 import ABSVecEnv, check_info_keywords, DEFAULT_INFO_KEYWORDS

OWN_FIELDS = ("slip", "Fx", "wheel_speed", "wheel_accel", "torque", "demand", "action", "mu_used")
PARTNER_FIELDS = ("slip", "action", "mu_used")
MIRRORED = ("vy", "r", "ay", "steer")
WHEEL_OBS_SIZE = len(OWN_FIELDS) + len(PARTNER_FIELDS) + len(O.GLOBAL_FIELDS) + 1
PARTNER = np.array([1, 0, 3, 2])  # fl-fr, rl-rr
SIDE = np.array([1.0, -1.0, 1.0, -1.0], dtype=np.float32)  # +1 left, -1 right
AXLE = np.array([1.0, 1.0, -1.0, -1.0], dtype=np.float32)  # +1 front, -1 rear
RATE = 0.2
"""Change of the brake fraction per control step at a wheel-shared action of ±1 (0 to the full
demand in five steps, 50 ms at the default control rate)."""


def rate_to_action(obs: np.ndarray, rate_action: np.ndarray) -> np.ndarray:
    """ABS-v1 actions (float32, shape of ``rate_action``: (4,) or (N, 4)) of wheel-shared actions on
    [-1, 1] (clipped), from the ABS-v1 observation(s) they answer (their last fractions)."""
    obs = np.asarray(obs, dtype=np.float32)
    rate_action = np.clip(np.asarray(rate_action, dtype=np.float64), -1.0, 1.0)
    last = action_to_fraction(obs[..., O.SLICES_V1["action"]])
    if last.shape != rate_action.shape:
        raise ValueError(f"rate_action must have one entry per wheel of each observation, shape {last.shape}, "
                         f"got {rate_action.shape}")
    return fraction_to_action(np.clip(last + RATE * rate_action, 0.0, 1.0)).astype(np.float32)


def wheel_observations(obs: np.ndarray) -> np.ndarray:
    """Wheel views (4, WHEEL_OBS_SIZE) of one ABS-v1 observation (38,), or (N, 4, WHEEL_OBS_SIZE)
    of a batch (N, 38); the wheels in the order fl, fr, rl, rr."""
    obs = np.asarray(obs, dtype=np.float32)
    if obs.shape[-1:] != (O.OBS_SIZE_V1,) or obs.ndim not in (1, 2):
        raise ValueError(f"obs must be an ABS-v1 observation ({O.OBS_SIZE_V1},) or a batch (N, {O.OBS_SIZE_V1}), "
                         f"got shape {obs.shape}")
    batch = obs.reshape(-1, O.OBS_SIZE_V1)
    out = np.empty((batch.shape[0], 4, WHEEL_OBS_SIZE), dtype=np.float32)
    k = 0
    for name in OWN_FIELDS:
        out[:, :, k] = batch[:, O.SLICES_V1[name]]
        k += 1
    for name in PARTNER_FIELDS:
        out[:, :, k] = batch[:, O.SLICES_V1[name]][:, PARTNER]
        k += 1
    for name in O.GLOBAL_FIELDS:
        value = batch[:, O.SLICES_V1[name], None]
        out[:, :, k] = value * SIDE if name in MIRRORED else value
        k += 1
    out[:, :, k] = AXLE
    return out[0] if obs.ndim == 1 else out


def wheel_observation_space() -> spaces.Box:
    """The Box of one wheel view."""
    return spaces.Box(-O.OBS_LIMIT, O.OBS_LIMIT, (WHEEL_OBS_SIZE,), np.float32)


class WheelVecEnv(VecEnv):
    """SB3 VecEnv of the 4 N wheels of N ABS-v1 vehicles (wheel 4 n + i is wheel i of vehicle n);
    actions (4 N, 1) on [-1, 1], rates of the brake fraction (:func:`rate_to_action`); kwargs as
    ``ABSVecEnv`` (``interface`` is always "v1", with ``action_mode="fraction"`` and
    ``action_scale="log"``, the map :func:`rate_to_action` inverts). The four
    wheels of a vehicle end their episodes together and each gets the vehicle's episode metrics
    in its info."""

    def __init__(self, num_vehicles: int = 4, **kwargs: Any) -> None:
        for key, value in (("interface", "v1"), ("action_mode", "fraction"), ("action_scale", "log")):
            if kwargs.get(key, value) != value:
                raise ValueError(f"WheelVecEnv: {key} must be {value!r} (wheel-shared policies act on ABS-v1's log-scale "
                                 f"fraction of the demand), got {kwargs[key]!r}")
        kwargs["interface"] = "v1"
        self.vehicles = ABSVecEnv(num_vehicles, **kwargs)
        self.core = self.vehicles.core
        self.render_mode = None
        super().__init__(4 * self.vehicles.num_envs, wheel_observation_space(),
                         spaces.Box(-1.0, 1.0, (1,), np.float32))
        self._actions = None

    def reset(self) -> np.ndarray:
        self._obs = self.vehicles.reset()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return wheel_observations(self._obs).reshape(self.num_envs, WHEEL_OBS_SIZE)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds the vehicles (seed + n for vehicle n); one per wheel is returned."""
        return list(np.repeat(np.array(self.vehicles.seed(seed), dtype=object), 4))

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.float32)
        if actions.size != self.num_envs:
            raise ValueError(f"actions must have one entry per wheel ({self.num_envs}), got shape {actions.shape}")
        self._actions = rate_to_action(self._obs, actions.reshape(self.vehicles.num_envs, 4))

    def step_wait(self):
        obs, reward, done, infos = self.vehicles.step(self._actions)
        self._obs = obs
        charge = self.core.wheel_charge
        wheel_reward = reward[:, None] + charge.mean(axis=1, keepdims=True) - charge
        wheel_infos: list[dict] = []
        for info in infos:
            last = info.get("terminal_observation")
            views = None if last is None else wheel_observations(last)
            for i in range(4):
                own = dict(info)
                if views is not None:
                    own["terminal_observation"] = views[i]
                wheel_infos.append(own)
        return (wheel_observations(obs).reshape(self.num_envs, WHEEL_OBS_SIZE),
                wheel_reward.reshape(-1).astype(np.float32), np.repeat(done, 4), wheel_infos)

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The shared core's attribute (or the adapter's own), once per wheel index."""
        owner = self.core if hasattr(self.core, attr_name) else self
        return [getattr(owner, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise ValueError(f"set_attr {attr_name!r}: the wheels share one batched core; set it on .core")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise ValueError(f"env_method {method_name!r}: the wheels share one batched core; call it on .core")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_wheel_vec_env(num_vehicles: int = 4, seed: int | None = None, monitor: bool = True,
                       info_keywords: Sequence[str] = DEFAULT_INFO_KEYWORDS, **env_kwargs: Any) -> VecEnv:
    """The wheel VecEnv of ``num_vehicles`` vehicles (``VecMonitor``-wrapped unless monitor=False: it
    counts each vehicle's episode once per wheel, four equal entries)."""
    info_keywords = check_info_keywords(info_keywords)
    venv: VecEnv = WheelVecEnv(num_vehicles, **env_kwargs)
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv, info_keywords=info_keywords) if monitor else venv
