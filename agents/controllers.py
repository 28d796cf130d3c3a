"""Classical ABS controllers with one interface (SPEC §9).

Every controller acts only on the decoded observation (``abs_env.decode_obs``), the information
an RL agent has: ``act(obs_dict) -> (4,) brake torque command, N m``; ``predict`` maps that to
the environment's torque action in [-1, 1] like an SB3 policy. The environment then caps the
command at the driver's demand (ABS can only reduce pressure).

Slip dynamics used for the gains (quarter car, per wheel): with ω̇ = (R Fx - Tb) / Iw and
λ = 1 - R ω / v, dλ/dt ≈ R (Tb - R Fx) / (Iw v), so a torque change ΔTb moves the slip at
R / (Iw v) per second: gains are scheduled with speed as Iw v / R.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abs_env import decode_obs
from abs_env.vehicle import VehicleParams

_P = VehicleParams.paper_sedan()
BRAKE_MAX = _P.brake_max  # N m per wheel, the torque action's full scale


class Controller:
    """Base: ``reset()``, ``act(obs_dict)`` (N m), and an SB3-style ``predict``."""

    name = "controller"

    def reset(self) -> None:
        """Forget the episode's state (integrators, phases)."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError

    def predict(self, observation: np.ndarray, state=None, episode_start=None, deterministic: bool = True):
        """SB3 policy interface: (4,) or (N, 4) torque actions in [-1, 1] and the (unused) state."""
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self._action(self.act(decode_obs(obs))), state
        return np.stack([self._action(self.act(decode_obs(o))) for o in obs]), state

    @staticmethod
    def _action(torque: np.ndarray) -> np.ndarray:
        return (2.0 * np.clip(torque, 0.0, BRAKE_MAX) / BRAKE_MAX - 1.0).astype(np.float32)


class NoABS(Controller):
    """Pass-through: the driver's demand reaches the brakes (wheels lock under hard braking)."""

    name = "no_abs"

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.array(obs["demand"], dtype=float)


@dataclass
class _SlipLoop:
    """Shared parameters of the slip-regulating controllers.

    target_slip: braking slip set-point [-]; cutoff_speed: below this vehicle speed (m/s) the
    driver's demand passes unmodulated (slip is ill-defined near standstill); radius Rw [m] and
    inertia Iw [kg m²] of the wheels; dt: control period [s].
    """

    target_slip: float = 0.12
    cutoff_speed: float = 3.0
    radius: float = _P.wheel_radius
    inertia: float = _P.wheel_inertia
    dt: float = 0.01

    def __post_init__(self) -> None:
        if not 0.01 <= self.target_slip <= 0.5:
            raise ValueError(f"target_slip must be in [0.01, 0.5], got {self.target_slip}")
        if not 0.0 <= self.cutoff_speed <= 20.0:
            raise ValueError(f"cutoff_speed must be in [0, 20] m/s, got {self.cutoff_speed}")
        if not 0.0 < self.dt <= 0.1:
            raise ValueError(f"dt must be in (0, 0.1] s, got {self.dt}")

    def scale(self, obs: dict) -> float:
        """Torque per unit slip rate, Iw v / R (N m s), at the observed speed."""
        return self.inertia * max(float(obs["vx"]), self.cutoff_speed) / self.radius

    def finish(self, obs: dict, torque: np.ndarray) -> np.ndarray:
        """Limit to [0, demand]; the demand alone below the cut-off speed."""
        demand = np.asarray(obs["demand"], dtype=float)
        if float(obs["vx"]) < self.cutoff_speed:
            return demand
        return np.clip(torque, 0.0, demand)


class FeedbackLinearisation(Controller):
    """Estimated-force feedback linearisation: Tb = Rw F̂x + (Iw v / Rw) k (λ* - λ).

    With the estimator's force F̂x the wheel's torque balance is cancelled and the slip error
    decays at rate k (1/s): dλ/dt = -k (λ - λ*). k: closed-loop rate, 1/s.
    """

    name = "feedback_linearisation"

    def __init__(self, target_slip: float = 0.12, k: float = 30.0, **loop) -> None:
        self.loop = _SlipLoop(target_slip=target_slip, **loop)
        self.k = float(k)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        error = self.loop.target_slip - np.asarray(obs["slip"])
        torque = self.loop.radius * np.asarray(obs["Fx"]) + self.loop.scale(obs) * self.k * error
        return self.loop.finish(obs, torque)


class PISlip(Controller):
    """Gain-scheduled PI slip control with anti-windup and a low-speed cut-off.

    Tb = Rw F̂x + (Iw v / Rw) (kp e + ki ∫e), e = λ* - λ; the integrator stops while the
    command is limited (conditional integration). kp: 1/s, ki: 1/s².
    """

    name = "pi_slip"

    def __init__(self, target_slip: float = 0.12, kp: float = 20.0, ki: float = 200.0, **loop) -> None:
        self.loop = _SlipLoop(target_slip=target_slip, **loop)
        self.kp, self.ki = float(kp), float(ki)
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(4)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        error = self.loop.target_slip - np.asarray(obs["slip"])
        scale = self.loop.scale(obs)
        base = self.loop.radius * np.asarray(obs["Fx"]) + scale * self.kp * error
        trial = self.integral + error * self.loop.dt
        raw = base + scale * self.ki * trial
        limited = self.loop.finish(obs, raw)
        free = (raw == limited) | (np.sign(error) != np.sign(raw - limited))  # integrate unless it winds up
        self.integral = np.where(free, trial, self.integral)
        return self.loop.finish(obs, base + scale * self.ki * self.integral)


class SlidingMode(Controller):
    """Sliding-mode slip control: Tb = Rw F̂x + (Iw v / Rw) η sat((λ* - λ) / Φ).

    η: reaching rate of the slip, 1/s; Φ: boundary layer (slip) that removes chattering.
    """

    name = "sliding_mode"

    def __init__(self, target_slip: float = 0.12, eta: float = 3.0, phi: float = 0.05, **loop) -> None:
        self.loop = _SlipLoop(target_slip=target_slip, **loop)
        if eta <= 0 or phi <= 0:
            raise ValueError("eta and phi must be > 0")
        self.eta, self.phi = float(eta), float(phi)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        s = (self.loop.target_slip - np.asarray(obs["slip"])) / self.phi
        torque = self.loop.radius * np.asarray(obs["Fx"]) + self.loop.scale(obs) * self.eta * np.clip(s, -1.0, 1.0)
        return self.loop.finish(obs, torque)


CONTROLLERS = {c.name: c for c in (NoABS, PISlip, SlidingMode, FeedbackLinearisation)}


def make_controller(name: str, **kwargs) -> Controller:
    """A controller by name (``CONTROLLERS``) with its keyword parameters."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name](**kwargs)
