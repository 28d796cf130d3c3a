"""STI composite-slip tire model (Szostak, Allen & Rosenthal, 1988), SI reformulation.

With S the braking slip (0 free rolling, 1 locked), alpha the slip angle, mu the road's peak
friction coefficient and Fz the wheel load:

    C_alpha(Fz) = A0 + A1 Fz - (A1/A2) Fz^2                  cornering stiffness [N/rad]
    C_s(Fz)     = (CS/FZ) Fz                                 longitudinal slip stiffness [N]
    r_s         = sqrt(sin^2 alpha + S^2 cos^2 alpha)        slip magnitude |v_slide|/v
    C_s'        = C_s + (C_alpha - C_s) r_s
    mu_s        = mu (1 - K_mu r_s)                          friction decay
    sigma       = pi/(4 mu Fz) (1 - K_a Fx/Fz)^2 sqrt(C_alpha^2 tan^2 alpha + C_s^2 (S/(1-S))^2)
    f(sigma)    = (C1 s^3 + C2 s^2 + (4/pi) s) / (C1 s^3 + C3 s^2 + C4 s + 1),  s = sigma
    D           = sqrt(C_alpha^2 tan^2 alpha + C_s'^2 S^2)
    |Fx| = mu_s Fz f(sigma) C_s' S / D,   |Fy| = mu_s Fz f(sigma) C_alpha tan(alpha) / D

The contact length of the source cancels except in the load-shift factor (1 - K_a Fx/Fz)^2,
which the source evaluates with the force it is computing; it is resolved here with one
fixed-point pass (first Fx with the factor 1, then f(sigma) once more with that Fx), skipped
when K_a = 0. (1 - S) is floored at 1e-6, so the locked wheel is finite.

Small-slip limit: f -> (4/pi) sigma, so Fx -> C_s S and Fy -> C_alpha tan(alpha): the
stiffnesses do not depend on mu. The resultant is |F| = mu_s Fz f(sigma) <= mu Fz max f;
for the default C1..C4 max f = 0.999 < 1, so |F| < mu Fz. Pure braking at S = 1 gives
mu (1 - K_mu) f(sigma_lock) with 1 - f(sigma_lock) ~ 2e-8.

Default parameters: the P185/70R13 set of the source, in lb and lb/rad (A0..A2 with Fz in
lb); ``make_params`` converts the C_alpha coefficients to SI once. The quadratic C_alpha(Fz)
turns negative above its upper root (11.3 kN for P185/70R13); it is floored at 1 % of its
maximum. Kernel: ``kernels.sti_force``.
"""

from __future__ import annotations

import numpy as np

from ._validate import require
from .kernels import (
    STI_C1, STI_C2, STI_C3, STI_C4, STI_CA0, STI_CA1, STI_CA2, STI_CA_MIN, STI_CS_FZ, STI_K_A, STI_K_MU,
    STI_N_PARAMS,
)

LBF = 4.4482216152605  # N per pound-force

# P185/70R13 (source units: A0 lb/rad, A1 1/rad, A2 lb; CS/FZ, K_a, K_mu, C1..C4 dimensionless).
DEFAULTS: dict[str, float] = {
    "a0": 1068.0,
    "a1": 11.3,
    "a2": 2442.73,
    "cs_fz": 17.91,
    "k_mu": 0.124,
    "k_a": 0.05,
    "c1": 1.0,
    "c2": 0.34,
    "c3": 0.57,
    "c4": 0.32,
}

_CA_FLOOR = 0.01  # C_alpha floor as a fraction of the maximum of the quadratic


def make_params(**overrides: float) -> np.ndarray:
    """SI parameter array from source-unit coefficients (``DEFAULTS`` plus overrides).

    Keys: a0 [lb/rad], a1 [1/rad], a2 [lb], cs_fz [-], k_mu [-], k_a [-], c1..c4 [-].
    Raises ValueError naming an unknown or invalid field.
    """
    unknown = set(overrides) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown STI parameter(s) {sorted(unknown)}; valid: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **overrides}
    a0 = require("a0", p["a0"], p["a0"] > 0.0, "> 0")
    a1 = require("a1", p["a1"], p["a1"] >= 0.0, ">= 0")
    a2 = require("a2", p["a2"], p["a2"] > 0.0, "> 0")
    cs_fz = require("cs_fz", p["cs_fz"], p["cs_fz"] > 0.0, "> 0")
    k_mu = require("k_mu", p["k_mu"], 0.0 <= p["k_mu"] < 1.0, "in [0, 1)")
    k_a = require("k_a", p["k_a"], 0.0 <= p["k_a"] < 0.5, "in [0, 0.5)")
    c1 = require("c1", p["c1"], p["c1"] > 0.0, "> 0")
    c2 = require("c2", p["c2"], p["c2"] >= 0.0, ">= 0")
    c3 = require("c3", p["c3"], p["c3"] >= 0.0, ">= 0")
    c4 = require("c4", p["c4"], p["c4"] >= 0.0, ">= 0")
    tp = np.empty(STI_N_PARAMS, dtype=np.float64)
    tp[STI_CA0] = a0 * LBF
    tp[STI_CA1] = a1
    tp[STI_CA2] = -(a1 / a2) / LBF
    tp[STI_CA_MIN] = _CA_FLOOR * (a0 + 0.25 * a1 * a2) * LBF  # maximum at Fz = A2/2
    tp[STI_CS_FZ] = cs_fz
    tp[STI_K_MU] = k_mu
    tp[STI_K_A] = k_a
    tp[STI_C1], tp[STI_C2], tp[STI_C3], tp[STI_C4] = c1, c2, c3, c4
    return tp
