"""Sensor screening, innovation gating and fault isolation of the default ``SquareRootEKF``.

Channels (:data:`CHANNELS`, the order of ``abs_env.sensors.CHANNELS``): the seven measurements
``y = [ax, ay, r, ω fl..rr]``, the steering angle δ and the four brake torques ``Tb``. Every step,
before the update, each sample is screened (:func:`screen`, :func:`gate`); a rejected sample never
reaches the update:

* **implausible**: not finite or outside its range (``EstimatorParams.accel_max`` and the others):
  rejected. A rejected input (δ, Tb) is replaced by its last accepted value (held).
* **spike**: a measurement whose residual against the prediction exceeds ``gate_sigma`` innovation
  stds (a per-channel χ² gate with one degree of freedom on the whitened residual
  ``ν / sqrt(C P⁻ Cᵀ + R)``, ``P⁻`` the predicted covariance), the gate widened by ``gate_sigma``
  for every rejection in a row before it (a spike is one sample; a residual that persists means
  the estimate is off, and a gate that stayed narrow would lock the filter out of the very
  measurements that correct it); an input that moves by more than
  ``brake_jump`` / ``steer_jump`` in one sample (its actuator is rate-limited far below that).
  R is the filter's own, about twice the sensor noise; the default gate, 10 σ, passes the abrupt
  end of the deceleration at standstill, which the model does not predict.
* **stale**: a measurement equal to the channel's previous two samples (a frozen sensor, or a
  dropout held over two samples): never used (it carries no new information). One repeat is not
  stale: a quantised noisy signal repeats its previous sample now and then (a wheel speed
  quantised to 0.01 rad/s with 0.1 rad/s noise, one sample in about 30), and a sample held over
  one dropout is one period old, so both are used as they are. A stale sample counts against the channel
  when it is off the prediction by more than ``stale_sigma`` stds, or, for a wheel speed, when it
  is faster than the estimated wheel-centre speed by more than ``stale_sigma`` stds (with brakes
  only no wheel outruns the car: a frozen wheel speed under braking).

**Fault state.** A channel whose last ``fault_samples`` samples all counted against it (10 = 0.1 s
at 100 Hz: a held value, a dropout run, or a gated run that long) is declared faulty: excluded from
the update, and a faulty or rejected wheel speed from the velocity link of its wheel (a frozen
wheel faster than the car must not anchor the speed). It is re-admitted after ``readmit_samples``
fresh consistent samples in a row. A rejected or faulty wheel speed is replaced, for the reported
slip and the link's slip estimate, by its prediction, or for a faulty wheel by the speed of the
other wheel on its axle shifted by their wheel-centre speed difference (same slip velocity), so
that a slip controller fed by the estimate keeps braking that wheel like its partner. That stand-in
also enters the update, with std ``wheel_proxy_std``, in place of the faulty measurement, so that
the wheel's force is estimated from its own measured torque and its partner's deceleration (the
wheel is estimated to roll like its partner; without it the force of a wheel that nothing measures
drifts, and a controller that feeds it forward locked that wheel).

A rejected measurement is removed from the update by an infinite noise std (its whitened row is
then exactly zero); the number of rows used is the NIS's expectation (``channels_used``).

Per vehicle the guard keeps one float64 row of :data:`WIDTH` entries (offsets below).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kinematics import heading_speed, heading_speed_gradient
from .params import IDX

CHANNELS = ("ax", "ay", "r", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer",
            "brake_fl", "brake_fr", "brake_rl", "brake_rr")  # fmt: skip
N_CHANNELS = len(CHANNELS)
N_Y, STEER, BRAKE = 7, 7, 8  # y is channels 0-6, then δ, then Tb fl..rr
#: Offsets in a vehicle's row: last plausible raw sample, samples in a row that counted against the
#: channel, consistent samples in a row while faulty, fault flag (1 faulty), cleaned value (what the
#: step used or reports), each measurement's repeats of its previous sample in a row, this step's
#: verdict of each measurement, its prediction, the rejected
#: samples since reset, the measurement rows of the last update, and a scratch (2 x 13 + 7 entries).
LAST, BAD, GOOD, FAULT, CLEAN = 0, 12, 24, 36, 48
REPEAT, VERDICT, PRED = 60, 67, 74
REJECTED, USED, SCRATCH = 81, 82, 83
WIDTH = SCRATCH + 26 + N_Y
FRESH, STALE, IMPLAUSIBLE, USE = 0.0, 1.0, 2.0, 3.0

_sax, _say, _sr = IDX["sigma_ax"], IDX["sigma_ay"], IDX["sigma_r"]
_Rw, _sw, _Lf, _Tf, _Tr = IDX["Rw"], IDX["sigma_omega"], IDX["Lf"], IDX["Tf"], IDX["Tr"]
_proxy, _slope, _margin = IDX["wheel_proxy_std"], IDX["wheel_proxy_slope"], IDX["wheel_proxy_margin"]
_gate, _stale, _nf, _nr = IDX["gate_sigma"], IDX["stale_sigma"], IDX["fault_samples"], IDX["readmit_samples"]
_amax, _rmax, _wmax = IDX["accel_max"], IDX["yaw_rate_max"], IDX["omega_max"]
_dmax, _tmax, _tjump, _djump = IDX["steer_max"], IDX["brake_max"], IDX["brake_jump"], IDX["steer_jump"]


def reset_rows(G: np.ndarray, idx: np.ndarray) -> None:
    """Restart the guard of vehicles ``idx``: no sample seen, nothing faulty, held inputs zero."""
    G[idx] = 0.0
    G[idx, LAST:LAST + N_CHANNELS] = np.nan


@njit(cache=True)
def copy_raw(g, Tb, y, steer):
    """The paper variant: the raw samples as the cleaned ones (no screening)."""
    for k in range(N_Y):
        g[CLEAN + k] = y[k]
    g[CLEAN + STEER] = steer
    for i in range(4):
        g[CLEAN + BRAKE + i] = Tb[i]


@njit(cache=True)
def _count_against(g, k, prm):
    """One more sample against channel ``k``; faulty once ``fault_samples`` in a row."""
    g[BAD + k] += 1.0
    g[GOOD + k] = 0.0
    if g[BAD + k] >= prm[_nf]:
        g[FAULT + k] = 1.0


@njit(cache=True)
def _consistent(g, k, prm):
    """A fresh sample within the gate: the run against ``k`` ends; a faulty channel moves towards re-admission."""
    g[BAD + k] = 0.0
    if g[FAULT + k] != 0.0:
        g[GOOD + k] += 1.0
        if g[GOOD + k] >= prm[_nr]:
            g[FAULT + k] = 0.0
            g[GOOD + k] = 0.0


@njit(cache=True)
def _input(g, k, v, lo, hi, jump, prm):
    """Screen input channel ``k`` (δ or a Tb): accept ``v`` into ``CLEAN`` or hold the last accepted value."""
    plausible = lo <= v <= hi  # False for NaN and ±inf
    prev = g[LAST + k]
    first = prev != prev  # nothing seen since reset
    if plausible:
        g[LAST + k] = v
    if g[FAULT + k] != 0.0:  # re-admitted after readmit_samples smooth samples in a row
        smooth = plausible and (first or abs(v - prev) <= jump)
        g[GOOD + k] = g[GOOD + k] + 1.0 if smooth else 0.0
        if g[GOOD + k] >= prm[_nr]:
            g[FAULT + k], g[GOOD + k], g[BAD + k] = 0.0, 0.0, 0.0
            g[CLEAN + k] = v
            return
        g[REJECTED] += 1.0
        return
    if plausible and (first or abs(v - g[CLEAN + k]) <= jump):
        g[CLEAN + k] = v
        g[BAD + k] = 0.0
        return
    g[REJECTED] += 1.0
    _count_against(g, k, prm)


@njit(cache=True)
def screen(g, Tb, y, steer, prm):
    """Plausibility and staleness of the measurements (verdicts for :func:`gate`; an implausible one
    keeps its last cleaned value, finite), and the inputs screened into ``CLEAN``."""
    for k in range(N_Y):
        v = y[k]
        lim = prm[_amax] if k < 2 else (prm[_rmax] if k == 2 else prm[_wmax])
        lo = -lim if k < 3 else -3.0 * prm[_sw]
        if lo <= v <= lim:
            g[REPEAT + k] = g[REPEAT + k] + 1.0 if v == g[LAST + k] else 0.0
            g[VERDICT + k] = STALE if g[REPEAT + k] >= 2.0 else FRESH
            g[CLEAN + k] = v
            g[LAST + k] = v
        else:
            g[VERDICT + k] = IMPLAUSIBLE
    _input(g, STEER, steer, -prm[_dmax], prm[_dmax], prm[_djump], prm)
    for i in range(4):
        _input(g, BRAKE + i, Tb[i], -prm[_tjump], prm[_tmax], prm[_tjump], prm)


@njit(cache=True)
def _prediction(k, x, S, A, b, bw, C, dv, h, t):
    """Predicted value and std of measurement ``k``: ``C_k (A x + b)`` and
    ``sqrt(|C_k A S|² + |C_k Bw|² + dv_k²)``; ``h``, ``t`` (13) scratch. Only the nonzeros of
    ``C_k`` and ``C_k A`` are visited (two to seven of thirteen)."""
    n = x.shape[0]
    for j in range(n):
        h[j] = 0.0
        t[j] = 0.0
    pred = 0.0
    var = dv[k] * dv[k]
    for i in range(n):
        c = C[k, i]
        if c != 0.0:
            pred += c * b[i]
            var += (c * bw[i]) ** 2
            for j in range(n):
                h[j] += c * A[i, j]
    for i in range(n):  # t = h S, S upper triangular: row i of S from column i on
        hi = h[i]
        if hi != 0.0:
            pred += hi * x[i]
            for j in range(i, n):
                t[j] += hi * S[i, j]
    for j in range(n):
        var += t[j] * t[j]
    return pred, np.sqrt(var)


@njit(cache=True)
def _outruns_car(k, v, x, S, c, s, prm):
    """Whether wheel speed ``v`` of channel ``k`` (3-6) is faster than the estimated wheel-centre
    speed by more than ``stale_sigma`` stds (wheel-speed noise and the speed estimate's std)."""
    i = k - 3
    Lf, Tf, Tr, Rw = prm[_Lf], prm[_Tf], prm[_Tr], prm[_Rw]
    vc = heading_speed(x[0], x[1], x[2], c, s, i, Lf, Tf, Tr)
    g0, g1, g2 = heading_speed_gradient(c, s, Lf * s, i, Tf, Tr)
    var = (Rw * prm[_sw]) ** 2
    for j in range(x.shape[0]):
        t = g0 * S[0, j] + g1 * S[1, j] + g2 * S[2, j]
        var += t * t
    return Rw * v - vc > prm[_stale] * np.sqrt(var)


@njit(cache=True)
def restore_noise(dv, prm):
    """The measurement stds of ``dv`` (constant entries of the model, which :func:`decide` may have set to inf)."""
    dv[0], dv[1], dv[2] = prm[_sax], prm[_say], prm[_sr]
    for k in range(3, N_Y):
        dv[k] = prm[_sw]


@njit(cache=True)
def predictions(x, S, A, b, bw, C, dv, pred, std, h, t):
    """:func:`_prediction` of the seven measurements into ``pred``, ``std`` (7)."""
    for k in range(N_Y):
        pred[k], std[k] = _prediction(k, x, S, A, b, bw, C, dv, h, t)


_LANE = {"cache": True, "fastmath": {"reassoc", "contract"}, "error_model": "numpy"}


@njit(**_LANE)
def predictions_lanes(w, x, S, A, b, bw, C, dv, pred, std, H, T):
    """:func:`predictions` for lanes ``[0, w)`` of a lane block (:mod:`estimators.lanes` layout,
    lanes last; ``pred``, ``std`` (7, L), ``H``, ``T`` (13, L) scratch), the lanes innermost; a
    zero is skipped where it is zero in every lane."""
    n = x.shape[0]
    for k in range(N_Y):
        for j in range(n):
            for l in range(w):
                H[j, l] = 0.0
                T[j, l] = 0.0
        for l in range(w):
            pred[k, l] = 0.0
            std[k, l] = dv[k, l] * dv[k, l]
        for i in range(n):
            nonzero = 0
            for l in range(w):
                nonzero += C[k, i, l] != 0.0
            if nonzero:
                for l in range(w):
                    pred[k, l] += C[k, i, l] * b[i, l]
                    std[k, l] += (C[k, i, l] * bw[i, l]) ** 2
                for j in range(n):
                    for l in range(w):
                        H[j, l] += C[k, i, l] * A[i, j, l]
        for i in range(n):
            nonzero = 0
            for l in range(w):
                nonzero += H[i, l] != 0.0
            if nonzero:
                for l in range(w):
                    pred[k, l] += H[i, l] * x[i, l]
                for j in range(i, n):
                    for l in range(w):
                        T[j, l] += H[i, l] * S[i, j, l]
        for j in range(n):
            for l in range(w):
                std[k, l] += T[j, l] * T[j, l]
        for l in range(w):
            std[k, l] = np.sqrt(std[k, l])


@njit(cache=True)
def gate(g, x, S, A, b, bw, C, dv, y, prm):
    """:func:`restore_noise`, :func:`predictions` and :func:`decide` for one vehicle (scratch in ``g``)."""
    restore_noise(dv, prm)
    n = x.shape[0]
    h, t = g[SCRATCH:SCRATCH + n], g[SCRATCH + n:SCRATCH + 2 * n]
    std = g[SCRATCH + 2 * n:SCRATCH + 2 * n + N_Y]
    predictions(x, S, A, b, bw, C, dv, g[PRED:PRED + N_Y], std, h, t)
    decide(g, x, S, std, C, dv, y, prm)


@njit(cache=True)
def decide(g, x, S, std, C, dv, y, prm):
    """Gate the screened measurements against their predictions (``g[PRED:]``, ``std`` (7)) of the
    model built from the cleaned samples, update the fault states, and remove every unused
    measurement (and the velocity link of an unused wheel speed, rows ``7 + i``) from the update
    (``dv = inf``).

    ``x``, ``S`` are the estimate before the step. Afterwards ``CLEAN`` holds, for an unused wheel
    speed, its replacement (module docstring); ``USED`` the rows left, ``REJECTED`` is counted on.
    """
    c, s = np.cos(g[CLEAN + STEER]), np.sin(g[CLEAN + STEER])
    for k in range(N_Y):
        verdict = g[VERDICT + k]
        pred = g[PRED + k]
        if verdict == IMPLAUSIBLE:
            _count_against(g, k, prm)
        else:
            z = abs(y[k] - pred) / std[k]
            if verdict == STALE:
                if z > prm[_stale] or (k >= 3 and _outruns_car(k, y[k], x, S, c, s, prm)):
                    _count_against(g, k, prm)
            elif z > prm[_gate] * (1.0 + g[BAD + k]):  # wider after each rejection in a row
                _count_against(g, k, prm)
            else:
                _consistent(g, k, prm)
                verdict = USE
        if verdict == USE and g[FAULT + k] == 0.0:
            g[VERDICT + k] = USE
        else:
            g[VERDICT + k] = verdict if verdict != USE else FRESH
            g[REJECTED] += 1.0
            dv[k] = np.inf
            if k >= 3 and dv.shape[0] > N_Y:
                dv[4 + k] = np.inf  # the wheel's velocity link (row 7 + wheel)
    _replace_wheels(g, x, c, s, prm, y, dv)
    used = 0
    for k in range(dv.shape[0]):
        if dv[k] != np.inf:
            used += 1
    g[USED] = used


@njit(cache=True)
def _replace_wheels(g, x, c, s, prm, y, dv):
    """An unused wheel speed's replacement in ``CLEAN``: its prediction (at least 0); for a faulty
    wheel, or one rejected three times in a row, whose axle partner was used, the partner's speed
    shifted by their wheel-centre speed difference and lowered by ``wheel_proxy_slope`` times the
    wheel's brake torque in excess of the partner's plus ``wheel_proxy_margin`` (a wheel braked
    harder on the same road turns slower: this keeps a slip controller's loop on that wheel closed,
    settling its torque ``wheel_proxy_margin`` below the partner's, on the stable side of the
    friction peak, where a wheel needs no speed feedback), which then also enters the update in its place
    as a measurement of std ``wheel_proxy_std`` (the wheel's own link stays out)."""
    Lf, Tf, Tr, Rw = prm[_Lf], prm[_Tf], prm[_Tr], prm[_Rw]
    for i in range(4):
        k = 3 + i
        if g[VERDICT + k] == USE:
            continue
        j = i ^ 1  # fl <-> fr, rl <-> rr
        if (g[FAULT + k] != 0.0 or g[BAD + k] >= 3.0) and g[VERDICT + 3 + j] == USE:
            vi = heading_speed(x[0], x[1], x[2], c, s, i, Lf, Tf, Tr)
            vj = heading_speed(x[0], x[1], x[2], c, s, j, Lf, Tf, Tr)
            excess = g[CLEAN + BRAKE + i] - g[CLEAN + BRAKE + j] + prm[_margin]  # N m: it turns slower
            sub = max(g[CLEAN + 3 + j] + (vi - vj) / Rw - prm[_slope] * excess, 0.0)
            g[CLEAN + k] = sub
            y[k] = sub
            dv[k] = prm[_proxy]
        else:
            g[CLEAN + k] = max(g[PRED + k], 0.0)
