"""Wheel-centre speeds and longitudinal slip (PAPER.md eq. 1, 3–5).

Signs: slip > 0 when braking (the wheel turns slower than the road under it), < 0 when
driving. Wheel order fl, fr, rl, rr.

``V cos α`` of eq. 3–4 is the wheel-centre velocity projected on the wheel heading,
``Vc_fl = (vx - Tf r) cos δ + (vy + Lf r) sin δ`` and alike (front wheels steered by δ, rear
not). The projection equals eq. 3–4 for forward motion and stays defined at any speed.

Low-speed regularisation: eq. 5 braking ``1 - Rω/Vc`` and driving ``-1 + Vc/(Rω)`` are
both ``(Vc - Rω) / max(Vc, Rω)``; the denominator is floored at ``v_min``
(``EstimatorParams.slip_v_min``, 0.5 m/s) and the result clipped to [-1, 1]. Slip is then
finite and continuous everywhere, exact above ``v_min`` and tends to 0 at standstill
(where it is physically undefined).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .params import EstimatorParams


@njit(cache=True)
def heading_speed(vx, vy, r, c, s, i, Lf, Tf, Tr):
    """``Vc`` (m/s) of wheel ``i`` (0–3: fl, fr, rl, rr) from ``c, s = cos δ, sin δ``."""
    if i < 2:
        return (vx + (Tf if i == 1 else -Tf) * r) * c + (vy + Lf * r) * s
    return vx + (Tr if i == 3 else -Tr) * r


@njit(cache=True)
def heading_speed_gradient(c, s, kf, i, Tf, Tr):
    """``d Vc / d(vx, vy, r)`` of wheel ``i`` (:func:`heading_speed`) from ``c, s = cos δ, sin δ``
    and ``kf = Lf sin δ``: fl ``(c, s, kf - Tf c)``, fr ``(c, s, kf + Tf c)``, rl ``(1, 0, -Tr)``,
    rr ``(1, 0, Tr)``."""
    if i < 2:
        return c, s, (kf + Tf * c if i == 1 else kf - Tf * c)
    return 1.0, 0.0, (Tr if i == 3 else -Tr)


@njit(cache=True)
def slip_ratio(vc, r_omega, v_min):
    """Regularised slip ``(Vc - Rω) / max(|Vc|, |Rω|, v_min)`` clipped to [-1, 1], with ``d/dVc`` and ``d/d(Rω)``."""
    d = max(abs(vc), abs(r_omega), v_min)
    s = (vc - r_omega) / d
    if d == abs(vc) and d > v_min:
        dvc, drw = r_omega / (vc * abs(vc)), -1.0 / d
    elif d == abs(r_omega) and d > v_min:
        dvc, drw = 1.0 / d, -vc / (r_omega * abs(r_omega))
    else:
        dvc, drw = 1.0 / d, -1.0 / d
    if s > 1.0:
        return 1.0, 0.0, 0.0
    if s < -1.0:
        return -1.0, 0.0, 0.0
    return s, dvc, drw


@njit(cache=True)
def _slip_batch(vx, vy, r, omega, steer, prm, out):
    for v in range(vx.shape[0]):
        c, s = np.cos(steer[v]), np.sin(steer[v])
        for i in range(4):
            vc = heading_speed(vx[v], vy[v], r[v], c, s, i, prm[0], prm[2], prm[3])
            out[v, i] = slip_ratio(vc, prm[4] * omega[v, i], prm[5])[0]


def slip(vx, vy, r, omega, steer, params: EstimatorParams | None = None) -> np.ndarray:
    """Longitudinal slip of the four wheels, > 0 braking.

    Args:
        vx, vy: (N,) body velocity at the CG [m/s] (x forward, y left).
        r: (N,) yaw rate [rad/s], > 0 turning left. omega: (N, 4) wheel spins [rad/s].
        steer: (N,) front road-wheel angle [rad], > 0 left.
        params: geometry, radius and ``slip_v_min`` (defaults: the paper's car).

    Returns:
        (N, 4) slip in [-1, 1].
    """
    params = params or EstimatorParams()
    vx, vy, r, steer = (np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in (vx, vy, r, steer))
    omega = np.atleast_2d(np.asarray(omega, dtype=np.float64))
    N = omega.shape[0]
    if omega.shape != (N, 4):
        raise ValueError(f"omega must have shape (N, 4), got {omega.shape}")
    vx, vy, r, steer = (np.ascontiguousarray(np.broadcast_to(a, (N,))) for a in (vx, vy, r, steer))
    prm = np.array([params.Lf, params.Lr, params.Tf, params.Tr, params.Rw, params.slip_v_min])
    out = np.empty((N, 4))
    _slip_batch(vx, vy, r, omega, steer, prm, out)
    return out
