"""Classical ABS controllers with one interface (SPEC §9).

Every controller acts only on the decoded observation (``abs_env.decode_obs``), the information
an RL agent has: ``act(obs_dict) -> (4,) brake torque command, N m``; ``predict`` maps that to
the environment's torque action in [-1, 1] like an SB3 policy. The environment then caps the
command at the driver's demand (ABS can only reduce pressure).

Slip dynamics used for the gains (quarter car, per wheel): with ω̇ = (R Fx - Tb) / Iw and
λ = 1 - R ω / v, dλ/dt ≈ R (Tb - R Fx) / (Iw v), so a torque change ΔTb moves the slip at
R / (Iw v) per second: gains are scheduled with speed as Iw v / R.

Every controller takes the control period ``dt`` (s, the environment's ``control_dt``, default
0.01) as a keyword: its filters, windows and timers are set in seconds and converted with it,
so it behaves the same in seconds at any period. Every keyword is range-checked
(:func:`_check`); :func:`controller_parameters` lists a controller's keywords and defaults.
"""

from __future__ import annotations

import inspect
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from abs_env import decode_obs
from abs_env.checks import is_real
from abs_env.metrics import surface_peak
from abs_env.road import SURFACE_NAMES, SURFACES
from abs_env.tires import get_tire
from abs_env.vehicle import VehicleParams
from abs_env.vehicle.params import GRAVITY

_P = VehicleParams.paper_sedan()
BRAKE_MAX = _P.brake_max  # N m per wheel, the torque action's full scale


DT_RANGE = (0.001, 0.02)  # s: the control periods the environment allows (``control_dt``)


def _check(name: str, value, lo: float, hi: float, unit: str = "", inf_ok: bool = False) -> float:
    """``value`` as a float if it is a real number (not a bool) in [lo, hi] (or inf where
    ``inf_ok``); otherwise ValueError naming the parameter and its range."""
    if not (is_real(value) and (lo <= value <= hi or (inf_ok and value == math.inf))):
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}]{unit}{' or inf' if inf_ok else ''}, "
                         f"got {value!r}")
    return float(value)


_TRANSFER_SIGN = np.array([-1.0, -1.0, 1.0, 1.0])  # longitudinal load transfer: front off, rear on


def _peak_table() -> tuple[np.ndarray, np.ndarray]:
    """The default (STI) tyre's pure-braking peak on each named surface: peak friction (ascending)
    and the slip (> 0) where it lies, the curve a surface-following set-point reads."""
    tire, load = get_tire("sti"), float(_P.static_wheel_loads.mean())
    peaks = sorted(surface_peak(tire, load, mu, SURFACE_NAMES.index(name))[::-1] for name, mu in SURFACES.items())
    return np.array([mu for mu, _ in peaks]), np.array([slip for _, slip in peaks])


PEAK_MU, PEAK_SLIP = _peak_table()


def _wheel_loads(ax: float) -> np.ndarray:
    """Vertical wheel loads (4,) N: static plus the longitudinal transfer m ax h / 2L from the
    measured ax (> 0 onto the rear while braking), at least 10 % of the static load."""
    transfer = _P.mass * ax * _P.cg_height / (2.0 * _P.wheelbase)
    return np.maximum(_P.static_wheel_loads + transfer * _TRANSFER_SIGN, 0.1 * _P.static_wheel_loads)


def _slope_weights(n: int, dt: float) -> np.ndarray:
    """Weights (n,) whose dot product with n samples dt s apart is their least-squares slope (n >= 2)."""
    t = np.arange(n) * dt
    return (t - t.mean()) / ((t - t.mean()) ** 2).sum()


class Controller:
    """Base: ``reset()``, ``act(obs_dict)`` (N m), and an SB3-style ``predict``.

    A controller keeps per-vehicle state (filters, integrators, phases) unless ``stateless``:
    ``predict`` takes one observation (or a batch of one), not a batch of vehicles.
    """

    name = "controller"
    stateless = False

    def reset(self) -> None:
        """Forget the episode's state (integrators, phases)."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError

    def predict(self, observation: np.ndarray, state=None, episode_start=None, deterministic: bool = True):
        """SB3 policy interface: (4,) or (1, 4) torque actions in [-1, 1] and the (unused) state.

        A batch (N, obs) of more than one vehicle is a ValueError unless the controller is
        ``stateless``: one controller's state would mix the vehicles."""
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self._action(self.act(decode_obs(obs))), state
        if obs.ndim != 2:
            raise ValueError(f"{self.name}: observation must be (obs,) or (N, obs), got shape {obs.shape}")
        if len(obs) > 1 and not self.stateless:
            raise ValueError(f"{self.name}: predict got a batch of {len(obs)} observations, but the controller keeps "
                             "per-vehicle state (filters, integrators, phases); make one controller per "
                             "environment, as agents.harness does")
        return np.stack([self._action(self.act(decode_obs(o))) for o in obs]), state

    @staticmethod
    def _action(torque: np.ndarray) -> np.ndarray:
        return (2.0 * np.clip(torque, 0.0, BRAKE_MAX) / BRAKE_MAX - 1.0).astype(np.float32)


class NoABS(Controller):
    """Pass-through: the driver's demand reaches the brakes (wheels lock under hard braking)."""

    name = "no_abs"
    stateless = True

    def __init__(self, dt: float = 0.01) -> None:
        self.dt = _check("dt", dt, *DT_RANGE, "s")  # accepted for the common interface, unused

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.array(obs["demand"], dtype=float)


