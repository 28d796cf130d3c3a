"""Packing of estimator results into the public dictionaries (one place for all estimators).

Every estimator writes one row per vehicle laid out as :data:`COLUMNS`; :func:`as_dicts`
turns the (N, K) array into the estimate and std dictionaries without copying. Signs are
the paper's, which are also the public ones (SPEC §2): ``Fx`` > 0 retarding, ``Fy`` > 0 to
the left, slip > 0 braking.
"""

from __future__ import annotations

import numpy as np

#: Column layout: 13 states, 13 state stds, 4 slips, 4 slip stds, NIS, then the innovation.
X0, SX0, SLIP0, SSLIP0, NIS = 0, 13, 26, 30, 34
INNOV0 = 35

_FIELDS = {"vx": (0, None), "vy": (1, None), "r": (2, None), "omega": (3, 7), "Fx": (7, 11), "Fyf": (11, None),
           "Fyr": (12, None)}  # fmt: skip


def width(p: int) -> int:
    """Row width for ``p`` innovations."""
    return INNOV0 + p


def as_dicts(out: np.ndarray) -> dict:
    """``{vx, vy, r, omega (N,4), Fx (N,4), Fyf, Fyr, slip (N,4), std: {...}, nis, innovation}``."""
    est = {}
    std = {}
    for key, (lo, hi) in _FIELDS.items():
        est[key] = out[:, X0 + lo] if hi is None else out[:, X0 + lo: X0 + hi]
        std[key] = out[:, SX0 + lo] if hi is None else out[:, SX0 + lo: SX0 + hi]
    est["slip"] = out[:, SLIP0:SLIP0 + 4]
    std["slip"] = out[:, SSLIP0:SSLIP0 + 4]
    est["std"] = std
    est["nis"] = out[:, NIS]
    est["innovation"] = out[:, INNOV0:]
    return est
