"""The estimator's model: 7-DOF vehicle + Gauss–Markov friction forces (PAPER.md §3–6).

State (13): ``X = [vx, vy, r, ω_fl, ω_fr, ω_rl, ω_rr, Fx_fl, Fx_fr, Fx_rl, Fx_rr, Fyf, Fyr]``
in the paper's signs (body frame at the CG, x forward, y left; ``Fx`` > 0 retarding,
``Fy`` > 0 to the left; ``Fyf``/``Fyr`` axle sums with equal left/right shares).
Input: brake torques ``Tb`` (4) [N m], > 0 braking. Known parameter: front steer δ [rad].

Transition over one period ``T``, linearised about the current yaw-rate estimate ``r*``
(§4) and Euler-discretised: ``X[k+1] = A X[k] + b + Bw w``, ``A = [[I + T Fx, T Fxz],
[0, φ I]]``, ``b = T G Tb``. Measurements ``y = [ax, ay, r, ω_fl..ω_rr] = C X + Dv v``
(``ax = dvx/dt - vy r``, ``ay = dvy/dt + vx r``), ``Bw`` and ``Dv`` diagonal.

Held wheels (both variants). The wheel equation ``Iw dω/dt = Rw Fx - Tb`` holds while the
wheel turns: the measured ``Tb`` is the torque the brake can transmit (pressure x pad
friction). A brake cannot turn a wheel backwards; once the wheel stops it holds it with
whatever torque balances ``Rw Fx`` (static pad friction, at most ``Tb``), so that torque
is unknown and the wheel equation says nothing about ``Fx``. The transition is therefore
``ω[k+1] = max(ω[k] + T (Rw Fx[k] - Tb) / Iw, 0)``, linearised at the estimate like the rest
of the model: where the free prediction is negative (the brake stops the wheel within the
period, or holds a locked wheel), the row of ω is zero in ``A`` and ``b`` (ω[k+1] = 0 plus
process noise, independent of ``Fx``), and a locked wheel's force is then estimated from
``ax``, ``ay`` and ``r`` alone. Without this the measured torque of a locked wheel, larger
than the one transmitted, biases its ``Fx`` and, through ``ax``, every other wheel's.

Velocity link (``observable`` variant, SPEC §5). With the paper's measurements nothing
measured depends on vx or vy (observability rank 11 of 13, null space e_vx, e_vy). The
``observable`` variant appends six pseudo-measurements of value known from the inputs:

* per wheel, the linear-tire slip relation ``Fx = Cs (Vc - Rw ω) / Vc``, written
  ``0 = Vc(vx, vy, r) - Rw ω - (V̄c / Cs) Fx + ε`` with the wheel-heading speed ``Vc`` of
  :mod:`estimators.kinematics`, ``Cs = slip_stiffness * Fz_static`` and ``V̄c = max(|V̂c|, v_min)``
  frozen at the current estimate (as ``r*`` is). Its std ``link_speed_std + V̄c *
  (link_slip_std + link_slip_gain * e + link_force_gain * ρ²)``, ``e = max(|ŝ| - link_slip_range, 0)``,
  is small in the linear tire range and grows with the estimated braking slip ``ŝ`` (current
  velocity estimate, measured wheel speed; catches saturation on low friction; for a wheel
  faster than the estimate, ``ŝ < 0``, the growth stops at three wheel-speed noise stds in slip,
  ``3 Rw sigma_omega / V̄c``: with brakes only no wheel outruns the car, so such a wheel shows
  that the estimate is low, typically after a long dead-reckoned stop, and it re-anchors it; the
  cap at the noise keeps noisy low-speed slips from weighting the two sides unequally) and with the
  force utilisation ``ρ = |F̂x| / (μ_max Fz)`` (estimated from the wheel dynamics, independent
  of the velocity estimate, so the gate cannot talk itself into a wrong speed), so that a
  wheel near the friction peak or locked carries little speed information: free-rolling and
  lightly braked wheels anchor the speed; under full ABS braking the filter falls back to
  dead reckoning from ax with a bounded covariance.
* Saturated braked wheels. On low friction a braked tire runs at large slip for a small
  force, so the link's error there is a steady bias (the tire curve's departure from the
  linear one), not white noise, and any finite weight drags the speed towards the wheel
  speeds. A braked wheel (``Tb > 0``) whose estimated slip exceeds ``link_sat_ratio`` times
  the slip its estimated force implies under the linear tire, ``|F̂x| / Cs``, by more than
  three wheel-speed noise stds in slip (``3 Rw sigma_omega / V̄c``) is taken as saturated (its
  secant slip stiffness has fallen below ``1 / link_sat_ratio`` of the linear one, far beyond
  the friction peak): the excess ``e_sat`` adds
  ``V̄c * link_sat_gain * e_sat`` to the std, which for the default gain switches the link
  off. No linear-range allowance is added: on ice (μ ≈ 0.05) the tire saturates at
  λ ≈ 0.01, and a controller that holds the slip at a few per cent there must not find the link
  on (it would drag the estimate down with the wheels, and the controller with it). ``F̂x``
  comes from the wheel dynamics, so the check compares the two independent sources of the
  link. An unbraked wheel carries no force at any friction and keeps the link (it is what
  re-anchors a wrong speed).

Speed constraint (``observable`` variant). The model has brake inputs only, which cannot drive
the car backwards: after each update the estimate is projected onto ``vx >= 0``
(:func:`constrain`; the covariance is left as it is). With every wheel locked the link is off
and the ax bias alone would otherwise carry the estimate below zero near standstill.
* per axle, the linear cornering relation ``Fyf = Cαf (δ - (vy + Lf r)/V̄x)``,
  ``Fyr = -Cαr (vy - Lr r)/V̄x`` with ``Cα = cornering_stiffness * Fz_static(axle)``,
  ``V̄x = max(v̂x, v_min)``; std ``Fz(axle) * (link_lat_std + link_lat_gain * ρ²)`` with
  ``ρ = |F̂y| / (μ_max Fz(axle))`` the lateral force utilisation, plus
  ``Fz(axle) * link_lat_slip_gain * e`` with ``e`` the larger slip excess
  ``max(|ŝ| - link_slip_range, 0)`` of the axle's two wheels (combined slip: a tire that
  uses its friction longitudinally has little cornering stiffness left, and a locked wheel
  slides, its lateral force set by the sliding direction rather than by ``Cα``). This link
  makes vy observable on straight roads as well. With locked wheels on an axle, ``ay`` and
  ``r`` alone cannot separate that axle's lateral force from its left/right ``Fx``
  difference, so a cornering link that stayed on there would bias both.
  At low speed the slip angle ``δ - (vy + Lf r)/V̄x`` means nothing (a steered car at rest has
  none, and its tyres carry no force): below ``link_lat_fade_speed`` (3 m/s) ``Cα`` in the link is
  scaled by ``v̂x / link_lat_fade_speed``, so that at rest the link says ``Fy = 0``. Without it a
  car steered by 0.05 rad at standstill was estimated to carry ``Cα δ``, 3-4 kN.

Both relations hold only near zero slip, which their state-dependent noise expresses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .params import IDX, EstimatorParams
from .kinematics import heading_speed, heading_speed_gradient, slip_ratio

N_STATE = 13
N_MEAS = 7
N_LINK = 6
VARIANTS: dict[str, int] = {"paper": N_MEAS, "observable": N_MEAS + N_LINK}
STATE_NAMES: tuple[str, ...] = (
    "vx", "vy", "r", "omega_fl", "omega_fr", "omega_rl", "omega_rr",
    "Fx_fl", "Fx_fr", "Fx_rl", "Fx_rr", "Fyf", "Fyr",
)  # fmt: skip

_m, _Iz, _Iw, _Rw = IDX["m"], IDX["Iz"], IDX["Iw"], IDX["Rw"]
_Lf, _Lr, _Tf, _Tr = IDX["Lf"], IDX["Lr"], IDX["Tf"], IDX["Tr"]
_dt, _phi, _Fzf, _Fzr = IDX["dt"], IDX["phi"], IDX["Fz_fl"], IDX["Fz_rl"]
_mu, _fstd = IDX["mu_max"], IDX["force_std_fraction"]
_sax, _say, _sr, _sw = IDX["sigma_ax"], IDX["sigma_ay"], IDX["sigma_r"], IDX["sigma_omega"]
_qa, _qr, _qw = IDX["accel_noise"], IDX["yaw_accel_noise"], IDX["wheel_accel_noise"]
_vmin, _cs, _ca = IDX["slip_v_min"], IDX["slip_stiffness"], IDX["cornering_stiffness"]
_lv, _ls, _lg, _lrng = IDX["link_speed_std"], IDX["link_slip_std"], IDX["link_slip_gain"], IDX["link_slip_range"]
_lf, _lsat, _lsr = IDX["link_force_gain"], IDX["link_sat_gain"], IDX["link_sat_ratio"]
_lat, _latg, _lats = IDX["link_lat_std"], IDX["link_lat_gain"], IDX["link_lat_slip_gain"]
_lfade = IDX["link_lat_fade_speed"]


@njit(cache=True)
def force_std(prm, j):
    """Stationary std [N] of friction force ``j`` (0-3: Fx fl..rr, 4: Fyf, 5: Fyr)."""
    Fz = prm[_Fzf] if j < 2 or j == 4 else prm[_Fzr]
    return prm[_fstd] * prm[_mu] * (Fz if j < 4 else 2.0 * Fz)


@njit(cache=True)
def force_stds(prm, out):
    """Stationary std of the six friction forces [N] into ``out``."""
    for j in range(6):
        out[j] = force_std(prm, j)


@njit(cache=True)
def build(X, Tb, y_meas, steer, prm, n_meas, A, b, Bw, C, Dv, y):
    """Fill ``A, b, Bw, C, Dv, y`` (zeroed here) of one vehicle for the step ``X[k] → X[k+1]``.

    ``X`` is the current estimate (linearisation point), ``Tb`` (4) the brake torques
    applied over the period [N m], ``y_meas`` (7) the measurements at ``k+1``, ``steer`` δ [rad],
    ``prm`` the packed parameters, ``n_meas`` 7 (paper) or 13 (with the velocity link).
    """
    A[:] = 0.0
    b[:] = 0.0
    Bw[:] = 0.0
    C[:] = 0.0
    Dv[:] = 0.0
    y[:] = 0.0
    n, p = Bw.shape[0], Dv.shape[0]
    dv = Dv.reshape(-1)[::p + 1]
    build_constant_entries(prm, n_meas, A, Bw.reshape(-1)[::n + 1], C, dv)
    build_step_entries(X, Tb, y_meas, steer, prm, n_meas, A, b, C, dv, y)


@njit(cache=True)
def build_constant_entries(prm, n_meas, A, bw, C, dv):
    """The entries of :func:`build`'s arrays that depend on the parameters alone, into ``A, C``
    and the diagonals ``bw`` (13) of ``Bw`` and ``dv`` (n_meas) of ``Dv``: written once, for
    arrays kept from step to step, where :func:`build_step_entries` writes the others."""
    for i in range(3):
        A[i, i] = 1.0
    for j in range(6):
        A[7 + j, 7 + j] = prm[_phi]
    sq = np.sqrt(prm[_dt])
    bw[0] = prm[_qa] * sq
    bw[1] = prm[_qa] * sq
    bw[2] = prm[_qr] * sq
    g = np.sqrt(1.0 - prm[_phi] * prm[_phi])
    for i in range(4):
        bw[3 + i] = prm[_qw] * sq
    for j in range(6):
        bw[7 + j] = force_std(prm, j) * g
    for i in range(5):
        C[2 + i, 2 + i] = 1.0
    dv[0], dv[1], dv[2] = prm[_sax], prm[_say], prm[_sr]
    for i in range(4):
        dv[3 + i] = prm[_sw]
    if n_meas == 7:
        return
    for i in range(4):
        C[7 + i, 3 + i] = -prm[_Rw]
    for i in (2, 3):  # the rear wheels' heading speeds vx ∓ Tr r (module docstring)
        C[7 + i, 0] = 1.0
        C[7 + i, 2] = prm[_Tr] if i == 3 else -prm[_Tr]
    for j in range(2):
        C[11 + j, 11 + j] = 1.0


@njit(cache=True)
def build_step_entries(X, Tb, y_meas, steer, prm, n_meas, A, b, C, dv, y):
    """:func:`build` into ``A, b, C, dv, y`` that hold :func:`build_constant_entries`'s entries and
    zeros elsewhere: the entries that depend on the state, the inputs or the steering angle.

    Every such entry that the model can make nonzero is written on every call (a held wheel's
    zeros included), so that a caller may keep the arrays from one step to the next and set them up
    once. ``dv`` is the diagonal of ``Dv`` (n_meas).
    """
    T, m, Iz, Iw, Rw = prm[_dt], prm[_m], prm[_Iz], prm[_Iw], prm[_Rw]
    Lf, Lr, Tf, Tr = prm[_Lf], prm[_Lr], prm[_Tf], prm[_Tr]
    c, s = np.cos(steer), np.sin(steer)
    fx_vx = (-c / m, -c / m, -1.0 / m, -1.0 / m, -s / m, 0.0)
    fx_vy = (-s / m, -s / m, 0.0, 0.0, c / m, 1.0 / m)
    fx_r = ((-Lf * s + Tf * c) / Iz, (-Lf * s - Tf * c) / Iz, Tr / Iz, -Tr / Iz, Lf * c / Iz, -Lr / Iz)
    A[0, 1] = T * X[2]
    A[1, 0] = -T * X[2]
    for j in range(6):
        A[0, 7 + j] = T * fx_vx[j]
        A[1, 7 + j] = T * fx_vy[j]
        A[2, 7 + j] = T * fx_r[j]
        C[0, 7 + j] = fx_vx[j]
        C[1, 7 + j] = fx_vy[j]
    for i in range(4):
        held = X[3 + i] + T * (Rw * X[7 + i] - Tb[i]) / Iw < 0.0  # (module docstring)
        A[3 + i, 3 + i] = 0.0 if held else 1.0
        A[3 + i, 7 + i] = 0.0 if held else T * Rw / Iw
        b[3 + i] = 0.0 if held else -T * Tb[i] / Iw
    for i in range(7):
        y[i] = y_meas[i]
    if n_meas == 7:
        return
    vmin = prm[_vmin]
    kf = Lf * s
    front_excess = rear_excess = 0.0  # the larger slip excess of the axle's two wheels
    for i in range(4):
        row = 7 + i
        front = i < 2
        if front:  # a rear wheel's gradient is constant (build_constant_entries)
            C[row, 0], C[row, 1], C[row, 2] = heading_speed_gradient(c, s, kf, i, Tf, Tr)
        vc = heading_speed(X[0], X[1], X[2], c, s, i, Lf, Tf, Tr)
        vbar = max(abs(vc), vmin)
        Fz = prm[_Fzf] if front else prm[_Fzr]
        C[row, 7 + i] = -vbar / (prm[_cs] * Fz)
        s_hat = slip_ratio(vc, Rw * y_meas[3 + i], vmin)[0]
        excess = max(abs(s_hat) - prm[_lrng], 0.0)
        if front:
            front_excess = max(front_excess, excess)
        else:
            rear_excess = max(rear_excess, excess)
        noise = 3.0 * Rw * prm[_sw] / vbar  # three wheel-speed noise stds in slip
        grow = excess if s_hat >= 0.0 else min(excess, noise)  # a wheel ahead of the estimate keeps the link
        rho = abs(X[7 + i]) / (prm[_mu] * Fz)
        sat = 0.0
        if Tb[i] > 0.0:
            sat = max(abs(s_hat) - prm[_lsr] * abs(X[7 + i]) / (prm[_cs] * Fz) - noise, 0.0)
        dv[row] = prm[_lv] + vbar * (prm[_ls] + prm[_lg] * grow + prm[_lf] * rho * rho + prm[_lsat] * sat)
    vx_bar = max(X[0], vmin)
    fade = min(max(X[0], 0.0) / prm[_lfade], 1.0)  # the slip-angle terms fade out towards rest (docstring)
    for j in range(2):
        row = 11 + j
        Fz = 2.0 * (prm[_Fzf] if j == 0 else prm[_Fzr])
        Ca = fade * prm[_ca] * Fz
        C[row, 1] = Ca / vx_bar
        C[row, 2] = (Lf if j == 0 else -Lr) * Ca / vx_bar
        rho = abs(X[11 + j]) / (prm[_mu] * Fz)
        dv[row] = Fz * (prm[_lat] + prm[_latg] * rho * rho + prm[_lats] * (front_excess if j == 0 else rear_excess))
        if j == 0:
            y[row] = Ca * steer


@njit(cache=True)
def constrain(X, n_meas):
    """Project the updated estimate onto ``vx >= 0`` (observable variant; module docstring)."""
    if n_meas != N_MEAS and X[0] < 0.0:
        X[0] = 0.0


@njit(cache=True)
def _build_batch(X, Tb, Y, steer, prm, n_meas, A, b, Bw, C, Dv, y):
    for v in range(X.shape[0]):
        build(X[v], Tb[v], Y[v], steer[v], prm, n_meas, A[v], b[v], Bw[v], C[v], Dv[v], y[v])


def linear_model(X, brake_torque, y, steer, params: EstimatorParams | None = None, dt: float = 0.01,
                 variant: str = "observable"):  # fmt: skip
    """The step's matrices for a batch, as plain float64 arrays.

    Args:
        X: (N, 13) linearisation point (current estimate). brake_torque: (N, 4) [N m].
        y: (N, 7) measurements at ``k+1``. steer: (N,) [rad]. variant: ``paper`` or ``observable``.

    Returns:
        ``(A, b, Bw, C, Dv, y_full)`` with shapes (N,13,13), (N,13), (N,13,13), (N,p,13),
        (N,p,p), (N,p); ``p`` is 7 (paper) or 13 (observable: pseudo-measurement values
        appended to ``y``).
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    p = VARIANTS[variant]
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    N = X.shape[0]
    Tb = np.ascontiguousarray(np.broadcast_to(brake_torque, (N, 4)), dtype=np.float64)
    Y = np.ascontiguousarray(np.broadcast_to(y, (N, 7)), dtype=np.float64)
    d = np.ascontiguousarray(np.broadcast_to(steer, (N,)), dtype=np.float64)
    out = (np.empty((N, 13, 13)), np.empty((N, 13)), np.empty((N, 13, 13)), np.empty((N, p, 13)),
           np.empty((N, p, p)), np.empty((N, p)))  # fmt: skip
    _build_batch(X, Tb, Y, d, (params or EstimatorParams()).packed(dt), p, *out)
    return out


def observability_matrix(As, Cs) -> np.ndarray:
    """Stacked observability matrix ``[C_0; C_1 A_0; C_2 A_1 A_0; …]`` of a time-varying system.

    Args:
        As: (K, n, n) transitions ``A_k`` (``X[k+1] = A_k X[k]``). Cs: (K, p, n) measurement matrices.
    """
    Phi = np.eye(As.shape[1])
    blocks = []
    for A, C in zip(As, Cs):
        blocks.append(C @ Phi)
        Phi = A @ Phi
    return np.vstack(blocks)