class YawControl:
    """Yaw-moment control on split friction, on top of any torque law (steering held or not).

    The yaw-rate error e = r - r_ref against the driver's intent r_ref = vx δ / (L + K vx² / g)
    (K: understeer gradient, rad/g), less a dead band of ±``deadband`` rad/s for model error,
    and its integral, the heading error, set a corrective torque
    M = k_heading ∫e + k_rate e (N m) taken off the wheels of the side that yaws the car: the
    left wheels while the car turns left too much (M > 0), the right ones otherwise. The
    slip-controlled side keeps braking at its peak; the other side gives up what keeps the car
    straight. k_heading: N m/rad in [0, 1e6]; k_rate: N m/(rad/s) in [0, 1e6]; 0 and 0 switch it
    off; deadband in [0, 1] rad/s; understeer in [0, 0.2] rad/g; dt: control period, s.
    """

    def __init__(self, k_heading: float = 50000.0, k_rate: float = 20000.0, deadband: float = 0.03,
                 understeer: float = 0.0207, dt: float = 0.01) -> None:
        self.k_heading = _check("k_heading", k_heading, 0.0, 1e6, "N m/rad")
        self.k_rate = _check("k_rate", k_rate, 0.0, 1e6, "N m/(rad/s)")
        self.deadband = _check("deadband", deadband, 0.0, 1.0, "rad/s")
        self.understeer = _check("understeer", understeer, 0.0, 0.2, "rad/g")
        self.dt = _check("dt", dt, *DT_RANGE, "s")
        self.reset()

    def reset(self) -> None:
        self.heading_error = 0.0

    def apply(self, obs: dict[str, np.ndarray], torque: np.ndarray) -> np.ndarray:
        """The torque (4,) N m with the corrective moment taken off one side (never below 0)."""
        vx = float(obs["vx"])
        r_ref = vx * float(obs["steer"]) / (_P.wheelbase + self.understeer * vx * vx / GRAVITY)
        error = float(obs["r"]) - r_ref
        error -= float(np.clip(error, -self.deadband, self.deadband))
        self.heading_error += error * self.dt
        moment = self.k_heading * self.heading_error + self.k_rate * error
        out = np.array(torque, dtype=float)
        side = [0, 2] if moment > 0 else [1, 3]
        out[side] = np.maximum(out[side] - abs(moment), 0.0)
        return out


class SpeedProbe:
    """Keeps the speed estimate anchored under sustained ABS braking, as production ABS does.

    The estimator's speed is anchored by wheels in the tyre's linear range (its velocity link):
    there a wheel's slip is its force over the slip stiffness, so its speed is the car's. Beyond
    it, and on low friction a slip of a few per cent is already far beyond it (the tyre is
    saturated), a braked wheel carries no speed information: the estimate dead-reckons, or
    worse follows the braked wheels, and a slip loop follows it. So a wheel counts as an anchor
    once its estimated slip λ̂ has been below ``anchor_slip`` and in agreement with its estimated
    friction use μ̂ = F̂x / Fz under the linear tyre, |λ̂ - μ̂ / slip_stiffness| < ``anchor_tol``,
    for ``window`` s (not a single noisy sample; an unbraked wheel, μ̂ ≈ 0, is one on any road).

    After ``probe_after`` s of ABS control (some wheel's command held more than ``free_torque``
    N m below the driver's demand) on low and medium friction (measured deceleration below
    ``probe_decel`` m/s², friction up to about 0.5: long stops, where dead reckoning drifts, the
    more so with a payload the estimator does not know of; a high-friction stop is over in a few
    seconds and a released wheel there upsets the yaw balance) without an anchor, one rear wheel
    (alternating) is released until it has spun up to the car's speed or ``probe_max`` s have
    passed. Spin-up is over when the wheel's estimated slip is below ``anchor_slip`` and its
    acceleration over the last ``window`` s (least-squares slope of its speed) exceeds the
    measured ax by less than ``settle_accel`` m/s²: the slip alone is not enough, a low speed
    estimate makes it small while the wheel still slips. Spin-up takes about λ v Iw / (Rw² μ Fz): 0.5 s from λ = 0.12 at
    50 km/h on ice, a few hundredths on asphalt. probe_after = inf switches it off. Times in s,
    dt the control period; the windows are converted to periods with it.
    """

    def __init__(self, probe_after: float = 1.0, probe_max: float = 1.5, anchor_slip: float = 0.03,
                 anchor_tol: float = 0.01, slip_stiffness: float = 20.0, window: float = 0.1,
                 settle_accel: float = 1.5, free_torque: float = 20.0, probe_decel: float = 5.0,
                 dt: float = 0.01) -> None:
        self.probe_after = _check("probe_after", probe_after, 0.001, 100.0, "s", inf_ok=True)
        self.probe_max = _check("probe_max", probe_max, 0.001, 10.0, "s")
        self.anchor_slip = _check("anchor_slip", anchor_slip, 0.001, 0.2)
        self.anchor_tol = _check("anchor_tol", anchor_tol, 1e-4, 0.1)
        self.slip_stiffness = _check("slip_stiffness", slip_stiffness, 1.0, 100.0)
        window = _check("window", window, 0.001, 1.0, "s")
        self.settle_accel = _check("settle_accel", settle_accel, 0.01, 20.0, "m/s²")
        self.free_torque = _check("free_torque", free_torque, 0.0, 1000.0, "N m")
        self.probe_decel = _check("probe_decel", probe_decel, 0.1, 15.0, "m/s²")
        self.dt = dt = _check("dt", dt, *DT_RANGE, "s")
        self.lag = max(int(round(window / dt)), 1)  # periods of the anchor window
        self.slope_weights = _slope_weights(max(self.lag, 2), dt)  # the spin-up window
        self.reset()

    def reset(self) -> None:
        self.unanchored = 0.0
        self.wheel = -1  # the wheel being released, -1 none
        self.elapsed = 0.0
        self.history: deque = deque(maxlen=len(self.slope_weights))  # (wheel speed m/s, ax m/s²), released wheel
        self.next_wheel = 2
        self.anchor_count = np.zeros(4, dtype=int)  # periods each wheel has looked like an anchor

    def _spun_up(self) -> bool:
        """Whether the released wheel's speed has stopped rising faster than the car's."""
        if len(self.history) < self.history.maxlen:
            return False
        speed, ax = np.array(self.history).T
        return self.slope_weights @ speed - ax.mean() < self.settle_accel  # the wheel's acceleration, m/s²

    def apply(self, obs: dict[str, np.ndarray], torque: np.ndarray) -> np.ndarray:
        """The torque (4,) N m with the probed wheel released; ``torque`` is the loop's command."""
        slip = np.abs(np.asarray(obs["slip"], dtype=float))
        mu = np.abs(np.asarray(obs["Fx"], dtype=float)) / _wheel_loads(float(obs["ax"]))
        free = (slip < self.anchor_slip) & (np.abs(slip - mu / self.slip_stiffness) < self.anchor_tol)
        self.anchor_count = np.where(free, self.anchor_count + 1, 0)
        free = self.anchor_count >= self.lag
        active = bool((np.asarray(torque) < np.asarray(obs["demand"], dtype=float) - self.free_torque).any())
        active &= -float(obs["ax"]) < self.probe_decel
        self.unanchored = self.unanchored + self.dt if active and not free.any() else 0.0
        if self.wheel >= 0:
            self.elapsed += self.dt
            self.history.append((float(obs["wheel_speed"][self.wheel]), float(obs["ax"])))
            if (slip[self.wheel] < self.anchor_slip and self._spun_up()) or self.elapsed > self.probe_max:
                self.wheel, self.unanchored = -1, 0.0
        elif self.unanchored > self.probe_after:
            self.wheel, self.elapsed, self.next_wheel = self.next_wheel, 0.0, 5 - self.next_wheel
            self.history.clear()
        out = np.array(torque, dtype=float)
        if self.wheel >= 0:
            out[self.wheel] = 0.0
        return out


