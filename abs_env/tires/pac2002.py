"""Pacejka Magic Formula tire, PAC2002 (MF 5.2) subset.

Coefficients: the CommonRoad / Chrono sedan set (ADAMS handbook, 245/40 R18). Kept: pure
longitudinal and lateral slip and the combined-slip weights G_xa, G_yk. Set to zero, so that
the model is odd in kappa and tan(alpha): horizontal and vertical shifts, camber, load
dependence (dfz = 0), the kappa-induced side force S_Vyk, and r_By3. Slip variables are
kappa (clipped to [-1, 1]) and alpha* = tan(alpha) as in MF 5.2.

    Fx0 = Dx sin(Cx atan(Bx k - Ex (Bx k - atan(Bx k)))),   Dx = mu Fz,    Bx Cx Dx = p_Kx1 Fz
    Fy0 = Dy sin(Cy atan(By a - Ey (By a - atan(By a)))),   Dy = mu_y Fz,  By Cy Dy = |p_Ky1| Fz
    G_xa = cos(r_Cx1 atan(B_xa a - r_Ex1 (B_xa a - atan(B_xa a)))),  B_xa = r_Bx1 cos(atan(r_Bx2 k))
    G_yk = cos(r_Cy1 atan(B_yk k - r_Ey1 (B_yk k - atan(B_yk k)))),  B_yk = r_By1 cos(atan(r_By2 a))
    F_MF = (Fx0 G_xa, Fy0 G_yk)
    F = |F_MF| unit((1 - r_s) F_MF / |F_MF| + r_s (kappa, alpha*) / |(kappa, alpha*)|)
    F = F / max(1, |(Fx / (mu Fz), Fy / (mu_y Fz))|)                 (the friction ellipse)

The last line turns the combined force towards the sliding velocity by STI's sliding ratio
r_s = |v_slide|/|v| = sqrt(kappa^2 + alpha*^2) cos(alpha) (0 rolling straight, 1 locked): a
locked wheel slides opposite to its sliding velocity (with the G weights alone its force angle
is 0.3 to 1.2 times the sliding angle of the default set), pure slip is unchanged.

Road friction: lambda_mu = mu / p_Dx1 on both peaks, so mu_x = mu and mu_y = (p_Dy1/p_Dx1) mu;
the slip stiffnesses do not depend on mu. With dfz = 0 the factor Fz cancels in B = K/(C D),
so no 0/0 guard is needed; E is capped at 1 (Chrono). The weights are clipped to >= 0: with
r_Cx1 > 1 the cosine turns negative above alpha ~ 25 deg (at kappa = 0), which would reverse
the braking force. For Cx, Cy in (0, 2) the sines are >= 0 on slip >= 0.

Bound: the G weights alone give only |Fx0 G_xa| <= mu Fz and |Fy0 G_yk| <= (p_Dy1/p_Dx1) mu Fz,
hence |F| <= sqrt(1 + (p_Dy1/p_Dx1)^2) mu Fz (1.342 mu Fz for the default set; 1.30 reached at
a large slip and slip angle). The last line scales a combined force back onto the ellipse of the
two peaks, so |F| <= mu Fz (mu_y <= mu); pure slip, which cannot leave it, is unchanged.

Kernel: ``kernels.pac2002_force``.
"""

from __future__ import annotations

import numpy as np

from ._validate import require
from .kernels import (
    PAC_CX, PAC_CY, PAC_DX, PAC_DY, PAC_EX, PAC_EY, PAC_KX, PAC_KY, PAC_N_PARAMS,
    PAC_RBX1, PAC_RBX2, PAC_RBY1, PAC_RBY2, PAC_RCX1, PAC_RCY1, PAC_REX1, PAC_REY1,
)

DEFAULTS: dict[str, float] = {
    "p_cx1": 1.6411,
    "p_dx1": 1.1739,
    "p_ex1": 0.46403,
    "p_kx1": 22.303,
    "p_cy1": 1.3507,
    "p_dy1": 1.0489,
    "p_ey1": -0.0074722,
    "p_ky1": -21.92,
    "r_bx1": 13.276,
    "r_bx2": -13.778,
    "r_cx1": 1.2568,
    "r_ex1": 0.65225,
    "r_by1": 7.1433,
    "r_by2": 9.1916,
    "r_cy1": 1.0719,
    "r_ey1": -0.27572,
}

_LAYOUT: dict[str, int] = {
    "p_cx1": PAC_CX, "p_dx1": PAC_DX, "p_ex1": PAC_EX, "p_kx1": PAC_KX,
    "p_cy1": PAC_CY, "p_dy1": PAC_DY, "p_ey1": PAC_EY, "p_ky1": PAC_KY,
    "r_bx1": PAC_RBX1, "r_bx2": PAC_RBX2, "r_cx1": PAC_RCX1, "r_ex1": PAC_REX1,
    "r_by1": PAC_RBY1, "r_by2": PAC_RBY2, "r_cy1": PAC_RCY1, "r_ey1": PAC_REY1,
}


def make_params(**overrides: float) -> np.ndarray:
    """Parameter array from ``DEFAULTS`` plus overrides (MF 5.2 names, lower case).

    E coefficients are capped at 1, |p_ky1| is stored. Raises ValueError naming an unknown or
    invalid field.
    """
    unknown = set(overrides) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown PAC2002 parameter(s) {sorted(unknown)}; valid: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **overrides}
    for name in ("p_cx1", "p_cy1"):
        require(name, p[name], 0.0 < p[name] < 2.0, "in (0, 2)")
    for name in ("p_dx1", "p_dy1", "p_kx1", "r_bx1", "r_by1", "r_cx1", "r_cy1"):
        require(name, p[name], p[name] > 0.0, "> 0")
    require("p_ky1", p["p_ky1"], p["p_ky1"] != 0.0, "non-zero")
    for name in ("p_ex1", "p_ey1", "r_bx2", "r_ex1", "r_by2", "r_ey1"):
        require(name, p[name], True, "finite")
    tp = np.empty(PAC_N_PARAMS, dtype=np.float64)
    for name, index in _LAYOUT.items():
        tp[index] = p[name]
    for i in (PAC_EX, PAC_EY, PAC_REX1, PAC_REY1):
        tp[i] = min(tp[i], 1.0)
    tp[PAC_KY] = abs(tp[PAC_KY])
    return tp
