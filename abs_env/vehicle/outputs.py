"""Conversion of plant-internal (ISO) quantities to the public output signs (SPEC §2).

This is the only place where signs change: braking slip lambda = 1 - R omega / (Vw cos alpha)
> 0 when braking (paper eq. 5, driving branch -1 + Vw cos alpha / (R omega)), longitudinal force
Fx > 0 when it retards the car, lateral force Fy > 0 to the left, slip angle > 0 when the
wheel points left of its velocity (paper eq. 4).

The truth of N vehicles is packed by one compiled call into an (N, NT) array whose columns
are named by :data:`SCALARS` and :data:`BLOCKS` (written by :func:`pack_one`);
:func:`public_truth` returns views of it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from abs_env.vehicle import layout as L

SLIP_SPEED_FLOOR = 0.1
"""Speed (m/s) below which the slip denominator is held, so slip is finite at standstill."""

SCALARS = ("t", "x", "y", "psi", "vx", "vy", "r", "ax", "ay", "z", "roll", "pitch", "distance")
BLOCKS = ("omega", "slip", "slip_angle", "Fx", "Fy", "Fz", "brake_torque", "brake_torque_applied", "mu", "surface",
          "rule", "steer")
BLOCK_WIDTH = {name: 2 if name == "steer" else 4 for name in BLOCKS}
COLUMNS: dict[str, int | slice] = {name: k for k, name in enumerate(SCALARS)}
_start = len(SCALARS)
for _name in BLOCKS:
    COLUMNS[_name] = slice(_start, _start + BLOCK_WIDTH[_name])
    _start += BLOCK_WIDTH[_name]
NT = _start
INTEGER_BLOCKS = ("surface", "rule")
_C = {name: (c.start if isinstance(c, slice) else c) for name, c in COLUMNS.items()}
C_OMEGA, C_SLIP, C_ALPHA, C_FX, C_FY, C_FZ = _C["omega"], _C["slip"], _C["slip_angle"], _C["Fx"], _C["Fy"], _C["Fz"]
C_TB, C_TAPP, C_MU, C_SURF, C_RULE, C_STEER = (_C[k] for k in ("brake_torque", "brake_torque_applied", "mu", "surface",
                                                               "rule", "steer"))


@njit(cache=True, inline="always")
def slip_of(v_wheel: float, rolling: float) -> float:
    """Paper eq. 5, both branches: (Vw cos alpha - R omega) / max(Vw cos alpha, R omega, floor); > 0 braking."""
    return (v_wheel - rolling) / max(v_wheel, rolling, SLIP_SPEED_FLOOR)


@njit(cache=True)
def pack_one(n, S, DS, WK, T, MU, SURF, RULE, P, out):
    """Write the public truth of vehicle n into out[n] (NT columns)."""
    s, ds, wk, o = S[n], DS[n], WK[n], out[n]
    o[0], o[1], o[2], o[3] = T[n], s[L.X], s[L.Y], s[L.YAW]
    o[4], o[5], o[6] = s[L.U], s[L.V], s[L.R]
    o[7] = ds[L.U] - s[L.V] * s[L.R]
    o[8] = ds[L.V] + s[L.U] * s[L.R]
    o[9], o[10], o[11], o[12] = s[L.Z], s[L.ROLL], s[L.PITCH], s[L.ODO]
    rw = P[n, L.P_RW]
    for i in range(4):
        vwx = wk[L.K_VWX + i]
        o[C_OMEGA + i] = s[L.OMEGA + i]
        o[C_SLIP + i] = slip_of(vwx, rw * s[L.OMEGA + i])
        o[C_ALPHA + i] = math.atan2(-wk[L.K_VWY + i], abs(vwx))
        o[C_FX + i] = -wk[L.K_FX + i]
        o[C_FY + i] = wk[L.K_FY + i]
        o[C_FZ + i] = wk[L.K_FZ + i]
        o[C_TB + i] = s[L.TB + i]
        o[C_TAPP + i] = wk[L.K_TAPP + i]
        o[C_MU + i] = MU[n, i]
        o[C_SURF + i] = SURF[n, i]
        o[C_RULE + i] = RULE[n, i]
    o[C_STEER], o[C_STEER + 1] = s[L.DELTA], s[L.DELTA + 1]


def public_truth(packed: np.ndarray) -> dict[str, np.ndarray]:
    """Named views of a packed (N, NT) truth array; surface and rule as integer arrays."""
    out = {name: packed[:, col] for name, col in COLUMNS.items()}
    for name in INTEGER_BLOCKS:
        out[name] = out[name].astype(np.int64)
    return out
