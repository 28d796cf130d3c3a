"""The learning interface of ``abs_env/ABS-v1`` (its choices and the experiments behind them:
``docs/env_card.md``): the action map, the reward weights and the reset options.

``ABS-v0`` and ``ABS-v1`` share one core (:class:`abs_env.core.ABSCore`); the core's
``interface`` keyword ("v0" or "v1") selects the action map, the observation features and the
reward. ``ABS-v0`` keeps its interface unchanged.

Action (``action_mode="fraction"``, the v1 default): per wheel a in [-1, 1] is the brake
command as a fraction f(a) of the driver's current demand, command = demand * f(a), on a
logarithmic scale (``action_scale="log"``, the default)

    u = (a + 1) / 2,   f = (K**u - 1) / (K - 1),   K = LOG_RANGE = 10,

or linearly (``action_scale="linear"``): f = u. a = +1 (``NEUTRAL_ACTION``) passes the driver's
demand unchanged (a stop without ABS); a = -1 releases the brake; a = 0 gives 1 / (1 + √10) =
0.240 of the demand on the log scale (near what holds a wheel on wet asphalt under full
demand), 1/2 on the linear one. Actions outside [-1, 1] are clipped.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from abs_env.checks import is_real

INTERFACES = ("v0", "v1")
ACTION_SCALES = ("log", "linear")
LOG_RANGE = 10.0
"""K of the logarithmic action scale: f = (K**u - 1) / (K - 1); the command's resolution per unit
of action is K times finer near a released brake than near full demand (chosen against 100 and
the linear map by measurement: docs/env_card.md)."""
NEUTRAL_ACTION = 1.0
"""The v1 action that passes the driver's demand to the brakes unmodulated (no ABS)."""
RESET_OPTIONS: tuple[str, ...] = ()
"""Keys that ``reset(options=...)`` of ABS-v0 and ABS-v1 accepts: none (a non-empty dict is a ValueError)."""


def _log_range(scale: str) -> float:
    if scale not in ACTION_SCALES:
        raise ValueError(f"unknown action_scale {scale!r}; valid: {', '.join(ACTION_SCALES)}")
    return LOG_RANGE if scale == "log" else 1.0


def action_to_fraction(action, scale: str = "log") -> np.ndarray:
    """The fraction (0-1) of the driver's demand that v1 action(s) command (the environment's map)."""
    k = _log_range(scale)
    u = 0.5 * (np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) + 1.0)
    return u if k == 1.0 else (k**u - 1.0) / (k - 1.0)


def fraction_to_action(fraction, scale: str = "log") -> np.ndarray:
    """The v1 action(s) that command `fraction` (clipped to 0-1) of the driver's demand."""
    k = _log_range(scale)
    f = np.clip(np.asarray(fraction, dtype=np.float64), 0.0, 1.0)
    u = f if k == 1.0 else np.log1p(f * (k - 1.0)) / np.log(k)
    return 2.0 * u - 1.0


def torque_to_action(torque, demand, scale: str = "log") -> np.ndarray:
    """A brake torque command (N m, v0's convention: the brakes get min(torque, demand)) as the v1
    action: the fraction torque / demand of the demand, the neutral action where there is no demand.
    An adapter for the classical controllers of ``agents.controllers`` (their ``act``) on ABS-v1."""
    torque = np.asarray(torque, dtype=np.float64)
    demand = np.broadcast_to(np.asarray(demand, dtype=np.float64), torque.shape)
    f = np.where(demand > 0.0, torque / np.where(demand > 0.0, demand, 1.0), 1.0)
    return fraction_to_action(f, scale).astype(np.float32)


def check_reset_options(options, env_id: str = "abs_env/ABS-v1") -> None:
    """``reset(options=...)`` of ABS-v0 and ABS-v1 (one rule): None or a dict of RESET_OPTIONS keys
    (there are none, so an empty dict); anything else is a ValueError."""
    if options is None:
        return
    if not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
    if unknown:
        raise ValueError(f"reset: unknown options {unknown}; {env_id} accepts none (the scenario, noise and "
                         "all other settings are constructor keywords)")


class Weights:
    """Base of the reward-weight dataclasses (v0's ``abs_env.core.RewardWeights``, v1's
    :class:`RewardWeightsV1`). ``from_value``: None -> defaults; a dict of known keys, each a
    finite number >= 0."""

    @classmethod
    def from_value(cls, value):
        if value is None or isinstance(value, cls):
            return value or cls()
        if not isinstance(value, dict):
            raise ValueError(f"reward_weights must be a dict, got {type(value).__name__}")
        valid = tuple(f.name for f in fields(cls))
        unknown = sorted(set(value) - set(valid))
        if unknown:
            raise ValueError(f"reward_weights: unknown keys {unknown}; valid: {', '.join(valid)}")
        for k, v in value.items():
            if not (is_real(v) and np.isfinite(v) and v >= 0):
                raise ValueError(f"reward_weights[{k!r}] must be a finite number >= 0, got {v!r}")
        return cls(**value)


@dataclass(frozen=True)
class RewardWeightsV1(Weights):
    """Reward of ABS-v1 per control step, from truth (docs/env_card.md):

    - distance * Δs / d_ideal
    - τ * (utilisation * Σ_i shortfall_i / 4 + lock * locked_wheels / 4 + slip * Σ_i slip_error_i / 4
           + yaw * |r - r_intended| + heading * |ψ_err|)
    - jerk * |Δa|²
    - distance * v² / (2 μ̄_peak g) / d_ideal   once, on the last step of an episode truncated before the stop

    τ = dt / t_ideal is the step's share of the ideal stop's duration, t_ideal = 2 d_ideal / v0: each
    term is a fraction of the stop, so that a stop's return has the same scale on dry asphalt (about
    3 s) as on ice (30 s and more), and a long low-friction stop does not drown a short one.
    shortfall_i = clip(1 - Fx_i / min(μ_peak,i Fz_i, T_demand,i / R_w), 0, 1) while braking, down
    to the stop (0.1 m/s; the force a perfect ABS under the same driver would use, SPEC §8, that the
    wheel does not: a brake released at walking pace is charged as on the open road); locked:
    slip > 0.9 above 3 m/s; slip_error_i = min(|s_i - s*_i| / s*_i, 1) while the wheel is braked,
    down to the stop, s*_i the peak slip of the tyre curve under it (a shaping term, 0 by default); ψ_err = ∫ (r - r_intended) dt. The last term charges an
    unfinished stop the rest of it at the mean peak friction under the wheels, so that the return
    ranks a stop that runs out of time below one that ends.
    """

    distance: float = 1.0
    utilisation: float = 1.0
    lock: float = 50.0  # all four wheels locked for the whole stop; one wheel for 0.1 s of a 3 s stop: 0.42
    slip: float = 0.0  # all four wheels at no slip (or twice the peak slip and more) for the whole stop
    yaw: float = 0.5  # per rad/s of yaw-rate error held for the whole stop
    heading: float = 3.0  # per rad of heading error (against the driver's intent) held for the whole stop
    jerk: float = 0.0  # per squared change of the action