@dataclass
class _SlipLoop:
    """Shared parameters of the slip-regulating controllers.

    target_slip: braking slip set-point [-], in [0.01, 0.5]; cutoff_speed: below this vehicle
    speed (m/s, in [0, 20]) the driver's demand passes unmodulated (slip is ill-defined near
    standstill). It lies below the 3 m/s above which a locked wheel counts (SPEC §8) by a margin
    for the speed estimate's error after a long low-friction stop (a few tenths of m/s) and the
    brake's lag; radius Rw [m, 0.1-1] and inertia Iw [kg m², 0.1-20] of the wheels; dt: control
    period [s, ``DT_RANGE``]; k_heading, k_rate: the gains of the :class:`YawControl` the loop
    applies last; probe_after: that of the :class:`SpeedProbe` (their ranges).
    """

    target_slip: float = 0.12
    follow_surface: bool = True
    peak_margin: float = 0.01
    surface_window: float = 0.1
    cutoff_speed: float = 2.0
    radius: float = _P.wheel_radius
    inertia: float = _P.wheel_inertia
    dt: float = 0.01
    k_heading: float = 50000.0
    k_rate: float = 20000.0
    probe_after: float = 1.0

    def __post_init__(self) -> None:
        self.target_slip = _check("target_slip", self.target_slip, 0.01, 0.5)
        if not isinstance(self.follow_surface, (bool, np.bool_)):
            raise ValueError(f"follow_surface must be True or False, got {self.follow_surface!r}")
        self.peak_margin = _check("peak_margin", self.peak_margin, 0.0, 0.2)
        self.surface_window = _check("surface_window", self.surface_window, 0.001, 10.0, "s")
        self.cutoff_speed = _check("cutoff_speed", self.cutoff_speed, 0.0, 20.0, "m/s")
        self.radius = _check("radius", self.radius, 0.1, 1.0, "m")
        self.inertia = _check("inertia", self.inertia, 0.1, 20.0, "kg m²")
        self.dt = _check("dt", self.dt, *DT_RANGE, "s")
        self.yaw = YawControl(self.k_heading, self.k_rate, dt=self.dt)
        self.probe = SpeedProbe(self.probe_after, dt=self.dt)
        self.reset()

    def reset(self) -> None:
        self.yaw.reset()
        self.probe.reset()
        self.friction = np.zeros(4)  # filtered friction use F̂x / Fz per wheel

    def set_point(self, obs: dict) -> np.ndarray | float:
        """The slip set-point (4,) of this period: ``target_slip``, or, following the surface, the
        peak slip of the tyre curve whose peak friction is the wheel's filtered friction use
        μ̂ = F̂x / Fz (time constant ``surface_window``), plus ``peak_margin`` (beyond the peak the
        curve falls more slowly than before it), never below ``target_slip``. At the peak μ̂ is
        the surface's peak friction; below it μ̂ is lower and the set-point is ``target_slip``."""
        if not self.follow_surface:
            return self.target_slip
        friction = np.abs(np.asarray(obs["Fx"], dtype=float)) / _wheel_loads(float(obs["ax"]))
        self.friction += self.dt / (self.dt + self.surface_window) * (friction - self.friction)
        return np.maximum(np.interp(self.friction, PEAK_MU, PEAK_SLIP) + self.peak_margin, self.target_slip)

    def scale(self, obs: dict) -> float:
        """Torque per unit slip rate, Iw v / R (N m s), at the observed speed."""
        return self.inertia * max(float(obs["vx"]), self.cutoff_speed) / self.radius

    def finish(self, obs: dict, torque: np.ndarray) -> np.ndarray:
        """Limit to [0, demand]; the demand alone below the cut-off speed."""
        demand = np.asarray(obs["demand"], dtype=float)
        if float(obs["vx"]) < self.cutoff_speed:
            return demand
        return np.clip(torque, 0.0, demand)

    def limit(self, obs: dict, torque: np.ndarray) -> np.ndarray:
        """The command sent: :meth:`finish`, the speed probe, then the yaw control."""
        return self.yaw.apply(obs, self.probe.apply(obs, self.finish(obs, torque)))


