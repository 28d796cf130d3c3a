"""Peak friction per wheel and vehicle mass, from the screened samples of the default ``SquareRootEKF``.

Forces from the wheels' torque balance. Each wheel's braking force is ``F = (Tb + Iw ω̇) / Rw + fr Fz``
[N, > 0 retarding] with the screened brake torque ``Tb`` and wheel speed ``ω`` (both low-pass
filtered with ``filter_tau``, ``ω̇`` the difference of the filtered speed) and the rolling resistance
``fr Fz``. It needs neither the mass nor the filter's force states, which the ``ax`` measurement
pulls to the nominal mass (with a payload the filter's forces are too small for the car).

Mass: scalar recursive least squares with forgetting (time constant ``mass_window``) on the
longitudinal balance ``m (-ax - fr g) = Σ (Tb + Iw ω̇) / Rw + c_d vx²``, both sides filtered alike,
updated only while braking with excitation (``-ax >= mass_accel_min``, every wheel measured and
turning, ``v̂x >= min_speed``); prior: the nominal mass with std ``mass_prior_std``.

Loads ``Fz = m̂ (g l + (-ax_L) h / 2L · (±1))``: static shares ``l`` of the estimator's geometry, the
longitudinal transfer (front +, rear −) from ``ax_L``, the measured ``ax`` through a second-order lag
for the pitch mode (``pitch_frequency``, ``pitch_damping``), at least 10 % of the static load.

Peak friction: a scalar Kalman filter per wheel on ``μ_peak`` (random walk ``mu_walk``) with a
curve-shape prior of Burckhardt type: the peak lies at the secant ``μ_peak / λ_peak = peak_secant``
(7 for the STI and PAC2002 curves on every surface, 3-7 for Burckhardt's), and beyond it the curve
falls by ``post_peak_drop`` of the peak up to λ = 1. A wheel's utilisation ``u = F / Fz`` says where
the peak is only once the wheel is saturated: its secant ``u / λ`` at most ``peak_secant /
saturation_onset`` (weight 0 there, 1 from the peak on). Below that (free rolling, light braking)
no sample moves the estimate, which stays at its prior (dry road, ``mu_prior`` ± ``mu_prior_std``)
or its last value, except that it is never below ``u``, a lower bound of the peak. A residual
beyond ``jump_sigma`` innovation stds for ``jump_samples`` samples in a row (a friction jump)
restores the prior variance, so the estimate follows within a few samples. ``slip_peak`` is the
shape prior's ``μ̂ / peak_secant``. The reported std adds ``model_std_rel · μ̂`` (the shape prior's
error) to the filter's.

The state of every vehicle is one float64 row of :data:`WIDTH` entries (offsets below); the step
is one compiled loop over the vehicles that allocates nothing.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np
from numba import njit

from .params import EstimatorParams

#: (field, lower, upper): each field must be finite and lie in [lower, upper].
_RANGES = {
    "mu_prior": (0.01, 3.0), "mu_prior_std": (1e-3, 3.0), "peak_secant": (0.5, 100.0),
    "post_peak_drop": (0.0, 0.9), "saturation_onset": (0.05, 0.99), "filter_tau": (0.0, 1.0),
    "bound_tau": (0.0, 10.0), "spin_accel": (0.01, 100.0), "pitch_frequency": (0.1, 1000.0), "pitch_damping": (0.01, 10.0), "load_std_rel": (0.0, 10.0),
    "sigma_u": (1e-4, 1.0), "sigma_u_rel": (0.0, 1.0), "mu_walk": (0.0, 10.0), "model_std_rel": (0.0, 1.0),
    "jump_sigma": (0.5, 100.0), "jump_samples": (1.0, 1e4), "min_speed": (0.0, 50.0), "transfer_height": (0.0, 3.0),
    "rolling_resistance": (0.0, 0.1), "drag_area": (0.0, 10.0), "mass_prior_std": (1.0, 1e5),
    "mass_force_std": (1.0, 1e5), "mass_accel_min": (0.01, 20.0), "mass_window": (0.01, 1e4),
}


@dataclass(frozen=True)
class PeakFrictionParams:
    """Tuning of :class:`PeakFriction` (SI units; ranges in ``_RANGES``, a ValueError names the field).

    ``mu_prior`` [1], ``mu_prior_std`` [1]: the prior (a dry road, wide). ``peak_secant`` [1]:
    ``μ_peak / λ_peak`` of the shape prior. ``post_peak_drop`` [1]: the fraction of the peak lost
    from the peak to λ = 1. ``saturation_onset`` [1]: the fraction of the peak slip (by the secant)
    from which a sample counts (weight rising linearly to 1 at the peak). ``filter_tau`` [s]: the
    low-pass of ``Tb``, ``ω``, ``ax`` and the slip. ``bound_tau`` [s]: that of the utilisation for the
    lower bound. ``spin_accel`` [m/s²]: the largest wheel acceleration relative to the car's of a
    sample that counts. ``pitch_frequency`` [rad/s], ``pitch_damping`` [1]: the pitch mode of the
    load transfer. ``load_std_rel`` [1]: the load's std per unit of the transfer. ``sigma_u``, ``sigma_u_rel`` [1]: the std of one
    sample's utilisation, absolute and per unit of it. ``mu_walk`` [1/√s]: the random walk of the
    peak. ``model_std_rel`` [1]: the shape prior's error in the reported std. ``jump_sigma`` [1],
    ``jump_samples`` [samples]: the friction-jump detector. ``min_speed`` [m/s]: no update below
    it. ``transfer_height`` [m]: the height of the longitudinal load transfer per unit deceleration,
    m a h / L: the CG's, 0.55 m on the environment's sedan, and 4.7 % more for the body's forward
    lean as it pitches (``abs-env validate load_transfer``). ``rolling_resistance`` [1],
    ``drag_area`` [kg/m] (½ ρ Cd A): the car's data beyond the paper's table (the defaults: the
    environment's sedan). ``mass_prior_std`` [kg],
    ``mass_force_std`` [N] (one sample of the balance), ``mass_accel_min`` [m/s²],
    ``mass_window`` [s]: the mass estimator.
    """

    mu_prior: float = 1.0
    mu_prior_std: float = 0.5
    peak_secant: float = 7.0
    post_peak_drop: float = 0.1
    saturation_onset: float = 0.7
    filter_tau: float = 0.05
    bound_tau: float = 0.2
    spin_accel: float = 2.0
    pitch_frequency: float = 11.0
    pitch_damping: float = 0.25
    load_std_rel: float = 0.3
    sigma_u: float = 0.02
    sigma_u_rel: float = 0.05
    mu_walk: float = 0.02
    model_std_rel: float = 0.03
    jump_sigma: float = 3.0
    jump_samples: float = 5.0
    min_speed: float = 3.0
    transfer_height: float = 0.576
    rolling_resistance: float = 0.013
    drag_area: float = 0.4
    mass_prior_std: float = 200.0
    mass_force_std: float = 400.0
    mass_accel_min: float = 1.0
    mass_window: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = _RANGES[f.name]
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not lo <= v <= hi:
                raise ValueError(f"PeakFrictionParams.{f.name} must be a real number in [{lo}, {hi}], got {v!r}")


#: Offsets in a vehicle's row: filtered Tb (4), filtered ω (4), filtered ax, started flag (0 before the
#: first sample), μ̂ (4), its variance (4), large residuals in a row (4), m̂, its variance, ω̇ of
#: the filtered speeds (4), the utilisation filtered for the lower bound (4), ax filtered for the loads,
#: the filtered slip (4), the rate of the load's deceleration.
TB, OM, AX, STARTED, MU, VAR, JUMP, MASS, MVAR, DW, BOUND, AXL, SLIP, AXR = 0, 4, 8, 9, 10, 14, 18, 22, 23, 24, 28, 32, 33, 37
WIDTH = 38
#: Entries of the packed parameter vector of :func:`step_kernel`.
_P_FIELDS = tuple(f.name for f in fields(PeakFrictionParams)) + ("dt", "Iw", "Rw", "g", "L", "lf", "lr", "m0")
_PI = {name: i for i, name in enumerate(_P_FIELDS)}
(_MU0, _MUSD, _KP, _DROP, _X0, _TAU, _BTAU, _SPIN, _WN, _ZETA, _LSD, _SU, _SUR, _WALK, _MREL, _JS, _JN, _VMIN, _H, _FR, _CD, _MSD, _MFSD, _AMIN,
 _MWIN, _DT, _IW, _RW, _G, _L, _LF, _LR, _M0) = range(len(_P_FIELDS))


def pack(params: PeakFrictionParams, vehicle: EstimatorParams, dt: float) -> np.ndarray:
    """The float64 parameter vector of :func:`step_kernel` (``dt`` [s] > 0)."""
    if not (isinstance(dt, (int, float)) and 0.0 < dt <= 1.0):
        raise ValueError(f"dt must be a period in (0, 1] s, got {dt!r}")
    L = vehicle.Lf + vehicle.Lr
    extra = (dt, vehicle.Iw, vehicle.Rw, vehicle.g, L, vehicle.Lr / (2 * L), vehicle.Lf / (2 * L), vehicle.m)
    return np.array(astuple(params) + extra, dtype=np.float64)


@njit(cache=True)
def _mass_update(row, force_sum, vx, p):
    """One RLS step of the mass from the filtered balance (kg); skipped without excitation."""
    phi = -row[AX] - p[_FR] * p[_G]
    y = force_sum + p[_CD] * vx * vx
    lam = 1.0 - p[_DT] / p[_MWIN]
    P = row[MVAR] / lam
    k = P * phi / (phi * phi * P + p[_MFSD] * p[_MFSD])
    m = row[MASS] + k * (y - phi * row[MASS])
    row[MASS] = min(max(m, 0.5 * p[_M0]), 3.0 * p[_M0])
    row[MVAR] = (1.0 - k * phi) * P


@njit(cache=True)
def _mu_update(row, i, u, lam, slip_accel, load_rel, p):
    """Fold wheel ``i``'s utilisation ``u`` at slip ``lam`` into its peak estimate (no-op unsaturated).

    ``slip_accel`` [m/s²]: the wheel's circumferential acceleration relative to the car's; a wheel
    spinning up or down (a release, a re-apply) is off its steady curve: it weighs less, and nothing
    beyond ``spin_accel``. ``load_rel`` [1]: the relative std of the wheel's load (the pitch dynamics
    the static transfer leaves out)."""
    kp = p[_KP]
    x = lam * kp / max(u, 1e-3)  # slip over the shape prior's peak slip for a peak of u
    if x <= p[_X0] or abs(slip_accel) > p[_SPIN]:
        return
    w = min((x - p[_X0]) / (1.0 - p[_X0]), 1.0) / (1.0 + (slip_accel / p[_SPIN]) ** 2)
    beyond = max(lam - u / kp, 0.0) / max(1.0 - u / kp, 1e-3)
    z = u / (1.0 - p[_DROP] * min(beyond, 1.0))
    sd = p[_SU] + (p[_SUR] + load_rel) * u
    R = sd * sd / w
    nu = z - row[MU + i]
    S = row[VAR + i] + R
    if nu * nu > p[_JS] * p[_JS] * S:
        row[JUMP + i] += 1.0
        if row[JUMP + i] >= p[_JN]:  # a friction jump: forget the old surface
            row[VAR + i] = p[_MUSD] * p[_MUSD]
            row[JUMP + i] = 0.0
            S = row[VAR + i] + R
    else:
        row[JUMP + i] = 0.0
    k = row[VAR + i] / S
    row[MU + i] += k * nu
    row[VAR + i] *= 1.0 - k


@njit(cache=True)
def _vehicle_step(row, tb, om, ax, ax_ok, om_ok, lam, lam_std, vx, p, mu_out, std_out, slip_out):
    """One period of one vehicle: filters, mass, loads, forces and the four peak estimates. The slip
    that says whether a wheel is saturated is the estimate less two of its stds (0 at least)."""
    a = p[_DT] / (p[_DT] + p[_TAU])
    first = row[STARTED] == 0.0
    for i in range(4):
        s = min(max(lam[i] - 2.0 * lam_std[i], 0.0), 1.0)
        if first:
            row[TB + i], row[OM + i], row[DW + i], row[SLIP + i] = tb[i], om[i], 0.0, s
        else:
            row[SLIP + i] += a * (s - row[SLIP + i])
            old = row[OM + i]
            row[TB + i] += a * (tb[i] - row[TB + i])
            row[OM + i] += a * (om[i] - old)
            row[DW + i] = (row[OM + i] - old) / p[_DT]
    if first:
        row[AX] = row[AXL] = ax if ax_ok else 0.0
        row[AXR] = 0.0
        row[STARTED] = 1.0
    elif ax_ok:
        row[AX] += a * (ax - row[AX])
        wn = p[_WN]  # the pitch mode: the load follows ax through a second-order lag
        row[AXR] += p[_DT] * (wn * wn * (ax - row[AXL]) - 2.0 * p[_ZETA] * wn * row[AXR])
        row[AXL] += p[_DT] * row[AXR]
    moving = (not first) and vx >= p[_VMIN]
    decel = -row[AX]
    shaft = 0.0
    all_ok = moving and ax_ok
    for i in range(4):
        shaft += (row[TB + i] + p[_IW] * row[DW + i]) / p[_RW]
        all_ok = all_ok and om_ok[i] and row[OM + i] > 1.0
    if all_ok and decel - p[_FR] * p[_G] >= p[_AMIN]:
        _mass_update(row, shaft, vx, p)
    m = row[MASS]
    transfer = max(-row[AXL], 0.0) * p[_H] / (2.0 * p[_L])
    b = p[_DT] / (p[_DT] + p[_BTAU])
    q = p[_WALK] * p[_WALK] * p[_DT]
    for i in range(4):
        share = p[_LF] if i < 2 else p[_LR]
        static = m * p[_G] * share
        fz = max(static + m * (transfer if i < 2 else -transfer), 0.1 * static)
        row[VAR + i] += q
        if moving and om_ok[i] and row[OM + i] > 1.0:
            u = (row[TB + i] + p[_IW] * row[DW + i]) / p[_RW] / fz + p[_FR]
            if math.isfinite(u):
                row[BOUND + i] += b * (u - row[BOUND + i])
                if u > 0.0:
                    _mu_update(row, i, u, row[SLIP + i], p[_RW] * row[DW + i] - row[AX], p[_LSD] * m * transfer / fz, p)
                row[MU + i] = max(row[MU + i], row[BOUND + i])  # the friction in use bounds the peak from below
        mu = row[MU + i]
        mu_out[i] = mu
        std_out[i] = math.sqrt(row[VAR + i] + (p[_MREL] * mu) ** 2)
        slip_out[i] = mu / p[_KP]


@njit(cache=True)
def step_kernel(state, Tb, Y, y_used, slip, slip_std, vx, p, mu_out, std_out, slip_out, mass_out, mass_std_out):
    """Advance every vehicle one period.

    ``state`` (N, WIDTH); ``Tb`` (N, 4) screened brake torques [N m]; ``Y`` (N, 7) screened
    measurements ``ax, ay, r, ω×4``; ``y_used`` (N, 7) bool: the sample entered this step's update;
    ``slip``, ``slip_std`` (N, 4) estimated braking slip and its std; ``vx`` (N,) estimated speed [m/s]; results into
    ``mu_out``, ``std_out``, ``slip_out`` (N, 4), ``mass_out``, ``mass_std_out`` (N,) [kg].
    """
    for v in range(state.shape[0]):
        row = state[v]
        ok = y_used[v]
        ax = Y[v, 0]
        finite = abs(ax) <= 100.0 and abs(vx[v]) <= 1e3  # False for NaN too
        for i in range(4):
            finite = finite and abs(Tb[v, i]) <= 1e5 and abs(Y[v, 3 + i]) <= 1e4 and abs(slip[v, i]) <= 1.0
            finite = finite and 0.0 <= slip_std[v, i] <= 1e3
        if finite:
            _vehicle_step(row, Tb[v], Y[v, 3:7], ax, ok[0], ok[3:7], slip[v], slip_std[v], vx[v], p, mu_out[v],
                          std_out[v], slip_out[v])
        else:  # not finite or implausible: hold the estimate
            for i in range(4):
                mu_out[v, i] = row[MU + i]
                std_out[v, i] = math.sqrt(row[VAR + i] + (p[_MREL] * row[MU + i]) ** 2)
                slip_out[v, i] = row[MU + i] / p[_KP]
        mass_out[v] = row[MASS]
        mass_std_out[v] = math.sqrt(row[MVAR])


class PeakFriction:
    """Batched peak-friction and mass estimator (module docstring) for ``num_vehicles`` vehicles."""

    def __init__(self, num_vehicles: int, dt: float, vehicle: EstimatorParams | None = None,
                 params: PeakFrictionParams | None = None) -> None:
        if isinstance(num_vehicles, bool) or not isinstance(num_vehicles, (int, np.integer)) or num_vehicles < 1:
            raise ValueError(f"num_vehicles must be a positive integer, got {num_vehicles!r}")
        self.params = params or PeakFrictionParams()
        self.vehicle = vehicle or EstimatorParams()
        self.num_vehicles = int(num_vehicles)
        self._p = pack(self.params, self.vehicle, float(dt))
        self.state = np.zeros((self.num_vehicles, WIDTH))
        self.reset(np.arange(self.num_vehicles))

    def reset(self, indices: np.ndarray) -> None:
        """Restart ``indices`` at the prior: μ̂ = ``mu_prior`` ± ``mu_prior_std``, m̂ = nominal ± ``mass_prior_std``."""
        s, pr = self.state, self.params
        s[indices] = 0.0
        s[indices, MU:MU + 4] = pr.mu_prior
        s[indices, VAR:VAR + 4] = pr.mu_prior_std**2
        s[indices, MASS] = self.vehicle.m
        s[indices, MVAR] = pr.mass_prior_std**2

    def prior(self, indices: np.ndarray, out: dict) -> None:
        """Write the prior of ``indices`` into the arrays of ``out`` (keys of :meth:`step`)."""
        pr = self.params
        out["mu_peak"][indices] = pr.mu_prior
        out["mu_peak_std"][indices] = math.hypot(pr.mu_prior_std, pr.model_std_rel * pr.mu_prior)
        out["slip_peak"][indices] = pr.mu_prior / pr.peak_secant
        out["mass"][indices] = self.vehicle.m
        out["mass_std"][indices] = pr.mass_prior_std

    def step(self, brake_torque: np.ndarray, y: np.ndarray, y_used: np.ndarray, slip: np.ndarray,
             slip_std: np.ndarray, vx: np.ndarray) -> dict:
        """One period: screened ``brake_torque`` (N, 4) [N m] and ``y`` (N, 7) (ax [m/s²], ay, r, ω×4
        [rad/s]), ``y_used`` (N, 7) bool, estimated ``slip`` (N, 4) (> 0 braking) with its std
        ``slip_std`` (N, 4), and ``vx`` (N,) [m/s].

        Returns new arrays: ``mu_peak``, ``mu_peak_std``, ``slip_peak`` (N, 4) [1] and ``mass``,
        ``mass_std`` (N,) [kg].
        """
        n = self.num_vehicles
        block = np.empty((3, n, 4))
        masses = np.empty((2, n))
        step_kernel(self.state, brake_torque, y, y_used, slip, slip_std, vx, self._p, block[0], block[1], block[2],
                    masses[0], masses[1])
        return {"mu_peak": block[0], "mu_peak_std": block[1], "slip_peak": block[2], "mass": masses[0],
                "mass_std": masses[1]}
