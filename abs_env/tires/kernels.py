"""Compiled tire kernels: one dispatch entry point for all models, plus batched loops.

``tire_force`` and ``tire_stiffness`` are called from compiled vehicle code; they allocate
nothing and raise nothing. Symmetry is imposed here: each model evaluates the magnitudes
(|Fx|, |Fy|) from s = min(|kappa|, 1) and t = |tan alpha| on its physically exact braking
branch, and the signs of kappa and tan(alpha) are restored, so every model is exactly odd in
both and the drive side mirrors braking.

All compiled code and the parameter layouts it reads live in this one file: numba's on-disk
cache of a function is invalidated only by changes to the file that defines it, not by
changes to functions or globals it uses from other files (so a cached caller elsewhere, such as
the vehicle integrator, keeps a stale copy of these kernels until its cache is cleared). The
equations and parameter builders are documented in the model modules (``sti``, ``pac2002``,
``burckhardt``, ``dugoff``). Every kernel assumes fz > 0 and mu >= MU_MIN (checked by the
dispatcher) and is finite for all such inputs with fz below 1e100 N. ``tp`` must be an array
built by that model's ``make_params`` (indices are not bounds-checked).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

STI, PAC2002, BURCKHARDT, DUGOFF = 0, 1, 2, 3

# |tan alpha| is clipped here (alpha = 89.99994 deg); it keeps every model finite for
# tan(alpha) = inf (v_wx = 0) and changes nothing below.
TAN_ALPHA_MAX = 1.0e6
# Friction coefficients below this are treated as a frictionless road (zero force); it keeps
# the Magic Formula's B = K/(C mu) finite.
MU_MIN = 1.0e-12

# Parameter layouts.
STI_CA0, STI_CA1, STI_CA2, STI_CA_MIN, STI_CS_FZ, STI_K_MU, STI_K_A, STI_C1, STI_C2, STI_C3, STI_C4 = range(11)
STI_N_PARAMS = 11
(PAC_CX, PAC_DX, PAC_EX, PAC_KX, PAC_CY, PAC_DY, PAC_EY, PAC_KY,
 PAC_RBX1, PAC_RBX2, PAC_RCX1, PAC_REX1, PAC_RBY1, PAC_RBY2, PAC_RCY1, PAC_REY1) = range(16)
PAC_N_PARAMS = 16
BUR_KY = 0  # then one row per surface: c1, c2, c3, mu_peak
BUR_ROW_START = 1
BUR_ROW_STRIDE = 4
DUG_CX, DUG_CY = 0, 1
DUG_N_PARAMS = 2

_GRID = 200  # peak search: dense grid on [0, 1], then golden section in the best cells
_GOLDEN_TOL = 1e-9


# --- STI -----------------------------------------------------------------------------------

@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _sti_c_alpha(tp: np.ndarray, fz: float) -> float:
    return max(tp[STI_CA0] + fz * (tp[STI_CA1] + fz * tp[STI_CA2]), tp[STI_CA_MIN])


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _sti_saturation(tp: np.ndarray, sigma: float) -> float:
    """f(sigma); sigma is capped at 1e50, where f = 1 to double precision."""
    c1, c2, c3, c4 = tp[STI_C1], tp[STI_C2], tp[STI_C3], tp[STI_C4]
    sigma = min(sigma, 1e50)
    num = sigma * (4.0 / math.pi + sigma * (c2 + sigma * c1))
    return num / (1.0 + sigma * (c4 + sigma * (c3 + sigma * c1)))


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def sti_force(tp: np.ndarray, s: float, t: float, fz: float, mu: float) -> tuple[float, float]:
    """STI (|Fx|, |Fy|) in N; s braking slip in [0, 1], t = |tan alpha|."""
    c_alpha = _sti_c_alpha(tp, fz)
    c_s = tp[STI_CS_FZ] * fz
    r_s = min(math.sqrt((t * t + s * s) / (1.0 + t * t)), 1.0)  # sqrt(sin^2 + S^2 cos^2)
    ux = (c_s + (c_alpha - c_s) * r_s) * s  # force direction (C_s' S, C_alpha tan alpha)
    uy = c_alpha * t
    # sigma per unit load (C_alpha tan(alpha)/Fz may overflow to inf, giving f = 1, never nan)
    a = uy / fz
    b = tp[STI_CS_FZ] * (s / max(1.0 - s, 1e-6))
    sigma = 0.25 * math.pi * math.sqrt(a * a + b * b) / mu
    if max(ux, uy) < 1e-150:  # rescale exactly so that the squares below do not underflow
        if ux == 0.0 and uy == 0.0:
            return 0.0, 0.0
        ux *= 2.0**600
        uy *= 2.0**600
    d = math.sqrt(ux * ux + uy * uy)
    mu_s = mu * (1.0 - tp[STI_K_MU] * r_s)
    ex = ux / d  # unit direction of the force
    ey = uy / d
    f = _sti_saturation(tp, sigma)
    k_a = tp[STI_K_A]
    if k_a != 0.0:
        shrink = 1.0 - k_a * mu_s * f * ex  # 1 - K_a Fx/Fz with the first-pass Fx
        f = _sti_saturation(tp, sigma * shrink * shrink)
    force = mu_s * f * fz
    return force * ex, force * ey


# --- PAC2002 -------------------------------------------------------------------------------

@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _mf_angle(b: float, e: float, x: float) -> float:
    """atan(b x - e (b x - atan(b x)))."""
    bx = b * x
    return math.atan(bx - e * (bx - math.atan(bx)))


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def pac2002_force(tp: np.ndarray, s: float, t: float, fz: float, mu: float) -> tuple[float, float]:
    """PAC2002 (|Fx|, |Fy|) in N; s = |kappa| in [0, 1], t = |tan alpha|.

    Pure slip in one direction skips the other direction's terms (their weight is 1 exactly).
    """
    fx = 0.0
    fy = 0.0
    if s > 0.0:
        cx = tp[PAC_CX]
        fx = mu * fz * math.sin(cx * _mf_angle(tp[PAC_KX] / (cx * mu), tp[PAC_EX], s))
    if t > 0.0:
        cy = tp[PAC_CY]
        mu_y = tp[PAC_DY] * mu / tp[PAC_DX]
        fy = mu_y * fz * math.sin(cy * _mf_angle(tp[PAC_KY] / (cy * mu_y), tp[PAC_EY], t))
    if s > 0.0 and t > 0.0:
        rb = tp[PAC_RBX2] * s
        g_xa = math.cos(tp[PAC_RCX1] * _mf_angle(tp[PAC_RBX1] / math.sqrt(1.0 + rb * rb), tp[PAC_REX1], t))
        rb = tp[PAC_RBY2] * t
        g_yk = math.cos(tp[PAC_RCY1] * _mf_angle(tp[PAC_RBY1] / math.sqrt(1.0 + rb * rb), tp[PAC_REY1], s))
        fx *= max(g_xa, 0.0)
        fy *= max(g_yk, 0.0)
        f = math.hypot(fx, fy)
        if f > 0.0:  # turn towards the sliding velocity (s, t) by STI's r_s = |v_slide|/v: opposite to it at lock
            scale = 2.0**600 if f < 1e-150 else 1.0  # exact rescaling keeps the reciprocals finite
            fx *= scale
            fy *= scale
            f *= scale
            c = 1.0 / math.sqrt(1.0 + t * t)  # cos alpha
            r_s = min(math.hypot(s, t) * c, 1.0)
            gx = (1.0 - r_s) * fx + f * c * s  # (1 - r_s) F + r_s |F| (s, t)/|(s, t)|
            gy = (1.0 - r_s) * fy + f * c * t
            g = f / (math.hypot(gx, gy) * scale)
            fx, fy = gx * g, gy * g
        # the friction ellipse of the two peaks, mu Fz and mu_y Fz (the G weights alone allow 1.3 mu Fz)
        ellipse = math.hypot(fx / (mu * fz), fy / (tp[PAC_DY] * mu / tp[PAC_DX] * fz))
        if ellipse > 1.0:
            fx /= ellipse
            fy /= ellipse
    return fx, fy


# --- Burckhardt ----------------------------------------------------------------------------

@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _bur_row(tp: np.ndarray, surface: int) -> int:
    """Start index of the coefficient row ``surface`` (clipped to the table)."""
    n_rows = (tp.shape[0] - BUR_ROW_START) // BUR_ROW_STRIDE
    return BUR_ROW_START + BUR_ROW_STRIDE * min(max(surface, 0), n_rows - 1)


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def burckhardt_force(tp: np.ndarray, s: float, t: float, fz: float, mu: float, surface: int) -> tuple[float, float]:
    """Burckhardt (|Fx|, |Fy|) in N; s = |kappa| in [0, 1], t = |tan alpha|."""
    b = _bur_row(tp, surface)
    c = 1.0 / math.sqrt(1.0 + t * t)  # cos alpha: (sx, sa) is the sliding velocity over the wheel's ground speed
    sx = s * c
    sa = t * c
    k_y = tp[BUR_KY]
    sy = (k_y + (1.0 - k_y) * min(math.sqrt(sx * sx + sa * sa), 1.0)) * sa
    s_res = math.sqrt(sx * sx + sy * sy)
    if s_res == 0.0:  # zero slip, or slip below the underflow threshold of the squares
        return 0.0, 0.0
    se = min(s_res, 1.0)
    f = mu / tp[b + 3] * (tp[b] * -math.expm1(-tp[b + 1] * se) - tp[b + 2] * se) * fz
    return f * (sx / s_res), f * (sy / s_res)  # sx / s_res == 1 exactly in pure braking


# --- Dugoff --------------------------------------------------------------------------------

@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def dugoff_force(tp: np.ndarray, s: float, t: float, fz: float, mu: float) -> tuple[float, float]:
    """Dugoff (|Fx|, |Fy|) in N; s braking slip in [0, 1], t = |tan alpha|.

    Evaluated per unit load (C_x/Fz, C_y/Fz), so that tiny loads lose no precision.
    """
    ux = tp[DUG_CX] * s
    uy = tp[DUG_CY] * t
    h = math.sqrt(ux * ux + uy * uy)
    if h == 0.0:  # zero slip, or slip below the underflow threshold of the squares
        return 0.0, 0.0
    lam = mu * (1.0 - s) / (2.0 * h)
    if lam >= 1.0:  # then 1 - s >= 2 h / mu > 0
        g = fz / (1.0 - s)
        return ux * g, uy * g
    adhesion = 0.5 * lam * mu * fz / h  # along (ux, uy); then the sliding part along (s, t), s or t > 1e-30 here
    sliding = (1.0 - lam) * mu * fz / math.sqrt(s * s + t * t)
    return adhesion * ux + sliding * s, adhesion * uy + sliding * t


# --- dispatch ------------------------------------------------------------------------------

@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def tire_force(
    model: int, tp: np.ndarray, kappa: float, tan_alpha: float, fz: float, mu: float, surface: int
) -> tuple[float, float]:
    """Steady-state tire force (Fx, Fy) in N, ISO wheel axes (Fx forward, Fy left).

    kappa: ISO longitudinal slip (R omega - v)/|v|; braking is -1 <= kappa < 0 (kappa = -1
    locked wheel); |kappa| > 1 is treated as 1. tan_alpha: tangent of the ISO slip angle
    alpha = -atan(v_wy/|v_wx|); positive alpha gives positive Fy. fz: wheel load in N
    (fz <= 0 gives (0, 0)). mu: peak friction coefficient of the road under this wheel
    (mu < MU_MIN = 1e-12 gives (0, 0)). surface: index into SURFACE_NAMES, used by Burckhardt only.
    model: STI, PAC2002, BURCKHARDT or DUGOFF; tp: that model's parameter array.
    """
    if not (fz > 0.0 and mu >= MU_MIN):
        return 0.0, 0.0
    s = min(abs(kappa), 1.0)
    t = min(abs(tan_alpha), TAN_ALPHA_MAX)
    if model == STI:
        fx, fy = sti_force(tp, s, t, fz, mu)
    elif model == PAC2002:
        fx, fy = pac2002_force(tp, s, t, fz, mu)
    elif model == BURCKHARDT:
        fx, fy = burckhardt_force(tp, s, t, fz, mu, surface)
    elif model == DUGOFF:
        fx, fy = dugoff_force(tp, s, t, fz, mu)
    else:
        return 0.0, 0.0
    return math.copysign(fx, kappa), math.copysign(fy, tan_alpha)


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def tire_stiffness(model: int, tp: np.ndarray, fz: float, mu: float, surface: int) -> tuple[float, float]:
    """Initial slopes at zero slip: (C_kappa = dFx/dkappa [N per unit slip], C_alpha = dFy/dalpha [N/rad]).

    Arguments as in ``tire_force``; fz <= 0 or mu < MU_MIN gives (0, 0). STI, PAC2002 and Dugoff
    slopes do not depend on mu; Burckhardt's scale with mu / mu_peak(surface).
    """
    if not (fz > 0.0 and mu >= MU_MIN):
        return 0.0, 0.0
    if model == STI:
        return tp[STI_CS_FZ] * fz, _sti_c_alpha(tp, fz)
    if model == PAC2002:
        return tp[PAC_KX] * fz, tp[PAC_KY] * fz
    if model == BURCKHARDT:
        b = _bur_row(tp, surface)
        c_kappa = mu / tp[b + 3] * (tp[b] * tp[b + 1] - tp[b + 2]) * fz
        return c_kappa, tp[BUR_KY] * c_kappa
    if model == DUGOFF:
        return tp[DUG_CX] * fz, tp[DUG_CY] * fz
    return 0.0, 0.0


# --- batched helpers (Python API) ----------------------------------------------------------

@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def forces_batch(
    model: int, tp: np.ndarray, kappa: np.ndarray, tan_alpha: np.ndarray, fz: np.ndarray,
    mu: np.ndarray, surface: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``tire_force`` over equal-length 1-D arrays."""
    n = kappa.shape[0]
    fx = np.empty(n)
    fy = np.empty(n)
    for i in range(n):
        fx[i], fy[i] = tire_force(model, tp, kappa[i], tan_alpha[i], fz[i], mu[i], surface[i])
    return fx, fy


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def stiffness_batch(
    model: int, tp: np.ndarray, fz: np.ndarray, mu: np.ndarray, surface: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``tire_stiffness`` over equal-length 1-D arrays."""
    n = fz.shape[0]
    ck = np.empty(n)
    ca = np.empty(n)
    for i in range(n):
        ck[i], ca[i] = tire_stiffness(model, tp, fz[i], mu[i], surface[i])
    return ck, ca


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _braking_mu(model: int, tp: np.ndarray, s: float, fz: float, mu: float, surface: int) -> float:
    """|Fx|/fz in pure braking at braking slip s."""
    return -tire_force(model, tp, -s, 0.0, fz, mu, surface)[0] / fz


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _peak_one(model: int, tp: np.ndarray, fz: float, mu: float, surface: int) -> tuple[float, float]:
    """(s_peak, mu_peak) of |Fx|/fz over braking slip s in [0, 1] at alpha = 0.

    Dense grid (step 1/_GRID), then golden-section search on the two cells around the best
    grid point (the curves are unimodal there) down to a bracket of _GOLDEN_TOL.
    """
    best_i = 0
    best = 0.0
    for i in range(1, _GRID + 1):
        v = _braking_mu(model, tp, i / _GRID, fz, mu, surface)
        if v >= best:  # ties go to the larger slip (a curve flat to rounding, e.g. ice)
            best_i, best = i, v
    lo = max(best_i - 1, 0) / _GRID
    hi = min(best_i + 1, _GRID) / _GRID
    r = 0.5 * (math.sqrt(5.0) - 1.0)
    a = hi - r * (hi - lo)
    b = lo + r * (hi - lo)
    fa = _braking_mu(model, tp, a, fz, mu, surface)
    fb = _braking_mu(model, tp, b, fz, mu, surface)
    while hi - lo > _GOLDEN_TOL:
        if fa >= fb:
            hi, b, fb = b, a, fa
            a = hi - r * (hi - lo)
            fa = _braking_mu(model, tp, a, fz, mu, surface)
        else:
            lo, a, fa = a, b, fb
            b = lo + r * (hi - lo)
            fb = _braking_mu(model, tp, b, fz, mu, surface)
    s_best, v_best = best_i / _GRID, best
    if fa > v_best:
        s_best, v_best = a, fa
    if fb > v_best:
        s_best, v_best = b, fb
    return s_best, v_best


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def peak_batch(
    model: int, tp: np.ndarray, fz: np.ndarray, mu: np.ndarray, surface: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``_peak_one`` over equal-length 1-D arrays (fz > 0)."""
    n = fz.shape[0]
    s_peak = np.empty(n)
    mu_peak = np.empty(n)
    for i in range(n):
        s_peak[i], mu_peak[i] = _peak_one(model, tp, fz[i], mu[i], surface[i])
    return s_peak, mu_peak