class FeedbackLinearisation(Controller):
    """Estimated-force feedback linearisation: Tb = Rw F̂x + (Iw v / Rw) k (λ* - λ).

    With the estimator's force F̂x the wheel's torque balance is cancelled and the slip error
    decays at rate k (1/s): dλ/dt = -k (λ - λ*). k: closed-loop rate, 1/s, in [0, 1000]; the
    other keywords (``**loop``): :class:`_SlipLoop`.
    """

    name = "feedback_linearisation"
    passes_on_to = _SlipLoop  # where **loop goes (controller_parameters)

    def __init__(self, target_slip: float = 0.12, k: float = 30.0, **loop) -> None:
        self.k = _check("k", k, 0.0, 1000.0, "1/s")
        self.loop = _SlipLoop(target_slip=target_slip, **loop)

    def reset(self) -> None:
        self.loop.reset()

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        error = self.loop.set_point(obs) - np.asarray(obs["slip"])
        torque = self.loop.radius * np.asarray(obs["Fx"]) + self.loop.scale(obs) * self.k * error
        return self.loop.limit(obs, torque)


class PISlip(Controller):
    """Gain-scheduled PI slip control with anti-windup and a low-speed cut-off.

    Tb = Rw F̂x + (Iw v / Rw) (kp e + ki ∫e), e = λ* - λ; the integrator stops while the
    command is limited (conditional integration). kp: 1/s, in [0, 1000]; ki: 1/s², in [0, 1e5];
    the other keywords (``**loop``): :class:`_SlipLoop`.
    """

    name = "pi_slip"
    passes_on_to = _SlipLoop  # where **loop goes (controller_parameters)

    def __init__(self, target_slip: float = 0.12, kp: float = 20.0, ki: float = 200.0, **loop) -> None:
        self.kp = _check("kp", kp, 0.0, 1000.0, "1/s")
        self.ki = _check("ki", ki, 0.0, 1e5, "1/s²")
        self.loop = _SlipLoop(target_slip=target_slip, **loop)
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(4)
        self.loop.reset()

    def target(self, obs: dict[str, np.ndarray]) -> np.ndarray | float:
        """The slip set-point of this period (4,) or scalar."""
        return self.loop.set_point(obs)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        error = self.target(obs) - np.asarray(obs["slip"])
        scale = self.loop.scale(obs)
        base = self.loop.radius * np.asarray(obs["Fx"]) + scale * self.kp * error
        trial = self.integral + error * self.loop.dt
        raw = base + scale * self.ki * trial
        limited = self.loop.finish(obs, raw)
        free = (raw == limited) | (np.sign(error) != np.sign(raw - limited))  # integrate unless it winds up
        free &= np.arange(4) != self.loop.probe.wheel  # nor while the speed probe holds the wheel released
        self.integral = np.where(free, trial, self.integral)
        return self.loop.limit(obs, base + scale * self.ki * self.integral)


