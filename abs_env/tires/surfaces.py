"""Road surface presets: names and Burckhardt friction-slip coefficients.

The Burckhardt curve of a surface is

    mu(s) = c1 * (1 - exp(-c2 * s)) - c3 * s,    s = braking slip in [0, 1],

with the coefficients of Burckhardt (1993), *Fahrwerktechnik: Radschlupf-Regelsysteme*,
as reproduced in Kiencke & Nielsen, *Automotive Control Systems*. The peak friction of each
row (``burckhardt_peak``) is the surface's nominal peak mu used by the road presets.
"""

from __future__ import annotations

import math

import numpy as np

SURFACE_NAMES: tuple[str, ...] = (
    "dry_asphalt",
    "wet_asphalt",
    "dry_concrete",
    "dry_cobblestone",
    "wet_cobblestone",
    "snow",
    "ice",
)

# Rows in the order of SURFACE_NAMES; columns c1 [-], c2 [-], c3 [-].
BURCKHARDT_COEFFS: np.ndarray = np.array(
    [
        [1.2801, 23.99, 0.52],
        [0.857, 33.822, 0.347],
        [1.1973, 25.168, 0.5373],
        [1.3713, 6.4565, 0.6691],
        [0.4004, 33.708, 0.1204],
        [0.1946, 94.129, 0.0646],
        [0.05, 306.39, 0.0],
    ],
    dtype=np.float64,
)
BURCKHARDT_COEFFS.setflags(write=False)


def burckhardt_peak(row: int) -> tuple[float, float]:
    """Analytic peak of the Burckhardt curve of surface ``row`` on s in [0, 1].

    Returns ``(s_peak, mu_peak)``: braking slip (positive) and friction coefficient.
    Setting d mu/ds = c1 c2 exp(-c2 s) - c3 = 0 gives s* = ln(c1 c2 / c3) / c2; a curve
    that still rises at s = 1 (c3 = 0, e.g. ice) peaks at s = 1.
    """
    if not 0 <= row < len(SURFACE_NAMES):
        raise ValueError(f"surface row must be in 0..{len(SURFACE_NAMES) - 1}, got {row}")
    c1, c2, c3 = (float(c) for c in BURCKHARDT_COEFFS[row])
    if c3 <= 0.0:
        s_peak = 1.0
    else:
        s_peak = min(max(math.log(c1 * c2 / c3) / c2, 0.0), 1.0)
    mu_peak = c1 * -math.expm1(-c2 * s_peak) - c3 * s_peak
    return s_peak, mu_peak
