"""Conversion of plant-internal (ISO) quantities to the public output signs (SPEC §2).

This is the only place where signs change: braking slip lambda = 1 - R omega / (Vw cos alpha)
> 0 when braking (paper eq. 5, driving branch -1 + Vw cos alpha / (R omega)), longitudinal force
Fx > 0 when it retards the car, lateral force Fy > 0 to the left, slip angle > 0 when the
wheel points left of its velocity (paper eq. 4).
"""

from __future__ import annotations

import numpy as np

from abs_env.vehicle import layout as L

SLIP_SPEED_FLOOR = 0.1
"""Speed (m/s) below which the slip denominator is held, so slip is finite at standstill."""


def braking_slip(v_wheel: np.ndarray, omega: np.ndarray, radius: float | np.ndarray) -> np.ndarray:
    """Paper eq. 5: (Vw cos alpha - R omega) / max(Vw cos alpha, R omega, floor); > 0 braking."""
    rolling = radius * omega
    return (v_wheel - rolling) / np.maximum(np.maximum(v_wheel, rolling), SLIP_SPEED_FLOOR)


def public_truth(s, ds, wk, t, mu, surf, p) -> dict[str, np.ndarray]:
    """Named true signals for N vehicles from states s, derivatives ds and work rows wk."""
    c4 = lambda k: wk[:, k : k + 4].copy()  # noqa: E731 - per-corner block
    vwx, vwy = c4(L.K_VWX), c4(L.K_VWY)
    omega = s[:, L.OMEGA : L.OMEGA + 4].copy()
    return {
        "t": t.copy(),
        "x": s[:, L.X].copy(),
        "y": s[:, L.Y].copy(),
        "psi": s[:, L.YAW].copy(),
        "vx": s[:, L.U].copy(),
        "vy": s[:, L.V].copy(),
        "r": s[:, L.R].copy(),
        "ax": ds[:, L.U] - s[:, L.V] * s[:, L.R],
        "ay": ds[:, L.V] + s[:, L.U] * s[:, L.R],
        "z": s[:, L.Z].copy(),
        "roll": s[:, L.ROLL].copy(),
        "pitch": s[:, L.PITCH].copy(),
        "omega": omega,
        "slip": braking_slip(vwx, omega, p[:, L.P_RW, None]),
        "slip_angle": np.arctan2(-vwy, np.abs(vwx)),
        "Fx": -c4(L.K_FX),
        "Fy": c4(L.K_FY),
        "Fz": c4(L.K_FZ),
        "brake_torque": s[:, L.TB : L.TB + 4].copy(),
        "brake_torque_applied": c4(L.K_TAPP),
        "steer": s[:, L.DELTA : L.DELTA + 2].copy(),
        "mu": mu.copy(),
        "surface": surf.copy(),
        "distance": s[:, L.ODO].copy(),
    }