class ExtremumSeeking(PISlip):
    """Extremum seeking of the optimal slip per wheel, on top of the PI slip loop.

    The set-point λ* exp(±a) carries a square dither (``dither`` a in log slip, ``frequency``
    Hz) that excites the tyre. Exponential moving statistics (time constant ``window``, s) of
    the observed slip λ̂ and friction use μ̂ = F̂x / Fz (Fz: static load plus the longitudinal
    transfer m ax h / 2L from the measured ax) give the slope of the friction curve and its
    elasticity e = (dμ/dλ) λ / μ: about 1 in the linear range, 0 at the peak, < 0 beyond it.
    ln λ* moves at ``gain`` e (1/s), clipped to ±gain, within [slip_min, slip_max], while the
    loop regulates (mean slip within 30 % of λ*) and the dither shows in the slip: up the curve
    towards the peak on any surface, which is never told. Searching in log slip lets one rate
    cover snow and dry asphalt (peak λ ≈ 0.03 and 0.15) alike. The search stays above
    ``slip_min``: below a few per cent the slip cannot be told from the estimator's speed error
    and the wheel-speed noise at low speed (3 σ ≈ 0.1 m/s / v), and on the surfaces whose peak
    lies there (snow, ice) the friction curve is flat beyond it, so holding λ ≥ 0.08 costs
    about 2 % of the peak friction and keeps the tyre clearly saturated for the estimator.

    Ranges: dither [0.001, 1]; frequency [0.1, 25] Hz (25 Hz: the Nyquist frequency at the
    longest control period, 0.02 s); gain [0.001, 100] 1/s; window [0.001, 10] s; slip_min and
    slip_max in [0.001, 0.5] with slip_min < target_slip < slip_max; the other keywords
    (``**pi``): :class:`PISlip`.
    """

    name = "extremum_seeking"
    passes_on_to = PISlip  # where **pi goes (controller_parameters)

    def __init__(self, target_slip: float = 0.12, dither: float = 0.15, frequency: float = 5.0, gain: float = 1.0,
                 window: float = 0.15, slip_min: float = 0.08, slip_max: float = 0.3, **pi) -> None:
        self.dither = _check("dither", dither, 0.001, 1.0)
        self.frequency = _check("frequency", frequency, 0.1, 25.0, "Hz")
        self.gain = _check("gain", gain, 0.001, 100.0, "1/s")
        self.window = _check("window", window, 0.001, 10.0, "s")
        slip_min = _check("slip_min", slip_min, 0.001, 0.5)
        slip_max = _check("slip_max", slip_max, 0.001, 0.5)
        target_slip = _check("target_slip", target_slip, 0.01, 0.5)
        if not slip_min < target_slip < slip_max:
            raise ValueError(f"need 0 < slip_min < target_slip < slip_max <= 0.5, got {slip_min}, {target_slip}, {slip_max}")
        self.log_range = (np.log(slip_min), np.log(slip_max))
        super().__init__(target_slip=target_slip, **pi)

    def reset(self) -> None:
        super().reset()
        self.log_slip = np.full(4, np.log(self.loop.target_slip))
        self.moments = None  # E[λ], E[F], E[λ²], E[λF] per wheel
        self.time = 0.0

    def target(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        slip = np.asarray(obs["slip"], dtype=float)
        force = np.asarray(obs["Fx"], dtype=float) / _wheel_loads(float(obs["ax"]))
        sample = np.stack([slip, force, slip * slip, slip * force])
        if self.moments is None:
            self.moments = sample
        dt = self.loop.dt
        self.moments += dt / (dt + self.window) * (sample - self.moments)
        mean_slip, mean_force, slip_sq, cross = self.moments
        var = slip_sq - mean_slip**2
        centre = np.exp(self.log_slip)
        regulating = np.abs(mean_slip / centre - 1.0) < 0.3  # not during the brake-apply transient
        excited = regulating & (var > (0.25 * self.dither * centre) ** 2)
        if float(obs["vx"]) >= self.loop.cutoff_speed:
            slope = (cross - mean_slip * mean_force) / np.where(excited, var, 1.0)
            elasticity = slope * mean_slip / np.maximum(np.abs(mean_force), 1e-3)
            self.log_slip += np.where(excited, self.gain * dt * np.clip(elasticity, -1.0, 1.0), 0.0)
            np.clip(self.log_slip, *self.log_range, out=self.log_slip)
        sign = 1.0 if np.sin(2.0 * np.pi * self.frequency * self.time) >= 0.0 else -1.0
        self.time += dt
        return np.exp(self.log_slip + self.dither * sign)


class SlidingMode(Controller):
    """Sliding-mode slip control: Tb = Rw F̂x + (Iw v / Rw) η sat((λ* - λ) / Φ).

    η (``eta``): reaching rate of the slip, 1/s, in [0.01, 1000]; Φ (``phi``): boundary layer
    (slip), in [0.001, 1], that removes chattering; the other keywords (``**loop``): :class:`_SlipLoop`.
    """

    name = "sliding_mode"
    passes_on_to = _SlipLoop  # where **loop goes (controller_parameters)

    def __init__(self, target_slip: float = 0.12, eta: float = 3.0, phi: float = 0.05, **loop) -> None:
        self.eta = _check("eta", eta, 0.01, 1000.0, "1/s")
        self.phi = _check("phi", phi, 0.001, 1.0)
        self.loop = _SlipLoop(target_slip=target_slip, **loop)

    def reset(self) -> None:
        self.loop.reset()

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        s = (self.loop.set_point(obs) - np.asarray(obs["slip"])) / self.phi
        torque = self.loop.radius * np.asarray(obs["Fx"]) + self.loop.scale(obs) * self.eta * np.clip(s, -1.0, 1.0)
        return self.loop.limit(obs, torque)


class RuleBasedABS(Controller):
    """Bosch-style rule-based ABS: eight phases per wheel on wheel-acceleration thresholds.

    Signals: peripheral wheel acceleration a_w = Rw dω/dt (m/s², < 0 decelerating) and the slip
    against the controller's own reference speed v_ref: λ = 1 - Rw ω / v_ref. The estimator's
    speed is not used, as in a production unit. Phases (``research/control_and_rl.md`` §2.1):

    1 build (at ``build_rate``, up to the driver's demand) until a_w < -a → 2 hold until λ > λ1
    (back to 1 if a_w recovers above -a first) → 3 release while a_w < -a →
    4 hold (a_w rising; after ``hold_time``, once a_w < +a: more release while λ > λ1, else
    re-apply; below a measured deceleration of ``reapply_decel`` m/s² only once λ < ``reapply_slip``,
    and once no support point (below) has been seen for ``support_after`` s, only once the wheel
    rolls at the car's deceleration (settled, below): on low friction a released wheel spins up at
    only Rw² μ Fz / Iw, about 5 m/s² on ice, so a_w falls below +a from noise long before the wheel
    has recovered, and a reference ramp run low makes λ small too early) → 5 build while
    a_w > +A → 6 hold while a_w > +a → 7 stepped build (a step on entry and one each time another
    ``step_period`` s has passed, at most one a period) until a_w < -a → 8 release (no slip
    condition) while a_w < -a → 4.
    Lock guard: in a build or hold phase (1, 2, 5, 6, 7) a slip above
    ``lock_slip`` goes to 8 at once: on low friction an over-braked wheel decelerates at only
    (Tb - Rw Fx) Rw / Iw, a few m/s² on ice, and would lock without ever crossing -a.

    Reference speed: the fastest wheel, or where all wheels are braked slower, a ramp falling at the
    measured deceleration |ax| plus a margin min(``ref_margin``, ``ref_fraction`` |ax|) (m/s²), so
    that it stays just below the car's speed on any friction (a fixed margin of 0.6 m/s² is as
    much again as the car's deceleration on ice). Support points pull it down where it has risen
    above the car: a wheel released to zero torque and settled (the least-squares slope of its
    speed over ``support_window`` s within ``settle_accel`` m/s² of the measured ax) for
    ``support_window`` s rolls freely at the car's speed; v_ref is then at most its speed.
    The step size of phase 7 scales with the friction in use: min(``step_rate`` ``step_pulse``,
    ``step_fraction`` Rw Fz |ax| / g) N m, the first a build pulse of ``step_pulse`` s, the latter
    a fraction of the torque the road carries at the present deceleration (Fz the wheel's load
    with the measured load transfer); a fixed step (300 N m) is several times what a wheel on ice
    can carry (about 70 N m).

    Phase 4 also re-applies (→ 7, λ ≤ λ1) once the wheel has been settled (above) for
    ``settle_time`` s with a_w > -a: a spun-up wheel rolling at the car's deceleration has
    recovered whatever its slip against a reference left high (a patch of higher friction can
    leave it there), which otherwise held every wheel at a low torque for seconds.

    Axles (``sync_axles``): production ABS does not let noise-driven, out-of-phase cycling of the
    left and right wheels build a yaw moment. While no split friction has been seen, each axle's
    two wheels get the same torque, the mean of their phase machines' torques (each machine then
    continues from it): synchronised control. Under one torque the two wheels of an axle slip
    alike on uniform friction (their slips differ by sensor noise only), so a left-right
    slip difference, low-passed over ``split_filter`` s, of ``split_slip`` or more on either axle
    means the friction differs left to right (or the loads do, braking in a turn): from then on,
    for the rest of the stop, every wheel is controlled individually (the high-μ side brakes at its
    own level; the yaw control limits the moment). Estimator-fed, the individual law let the car
    drift 2-3 m out of its lane over a 200 m snow stop with a yaw rate inside the yaw control's
    dead band. A select-low axle (both wheels at the lower machine torque) was tried instead: a
    wheel waiting in phase 4 held its partner at its low torque and the car did not stop in 3 of
    5 snow runs; on split friction it would also give up most of the high side's rear braking.

    a_w is the observed wheel acceleration low-passed with time constant ``accel_filter`` (s).
    a_minus, a_plus, a_big: the thresholds -a, +a, +A in m/s²; slip_threshold λ1, reapply_slip,
    lock_slip [-] (reapply_slip < λ1 < lock_slip); release_rate, build_rate, step_rate: torque
    rates in N m/s (release scaled up by a_w / -a when the wheel decelerates harder than -a);
    hold_time, support_after, step_period, step_pulse (<= step_period), settle_time, split_filter in
    s; split_slip [-]; sync_axles: True or False (False: individual control from the start, the
    former law); ref_fraction,
    step_fraction [-]; k_heading, k_rate: gains of the :class:`YawControl` applied to the phase
    machine's torque; cutoff_speed (m/s): below this reference speed the demand passes; dt: the
    control period (s), with which the filter, the windows and the step timing are converted to
    periods (at 0.01 s, the default, the step period 0.03 s is the former 3 periods and the pulse
    0.01 s the former one). The ranges are those of ``__init__``'s checks.
    """

    name = "rule_based"

    def __init__(self, a_minus: float = 20.0, a_plus: float = 3.0, a_big: float = 40.0, slip_threshold: float = 0.12,
                 release_rate: float = 8000.0, build_rate: float = 20000.0, step_rate: float = 30000.0,
                 hold_time: float = 0.03, step_period: float = 0.03, step_pulse: float = 0.01,
                 ref_margin: float = 0.6, ref_fraction: float = 0.2,
                 accel_filter: float = 0.01, step_fraction: float = 0.6, reapply_slip: float = 0.05,
                 lock_slip: float = 0.2, reapply_decel: float = 3.0, support_after: float = 1.0,
                 support_window: float = 0.1, settle_accel: float = 1.0, settle_time: float = 0.1,
                 sync_axles: bool = True, split_slip: float = 0.05, split_filter: float = 0.05,
                 k_heading: float = 50000.0, k_rate: float = 20000.0, cutoff_speed: float = 3.0,
                 dt: float = 0.01) -> None:
        self.a_minus = -_check("a_minus", a_minus, 0.5, 200.0, "m/s²")
        self.a_plus = _check("a_plus", a_plus, 0.1, 200.0, "m/s²")
        self.a_big = _check("a_big", a_big, 0.5, 500.0, "m/s²")
        if not a_plus < a_big:
            raise ValueError(f"a_plus ({a_plus}) must be below a_big ({a_big})")
        self.slip_threshold = _check("slip_threshold", slip_threshold, 0.01, 0.5)
        self.reapply_slip = _check("reapply_slip", reapply_slip, 0.001, 0.5)
        self.lock_slip = _check("lock_slip", lock_slip, 0.01, 0.9)
        if not reapply_slip < slip_threshold < lock_slip:
            raise ValueError(f"need 0 < reapply_slip < slip_threshold < lock_slip <= 0.9, got "
                             f"{reapply_slip}, {slip_threshold}, {lock_slip}")
        self.release_rate = _check("release_rate", release_rate, 10.0, 1e6, "N m/s")
        self.build_rate = _check("build_rate", build_rate, 10.0, 1e6, "N m/s")
        self.step_rate = _check("step_rate", step_rate, 10.0, 1e6, "N m/s")
        self.hold_time = _check("hold_time", hold_time, 0.0, 1.0, "s")
        self.step_period = _check("step_period", step_period, 0.001, 0.5, "s")
        self.step_pulse = _check("step_pulse", step_pulse, 0.001, 0.5, "s")
        if not step_pulse <= step_period:
            raise ValueError(f"step_pulse ({step_pulse}) must not exceed step_period ({step_period})")
        self.ref_margin = _check("ref_margin", ref_margin, 0.0, 10.0, "m/s²")
        self.ref_fraction = _check("ref_fraction", ref_fraction, 0.0, 2.0)
        accel_filter = _check("accel_filter", accel_filter, 0.0, 1.0, "s")
        self.step_fraction = _check("step_fraction", step_fraction, 0.01, 1.0)
        self.reapply_decel = _check("reapply_decel", reapply_decel, 0.0, 15.0, "m/s²")
        self.support_after = _check("support_after", support_after, 0.0, 100.0, "s")
        support_window = _check("support_window", support_window, 0.002, 1.0, "s")
        self.settle_accel = _check("settle_accel", settle_accel, 0.01, 20.0, "m/s²")
        settle_time = _check("settle_time", settle_time, 0.0, 10.0, "s")
        if not isinstance(sync_axles, (bool, np.bool_)):
            raise ValueError(f"sync_axles must be True or False, got {sync_axles!r}")
        self.sync_axles = bool(sync_axles)
        self.split_slip = _check("split_slip", split_slip, 0.001, 1.0)
        split_filter = _check("split_filter", split_filter, 0.0, 1.0, "s")
        self.cutoff_speed = _check("cutoff_speed", cutoff_speed, 0.0, 20.0, "m/s")
        self.dt = dt = _check("dt", dt, *DT_RANGE, "s")
        self.alpha = dt / (dt + accel_filter)
        self.split_alpha = dt / (dt + split_filter)
        self.settle_periods = max(int(round(settle_time / dt)), 1)
        self.slope_weights = _slope_weights(max(int(round(support_window / dt)), 2), dt)
        self.yaw = YawControl(k_heading, k_rate, dt=dt)
        self.reset()

    def reset(self) -> None:
        self.yaw.reset()
        self.phase = np.ones(4, dtype=int)
        self.torque = np.zeros(4)
        self.timer = np.zeros(4)
        self.accel = np.zeros(4)
        self.step = np.zeros(4)
        self.v_ref = None
        self.history = np.empty((0, 4))  # the last wheel speeds, m/s
        self.free_count = np.zeros(4, dtype=int)  # periods each wheel has rolled freely
        self.settled = np.zeros(4, dtype=bool)  # wheel acceleration within settle_accel of ax
        self.settled_count = np.zeros(4, dtype=int)  # periods each wheel has been settled
        self.unsupported = 0.0  # s since the last support point
        self.slip_diff = np.zeros(2)  # filtered left - right slip, front and rear axle
        self.split = not self.sync_axles  # friction differs left to right: individual control

    def _reference_speed(self, wheel_speed: np.ndarray, ax: float) -> float:
        fastest = float(np.max(wheel_speed))
        if self.v_ref is None:
            self.v_ref = fastest
        decel = max(-ax, 0.0)
        self.v_ref = max(fastest, self.v_ref - (decel + min(self.ref_margin, self.ref_fraction * decel)) * self.dt)
        n = len(self.slope_weights)
        self.history = np.vstack([self.history[-(n - 1):], wheel_speed])
        if len(self.history) == n:
            slope = self.slope_weights @ self.history
            self.settled = np.abs(slope - ax) < self.settle_accel
            self.settled_count = np.where(self.settled, self.settled_count + 1, 0)
            free = (self.torque <= 0.0) & self.settled
            self.free_count = np.where(free, self.free_count + 1, 0)
            self.unsupported += self.dt
            if (self.free_count >= n).any():  # support point
                self.unsupported = 0.0
                self.v_ref = min(self.v_ref, float(np.max(wheel_speed[self.free_count >= n])))
        return self.v_ref

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        demand = np.asarray(obs["demand"], dtype=float)
        speed = np.asarray(obs["wheel_speed"], dtype=float)
        ax = float(obs["ax"])
        v_ref = self._reference_speed(speed, ax)
        if v_ref < self.cutoff_speed:
            self.phase[:] = 1
            self.torque = demand.copy()
            return demand
        self.accel += self.alpha * (np.asarray(obs["wheel_accel"], dtype=float) - self.accel)
        slip = 1.0 - speed / v_ref
        low = -ax < self.reapply_decel
        self.recovered = self.reapply_slip if low else self.slip_threshold
        self.wait_settle = low and self.unsupported > self.support_after
        self.step = np.minimum(self.step_rate * self.step_pulse,
                               self.step_fraction * _P.wheel_radius * _wheel_loads(ax) * max(-ax, 0.0) / GRAVITY)
        if not self.split:  # same torque left and right: the slips differ only where the friction does
            self.slip_diff += self.split_alpha * (slip[[0, 2]] - slip[[1, 3]] - self.slip_diff)
            self.split = bool((np.abs(self.slip_diff) >= self.split_slip).any())
        for i in range(4):
            self._advance(i, self.accel[i], slip[i], demand[i])
        if not self.split:  # synchronised: each axle's wheels get the mean of their phase machines' torques
            for left, right in ((0, 1), (2, 3)):
                self.torque[left] = self.torque[right] = 0.5 * (self.torque[left] + self.torque[right])
        self.torque = np.minimum(self.torque, demand)
        return self.yaw.apply(obs, self.torque)

    def _advance(self, i: int, a: float, slip: float, demand: float) -> None:
        """One period of wheel i's phase machine: update the phase, then apply its valve action."""
        phase, dt = self.phase[i], self.dt
        self.timer[i] += dt
        new = phase
        if phase in (1, 2, 5, 6, 7) and slip > self.lock_slip:  # lock guard
            new = 8
        elif phase == 1 and a < self.a_minus:
            new = 2
        elif phase == 2 and (slip > self.slip_threshold or a > self.a_minus):
            new = 3 if slip > self.slip_threshold else 1
        elif phase in (3, 8) and a > self.a_minus:
            new = 4
        elif phase == 4:
            if a > self.a_big:
                new = 5
            # held beyond hold_time; the margin keeps a sum of periods equal to it (6 x 0.005 s) from counting
            elif a < self.a_plus and self.timer[i] > self.hold_time + 1e-9:
                recovered = slip < self.recovered and (self.settled[i] or not self.wait_settle)
                # or spun up: rolling at the car's deceleration for settle_time (whatever the reference says)
                recovered |= a > self.a_minus and self.settled_count[i] >= self.settle_periods
                new = 3 if slip > self.slip_threshold else (7 if recovered else 4)
        elif phase == 5 and a < self.a_big:
            new = 6
        elif phase == 6 and a < self.a_plus:
            new = 7
        elif phase == 7 and a < self.a_minus:
            new = 8
        if new != phase:
            self.phase[i], self.timer[i] = new, 0.0
        if new == 1:
            self.torque[i] = min(self.torque[i] + self.build_rate * dt, demand)
        elif new in (3, 8):  # deeper wheel deceleration, faster release
            self.torque[i] = max(self.torque[i] - self.release_rate * max(a / self.a_minus, 1.0) * dt, 0.0)
        elif new == 5:
            self.torque[i] += self.build_rate * dt
        elif new == 7 and self._step_due(self.timer[i]):
            self.torque[i] += self.step[i]

    def _step_due(self, timer: float) -> bool:
        """Whether phase 7, ``timer`` s old, steps in this period: on entry, then in each period
        in which another ``step_period`` has passed (at most one step a period)."""
        n = round(timer / self.dt)  # periods since phase 7 began
        steps = [math.floor(k * self.dt / self.step_period + 1e-9) for k in (n - 1, n)]  # steps due by then
        return steps[1] != steps[0]


def _pretrained_rl(directory=None, dt: float = 0.01):
    """The shipped RL policy (``agents/pretrained``, or ``directory``), loaded on first use (torch
    and SB3 only then). ``dt`` is checked like every controller's and otherwise ignored: the
    policy is memoryless and acts on physical units (it was trained at 0.01 s)."""
    _check("dt", dt, *DT_RANGE, "s")
    from agents.rl import PRETRAINED_DIR, load_pretrained

    return load_pretrained(PRETRAINED_DIR if directory is None else directory)


_pretrained_rl.name = "rl"
CLASSICAL = (NoABS, RuleBasedABS, PISlip, SlidingMode, FeedbackLinearisation, ExtremumSeeking)
CONTROLLERS = {c.name: c for c in (*CLASSICAL, _pretrained_rl)}


def controller_parameters(name: str) -> dict[str, object]:
    """The keyword parameters of controller ``name`` and their defaults, those it passes on
    (``**loop``, ``**pi``: its class's ``passes_on_to``) included, its own first."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
    out: dict[str, object] = {}
    target = CONTROLLERS[name]
    while target is not None:
        params = inspect.signature(target).parameters.values()
        for p in params:
            if p.default is not p.empty:
                out.setdefault(p.name, p.default)
        target = getattr(target, "passes_on_to", None) if any(p.kind is p.VAR_KEYWORD for p in params) else None
    return out


def make_controller(name: str, **kwargs) -> Controller:
    """A controller by name (``CONTROLLERS``) with its keyword parameters (``controller_parameters``),
    ``dt`` the environment's control period (s, default 0.01)."""
    valid = controller_parameters(name)
    unknown = [k for k in kwargs if k not in valid]
    if unknown:
        raise ValueError(f"{name}: unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
                         f"valid: {', '.join(valid)}")
    return CONTROLLERS[name](**kwargs)
