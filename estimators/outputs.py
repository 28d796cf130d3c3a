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


def _keys(first: int, slip: int) -> tuple:
    """``(name, index)`` pairs of one dictionary, the indices prebuilt (they select whole columns)."""
    pick = [(k, (slice(None), first + lo) if hi is None else (slice(None), slice(first + lo, first + hi)))
            for k, (lo, hi) in _FIELDS.items()]  # fmt: skip
    return tuple(pick) + (("slip", (slice(None), slice(slip, slip + 4))),)


_EST, _STD = _keys(X0, SLIP0), _keys(SX0, SSLIP0)
_NIS, _INNOV = (slice(None), NIS), (slice(None), slice(INNOV0, None))


def width(p: int) -> int:
    """Row width for ``p`` innovations."""
    return INNOV0 + p


def as_dicts(out: np.ndarray) -> dict:
    """``{vx, vy, r, omega (N,4), Fx (N,4), Fyf, Fyr, slip (N,4), std: {...}, nis, innovation}``."""
    est = {k: out[i] for k, i in _EST}
    est["std"] = {k: out[i] for k, i in _STD}
    est["nis"] = out[_NIS]
    est["innovation"] = out[_INNOV]
    return est
