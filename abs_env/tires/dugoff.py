"""Dugoff (1970) tire with load-proportional stiffnesses.

With braking slip s in [0, 1], t = tan(alpha), C_x = cx Fz, C_y = cy Fz and H = sqrt((C_x s)^2
+ (C_y t)^2):

    lambda = mu Fz (1 - s) / (2 H),   f = (2 - lambda) lambda if lambda < 1 else 1
    (|Fx|, |Fy|) = (C_x s, C_y t) f / (1 - s)

Written without dividing by (1 - s): for lambda < 1, f / (1 - s) = (2 - lambda) mu Fz / (2 H);
for lambda >= 1, (1 - s) >= 2 H / (mu Fz) > 0. The locked wheel (s = 1) gives mu Fz along
(C_x s, C_y t), zero slip gives 0. The resultant is |F| = (1 - lambda/2) mu Fz for lambda < 1
and H/(1 - s) <= mu Fz / 2 otherwise, so |F| <= mu Fz; pure braking rises monotonically to
mu Fz at s = 1 (no post-peak fall-off).

Defaults: cx = 17.9 (the STI P185/70R13 CS/FZ), cy = 15 per rad (passenger-car range 12-20).

Kernel: ``kernels.dugoff_force``.
"""

from __future__ import annotations

import numpy as np

from ._validate import require
from .kernels import DUG_CX, DUG_CY, DUG_N_PARAMS

DEFAULTS: dict[str, float] = {"cx": 17.9, "cy": 15.0}


def make_params(**overrides: float) -> np.ndarray:
    """Parameter array [cx, cy] (stiffness per unit load); ValueError names a bad field."""
    unknown = set(overrides) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown Dugoff parameter(s) {sorted(unknown)}; valid: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **overrides}
    tp = np.empty(DUG_N_PARAMS, dtype=np.float64)
    tp[DUG_CX] = require("cx", p["cx"], p["cx"] > 0.0, "> 0")
    tp[DUG_CY] = require("cy", p["cy"], p["cy"] > 0.0, "> 0")
    return tp
