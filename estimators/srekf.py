"""The paper's square-root EKF for velocity and tire-road friction forces, batched over vehicles."""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from . import guard, lanes, outputs
from .guard import copy_raw, decide, gate, predictions_lanes, restore_noise, screen
from .linalg import carve, chunks_for, step_one, view, workspace_size
from .base import INPUT_NAMES, BatchEstimator, shape_error
from .model import N_MEAS, N_STATE, build_constant_entries, build_step_entries, constrain
from .params import IDX, EstimatorParams
from .kinematics import heading_speed, heading_speed_gradient, slip_ratio

_Lf, _Lr, _Tf, _Tr, _Rw = IDX["Lf"], IDX["Lr"], IDX["Tf"], IDX["Tr"], IDX["Rw"]
_vmin, _sw = IDX["slip_v_min"], IDX["sigma_omega"]


@njit(cache=True)
def _finite(a):
    """Whether every entry of the C-contiguous ``a`` is finite (a loop over a flat view: no temporary array)."""
    for v in a.reshape(a.size):
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True)
def _check_inputs(Tb, Y, steer, N, p):
    """0 when the inputs have the shapes of :data:`estimators.base.INPUT_SHAPES` for ``N`` vehicles
    and, for the paper variant (``p`` = 7 measurements), are finite; else the input's index in
    :data:`estimators.base.INPUT_NAMES` plus 1 for a wrong shape (checked first, for all three),
    plus 4 for a value that is not finite. The observable variant screens non-finite samples
    per channel instead (:mod:`estimators.guard`)."""
    if Tb.shape[0] != N or Tb.shape[1] != 4:
        return 1
    if Y.shape[0] != N or Y.shape[1] != N_MEAS:
        return 2
    if steer.shape[0] != N:
        return 3
    if p != N_MEAS:
        return 0
    if not _finite(Tb):
        return 4
    if not _finite(Y):
        return 5
    if not _finite(steer):
        return 6
    return 0


#: Rows of the float64 scratch of :func:`_report` (rows x lanes): cos δ, sin δ, a wheel-centre
#: speed's gradient over vx, vy, r (three rows), the wheel's slip derivatives over it and over
#: ``R ω``, and a variance.
REPORT_ROWS = 8


@njit(cache=True)
def _row_variance(S, i, w, out):
    """``out[l] = |S[i, :, l]|²`` for the lanes ``l < w`` of ``S`` (13, 13, L): the variance of state
    ``i`` when ``P = S Sᵀ``. The whole row, zeros left of the diagonal included; the lanes innermost."""
    for j in range(N_STATE):
        for l in range(w):
            t = S[i, j, l] * S[i, j, l]
            out[l] = t if j == 0 else out[l] + t


@njit(cache=True)
def _speed_variance(S, g, w, out):
    """``out[l] = |g[:, l] S[:3, :, l]|²``: the variance of ``g · (vx, vy, r)`` with the gradient
    rows ``g`` (3, L); whole rows (``S[1, 0]``, ``S[2, :2]`` are zero)."""
    for j in range(N_STATE):
        for l in range(w):
            t = g[0, l] * S[0, j, l] + g[1, l] * S[1, j, l] + g[2, l] * S[2, j, l]
            out[l] = t * t if j == 0 else out[l] + t * t


@njit(cache=True)
def _report(v0, w, x, S, Y, steer, prm, innovation, nis, res, scratch):
    """Write the results of vehicles ``v0`` to ``v0 + w - 1`` after their update into ``res``, the
    arrays of :func:`estimators.outputs.empty`. Vehicle ``v0 + l`` is lane ``l`` of ``x`` (13, L),
    ``S`` (13, 13, L; upper triangular, zeros below), ``innovation`` (p, L) and ``nis`` (L,) (one
    vehicle: L = 1); ``scratch`` is a C-contiguous float64 array (:data:`REPORT_ROWS`, L). Every
    loop runs over the lanes innermost, which the compiler vectorises where the arrays it writes
    are contiguous: the sums go into ``scratch``, whose rows are.

    ``S`` gives the standard deviations; a slip's combines that of its wheel-centre speed (a
    gradient over vx, vy, r) and the wheel-speed noise.
    """
    scalars, vectors, inn = res
    ym, st, ib = Y[v0:v0 + w], steer[v0:v0 + w], inn[v0:v0 + w]
    Lf, Tf, Tr, Rw, vmin = prm[_Lf], prm[_Tf], prm[_Tr], prm[_Rw], prm[_vmin]
    c, s, g, dvc, drw, var = scratch[0], scratch[1], scratch[2:5], scratch[5], scratch[6], scratch[7]
    for k, i in ((0, 0), (1, 1), (2, 2), (3, 11), (4, 12)):  # vx, vy, r, Fyf, Fyr: state i into row k
        value, std = scalars[k, v0:v0 + w], scalars[k + outputs.STD_S, v0:v0 + w]
        _row_variance(S, i, w, var)
        for l in range(w):
            value[l] = x[i, l]
            std[l] = np.sqrt(var[l])
    for wheel in range(4):  # omega (states 3-6), Fx (7-10)
        for k, i in ((outputs.OMEGA, 3 + wheel), (outputs.FX, 7 + wheel)):
            value, std = vectors[k, v0:v0 + w, wheel], vectors[k + outputs.STD_V, v0:v0 + w, wheel]
            _row_variance(S, i, w, var)
            for l in range(w):
                value[l] = x[i, l]
                std[l] = np.sqrt(var[l])
    for l in range(w):  # calls of the math library: a loop of their own (not vectorised)
        c[l] = np.cos(st[l])
        s[l] = np.sin(st[l])
    for i in range(4):
        lam, std = vectors[outputs.SLIP, v0:v0 + w, i], vectors[outputs.SLIP + outputs.STD_V, v0:v0 + w, i]
        for l in range(w):
            kf = Lf * s[l] if i < 2 else 0.0  # a rear wheel's gradient does not use it
            g[0, l], g[1, l], g[2, l] = heading_speed_gradient(c[l], s[l], kf, i, Tf, Tr)
        for l in range(w):
            vc = heading_speed(x[0, l], x[1, l], x[2, l], c[l], s[l], i, Lf, Tf, Tr)
            lam[l], dvc[l], drw[l] = slip_ratio(vc, Rw * ym[l, 3 + i], vmin)
        _speed_variance(S, g, w, var)
        for l in range(w):
            std[l] = np.sqrt(dvc[l] * dvc[l] * var[l] + (drw[l] * Rw * prm[_sw]) ** 2)
    nis_row = scalars[outputs.NIS, v0:v0 + w]
    for l in range(w):
        nis_row[l] = nis[l]
    for i in range(innovation.shape[0]):
        for l in range(w):
            ib[l, i] = innovation[i, l]


@njit(cache=True)
def scratch_size(p):
    """Length of the scratch of :func:`_run_range` for ``p`` measurements."""
    return workspace_size(N_STATE, p, N_STATE) + 2 * N_STATE * N_STATE + N_STATE + p * N_STATE + p * p + p


@njit(cache=True, inline="always")
def _model_views(buf, p):
    """The one-vehicle model matrices in ``buf`` after the step's workspace:
    ``(A, b, Bw, bw, C, Dv, dv, y)``, ``bw`` and ``dv`` strided views of the diagonals."""
    n = N_STATE
    o = workspace_size(n, p, n)
    A, Bw = view(buf, o, (n, n)), view(buf, o + n * n, (n, n))
    bw = buf[o + n * n:o + 2 * n * n:n + 1]
    o += 2 * n * n
    b = buf[o:o + n]
    C = view(buf, o + n, (p, n))
    o += n + p * n
    Dv, dv = view(buf, o, (p, p)), buf[o:o + p * p:p + 1]
    y = buf[o + p * p:o + p * p + p]
    return A, b, Bw, bw, C, Dv, dv, y


@njit(cache=True)
def _model_of(x, S, g, Tb, y, steer, prm, p, A, b, bw, C, dv, ym, gated):
    """The step's model of one vehicle from its screened samples: the paper variant takes the raw
    samples; the observable one screens them and, with ``gated``, gates them (:mod:`estimators.guard`)
    and drops the unused rows (``dv = inf``; a lane block gates its vehicles together, after the
    build). ``x``, ``S``: the estimate before the step; ``ym``: the model's y."""
    if p == N_MEAS:
        copy_raw(g, Tb, y, steer)
    else:
        screen(g, Tb, y, steer, prm)
    clean = guard.CLEAN
    build_step_entries(x, g[clean + guard.BRAKE:clean + guard.BRAKE + 4], g[clean:clean + N_MEAS],
                       g[clean + guard.STEER], prm, p, A, b, C, dv, ym)  # fmt: skip
    if p == N_MEAS:
        return
    if gated:
        gate(g, x, S, A, b, bw, C, dv, ym, prm)
    else:
        restore_noise(dv, prm)


@njit(cache=True)
def _run_range(lo, hi, X, S, G, Tb, Y, steer, prm, p, res, buf, rbuf):
    """Step vehicles ``lo:hi`` one at a time; results into ``res`` (:func:`_report`, its scratch
    and the step's NIS in ``rbuf``). ``G`` (N, :data:`estimators.guard.WIDTH`): the guard's rows
    (:func:`_model_of`).

    The model matrices live in ``buf`` (:func:`_model_views`; their constant entries and zeros
    as :func:`scratch_arrays` sets them up), and :func:`estimators.model.build_step_entries`
    rewrites the others every step; ``Bw`` and ``Dv`` are diagonal and written through strided views.
    """
    ws = carve(buf, N_STATE, p, N_STATE)
    A, b, Bw, bw, C, Dv, dv, y = _model_views(buf, p)
    rbuf1 = view(rbuf, 0, (REPORT_ROWS + 1, 1))  # the report's scratch, then the NIS
    Yc, dc = G[:, guard.CLEAN:guard.CLEAN + N_MEAS], G[:, guard.CLEAN + guard.STEER]
    for v in range(lo, hi):
        _model_of(X[v], S[v], G[v], Tb[v], Y[v], steer[v], prm, p, A, b, bw, C, dv, y, True)
        rbuf1[REPORT_ROWS, 0] = step_one(0, N_STATE, X[v], S[v], A, b, Bw, C, Dv, y, X[v], S[v], ws)
        constrain(X[v], p)
        x, Sv, innovation = X[v][:, None], S[v][:, :, None], ws[6][:, None]  # one lane
        _report(v, 1, x, Sv, Yc, dc, prm, innovation, rbuf1[REPORT_ROWS], res, rbuf1)


@njit(cache=True)
def _run_lanes(lo, hi, X, S, G, Tb, Y, steer, prm, p, res, buf, ibuf, rbuf):
    """:func:`_run_range` in blocks of :data:`estimators.lanes.LANES` vehicles (:func:`estimators.lanes.step_block`),
    ``lo`` a multiple of it; the state in lane blocks: vehicle ``v`` is lane ``v % LANES`` of block
    ``v // LANES`` of ``X`` (blocks, 13, LANES) and ``S`` (blocks, 13, 13, LANES)."""
    n = N_STATE
    mats, scratch = lanes.carve(buf, n, p)
    A, b, bw, C, dv, y = mats
    innovation, nis = scratch[3], scratch[5]
    rbuf_l = view(rbuf, 0, (REPORT_ROWS, lanes.LANES))
    o = REPORT_ROWS * lanes.LANES  # then the gate's scratch (estimators.guard.predictions_lanes)
    pred, std = view(rbuf, o, (N_MEAS, lanes.LANES)), view(rbuf, o + N_MEAS * lanes.LANES, (N_MEAS, lanes.LANES))
    o += 2 * N_MEAS * lanes.LANES
    H, T = view(rbuf, o, (N_STATE, lanes.LANES)), view(rbuf, o + N_STATE * lanes.LANES, (N_STATE, lanes.LANES))
    Yc, dc = G[:, guard.CLEAN:guard.CLEAN + N_MEAS], G[:, guard.CLEAN + guard.STEER]
    for v0 in range(lo, hi, lanes.LANES):
        w = min(lanes.LANES, hi - v0)
        x, Sl = X[v0 // lanes.LANES], S[v0 // lanes.LANES]
        for l in range(w):  # the model's constant entries and zeros stay (see _run_range)
            v = v0 + l
            _model_of(x[:, l], Sl[:, :, l], G[v], Tb[v], Y[v], steer[v], prm, p, A[:, :, l], b[:, l], bw[:, l],
                      C[:, :, l], dv[:, l], y[:, l], False)  # fmt: skip
        if p != N_MEAS:  # the gate's predictions, vectorised over the lanes, then each vehicle's verdicts
            predictions_lanes(w, x, Sl, A, b, bw, C, dv, pred, std, H, T)
            for l in range(w):
                g = G[v0 + l]
                for k in range(N_MEAS):
                    g[guard.PRED + k] = pred[k, l]
                decide(g, x[:, l], Sl[:, :, l], std[:, l], C[:, :, l], dv[:, l], y[:, l], prm)
        lanes.step_block(w, (x, Sl) + mats, scratch, ibuf)
        for l in range(w):
            constrain(x[:, l], p)
        _report(v0, w, x, Sl, Yc, dc, prm, innovation, nis, res, rbuf_l)


@njit(cache=True, parallel=True)
def _run_parallel(N, X, S, G, Tb, Y, steer, prm, p, res, buf, ibuf, rbuf):
    """:func:`_run_lanes` of ``N`` vehicles over ``buf.shape[0]`` threads' chunks of whole lane blocks."""
    chunks = buf.shape[0]
    blocks = X.shape[0]
    for c in prange(chunks):
        lo = min(N, c * blocks // chunks * lanes.LANES)
        hi = min(N, (c + 1) * blocks // chunks * lanes.LANES)
        _run_lanes(lo, hi, X, S, G, Tb, Y, steer, prm, p, res, buf[c], ibuf[c], rbuf[c])


#: Batches of at least this many vehicles are stepped in lane blocks, smaller ones one vehicle at a time.
LANES_MIN_BATCH = 8


@njit(cache=True)
def _set_up_models(buf, prm, p, in_lanes):
    """Write the model's constant entries (:func:`estimators.model.build_constant_entries`) into
    every chunk of the zeroed scratch ``buf``: into every lane of a lane block's model
    (``in_lanes``), else into the one-vehicle model (:func:`_model_views`)."""
    for c in range(buf.shape[0]):
        if in_lanes:
            A, b, bw, C, dv, y = lanes.carve(buf[c], N_STATE, p)[0]
            for l in range(lanes.LANES):
                build_constant_entries(prm, p, A[:, :, l], bw[:, l], C[:, :, l], dv[:, l])
        else:
            A, b, Bw, bw, C, Dv, dv, y = _model_views(buf[c], p)
            build_constant_entries(prm, p, A, bw, C, dv)


def scratch_arrays(N: int, p: int, dtype, prm: np.ndarray) -> tuple:
    """The scratch arrays that :func:`step_kernel`'s kernel for a batch of ``N`` takes last:
    ``(buf, rbuf)`` (one vehicle at a time) or ``(buf, ibuf, rbuf)`` (lane blocks), one row per
    thread chunk, ``rbuf`` the float64 scratch of :func:`_report` (for one vehicle with a slot for
    the NIS). Zeroed, then the model's constant entries for the packed parameters ``prm`` written:
    the kernels rely on both, on the zeros of the model that no step writes and on those that the
    lane blocks' first QR leaves at every step (:func:`estimators.lanes.structured`)."""
    if N < LANES_MIN_BATCH:
        arrays = (np.zeros((1, scratch_size(p)), dtype), np.zeros((1, REPORT_ROWS + 1)))
    else:
        chunks = lane_chunks(N)
        arrays = (np.zeros((chunks, lanes.workspace_size(N_STATE, p)), dtype),
                  np.zeros((chunks, 2 * N_STATE), lanes.INDEX_DTYPE),
                  np.zeros((chunks, (REPORT_ROWS + 2 * N_MEAS + 2 * N_STATE) * lanes.LANES)))  # fmt: skip
    _set_up_models(arrays[0], prm, p, N >= LANES_MIN_BATCH)
    return arrays


#: The step kernels' code for result arrays whose shapes are not those of the estimator's results.
BAD_RESULTS = 7


@njit(cache=True)
def _results_fit(scalars, vectors, inn, N):
    """Whether the result arrays have the shapes of :func:`estimators.outputs.shapes` for ``N``
    vehicles and ``inn.shape[1]`` measurements (the callers check that number against their
    scratch, whose length grows with it)."""
    return (scalars.shape[0] == outputs.N_SCALARS and scalars.shape[1] == N and vectors.shape[0] == outputs.N_VECTORS
            and vectors.shape[1] == N and vectors.shape[2] == 4 and inn.shape[0] == N)  # fmt: skip


@njit(cache=True)
def _step_one_by_one(Tb, Y, steer, scalars, vectors, inn, X, S, G, prm, buf, rbuf):
    """Check the result arrays (:data:`BAD_RESULTS`) and the inputs (:func:`_check_inputs`'s
    code), nothing updated unless both pass (0), then step every vehicle one at a time (batches
    below :data:`LANES_MIN_BATCH`); results into the arrays of :func:`estimators.outputs.empty`,
    ``inn.shape[1]`` being the number of measurements."""
    if not (_results_fit(scalars, vectors, inn, X.shape[0]) and buf.shape[1] == scratch_size(inn.shape[1])):
        return BAD_RESULTS
    bad = _check_inputs(Tb, Y, steer, X.shape[0], inn.shape[1])
    if bad == 0:
        _run_range(0, X.shape[0], X, S, G, Tb, Y, steer, prm, inn.shape[1], (scalars, vectors, inn), buf[0], rbuf[0])
    return bad


@njit(cache=True)
def _lanes_check(Tb, Y, steer, scalars, vectors, inn, X, buf):
    """The checks of :func:`_step_one_by_one` for a batch in lane blocks (the number of vehicles
    that of the results): :data:`BAD_RESULTS`, :func:`_check_inputs`'s code, or 0."""
    N, p = inn.shape[0], inn.shape[1]
    fit = _results_fit(scalars, vectors, inn, N) and X.shape[0] == lanes.block_count(N)
    if not (fit and buf.shape[1] == lanes.workspace_size(N_STATE, p)):
        return BAD_RESULTS
    return _check_inputs(Tb, Y, steer, N, p)


@njit(cache=True)
def _step_in_lanes(Tb, Y, steer, scalars, vectors, inn, X, S, G, prm, buf, ibuf, rbuf):
    """:func:`_step_one_by_one` in lane blocks on this thread (:func:`_lanes_check`, :func:`_run_lanes`)."""
    bad = _lanes_check(Tb, Y, steer, scalars, vectors, inn, X, buf)
    if bad == 0:
        _run_lanes(0, inn.shape[0], X, S, G, Tb, Y, steer, prm, inn.shape[1], (scalars, vectors, inn), buf[0],
                   ibuf[0], rbuf[0])
    return bad


@njit(cache=True)
def _step_in_lanes_threaded(Tb, Y, steer, scalars, vectors, inn, X, S, G, prm, buf, ibuf, rbuf):
    """:func:`_step_in_lanes` over ``buf.shape[0]`` threads' chunks (:func:`_run_parallel`)."""
    bad = _lanes_check(Tb, Y, steer, scalars, vectors, inn, X, buf)
    if bad == 0:
        _run_parallel(inn.shape[0], X, S, G, Tb, Y, steer, prm, inn.shape[1], (scalars, vectors, inn), buf, ibuf,
                      rbuf)
    return bad


def lane_chunks(N: int) -> int:
    """Thread chunks of a batch of ``N`` in lane blocks: whole blocks, 1 (this thread) for a
    single block or a batch below ``estimators.linalg.PARALLEL_MIN_BATCH``."""
    blocks = lanes.block_count(N)
    return 1 if blocks == 1 else min(chunks_for(N), blocks)


def step_kernel(N: int):
    """The compiled step for a batch of ``N`` (separate entry points, so that a small batch never
    compiles the lane kernels, and one that runs on this thread never compiles, or starts the
    threading layer of, the parallel kernel)."""
    if N < LANES_MIN_BATCH:
        return _step_one_by_one
    return _step_in_lanes if lane_chunks(N) == 1 else _step_in_lanes_threaded


def compile_closed(kernel, args: tuple) -> None:
    """Compile ``kernel`` for the types of ``args`` (or load it from the cache), then close it to
    compilation at call time: a call with arguments of other types then raises ``TypeError``
    instead of compiling a new version (:meth:`SquareRootEKF.step` converts the inputs then)."""
    kernel.disable_compile(False)
    try:
        kernel.compile(tuple(numba.typeof(a) for a in args))
    finally:
        kernel.disable_compile(True)


def _check_noise_floors(params: EstimatorParams, dt: float, dtype: np.dtype) -> None:
    """Reject a noise level so small that the noise std it gives (a diagonal entry of ``Bw`` or
    ``Dv``) has a square below the smallest normal number of ``dtype``: the factors' diagonals
    could then be zero, and the kernels divide by them."""
    floor = float(np.sqrt(np.finfo(dtype).tiny))
    root_dt = float(np.sqrt(dt))
    scales = {"accel_noise": root_dt, "yaw_accel_noise": root_dt, "wheel_accel_noise": root_dt, "sigma_ax": 1.0,
              "sigma_ay": 1.0, "sigma_r": 1.0, "sigma_omega": 1.0, "link_speed_std": 1.0,
              "link_lat_std": 2.0 * float(min(params.wheel_loads))}  # fmt: skip
    for name, scale in scales.items():
        value = getattr(params, name)
        if value * scale < floor:
            raise ValueError(f"EstimatorParams.{name} must be at least {floor / scale:.3g} for a {dtype.name} "
                             f"SquareRootEKF with dt = {dt} (its noise std squared underflows), got {value!r}")


class SquareRootEKF(BatchEstimator):
    """Square-root EKF of PAPER.md §3–7 (structured form), batched over ``num_vehicles``.

    Args:
        params, variant, dt, num_vehicles: see :class:`estimators.base.BatchEstimator`;
            ``variant="observable"`` (default) adds the velocity link of
            :mod:`estimators.model` so that all 13 states are observable, ``"paper"`` uses
            exactly the paper's measurements (vx, vy are then dead-reckoned).
        dtype: ``np.float64`` or ``np.float32``: the filter's arithmetic and stored factor
            (outputs are float64).

    Raises:
        ValueError: a bad argument, or a noise level of ``params`` whose noise std squared
            underflows in ``dtype`` (below about 1e-19 in float32, 1e-154 in float64).

    Call :meth:`reset` to set the initial state, then :meth:`step` once per period. Batches of
    at least :data:`LANES_MIN_BATCH` vehicles are stepped in blocks of
    :data:`estimators.lanes.LANES` (vectorised across vehicles), and batches of more than one
    block are split over threads (:func:`lane_chunks`); smaller ones never start numba's threading layer.
    """

    def __init__(self, params: EstimatorParams | None = None, variant: str = "observable", dt: float = 0.01,
                 num_vehicles: int = 1, dtype=np.float64):  # fmt: skip
        super().__init__(params, variant, dt, num_vehicles)
        try:
            self.dtype = np.dtype(dtype)
        except TypeError:
            raise ValueError(f"dtype must be float32 or float64, got {dtype!r}") from None
        if self.dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {dtype!r}")
        _check_noise_floors(self.params, self.dt, self.dtype)
        self._step = step_kernel(self.num_vehicles)
        self._out, self._out_arrays = None, ()  # the last out given to step, and the arrays behind it
        self.reset()
        # the kernel's trailing arguments: state, factor, parameters, scratch (the arrays are updated in place)
        scratch = scratch_arrays(self.num_vehicles, self.n_meas, self.dtype, self._prm)
        self._state = (self._X, self._S, self._G, self._prm) + scratch
        inputs = tuple(np.zeros(shape) for shape in self._input_shapes)  # the form the kernel takes
        compile_closed(self._step, inputs + outputs.empty(self.num_vehicles, self.n_meas) + self._state)

    def _set_prior(self, X: np.ndarray, std: np.ndarray, idx: np.ndarray) -> None:
        N, L = self.num_vehicles, lanes.LANES
        if not hasattr(self, "_X"):  # a batch stepped in lane blocks keeps its state in them (_run_lanes)
            vehicles, lane_axis = ((N,), ()) if N < LANES_MIN_BATCH else ((lanes.block_count(N),), (L,))
            self._X = np.zeros(vehicles + (N_STATE,) + lane_axis, dtype=self.dtype)
            self._S = np.zeros(vehicles + (N_STATE, N_STATE) + lane_axis, dtype=self.dtype)
            self._G = np.zeros((N, guard.WIDTH))  # the guard's rows, vehicle order (estimators.guard)
        guard.reset_rows(self._G, idx)
        diag = np.arange(N_STATE)
        if self._X.ndim == 2:
            self._X[idx] = X
            self._S[idx] = 0.0
            self._S[idx[:, None], diag, diag] = std
        else:
            block, lane = np.divmod(idx, L)
            self._X[block, :, lane] = X
            self._S[block, :, :, lane] = 0.0
            self._S[block[:, None], diag, diag, lane[:, None]] = std

    @property
    def x(self) -> np.ndarray:
        """(N, 13) current estimate (copy), state order of :data:`estimators.model.STATE_NAMES`."""
        if self._X.ndim == 2:
            return self._X.copy()
        return np.moveaxis(self._X, 2, 1).reshape(-1, N_STATE)[: self.num_vehicles]

    @property
    def S(self) -> np.ndarray:
        """(N, 13, 13) upper-triangular covariance square roots (copy), ``P = S Sᵀ``."""
        if self._S.ndim == 3:
            return self._S.copy()
        return np.moveaxis(self._S, 3, 1).reshape(-1, N_STATE, N_STATE)[: self.num_vehicles]

    @property
    def sensor_ok(self) -> np.ndarray:
        """(N, 12) bool (copy): channels not declared faulty, in the order of
        :data:`estimators.guard.CHANNELS` (ax, ay, r, ω fl..rr, δ, Tb fl..rr); all True for the paper variant."""
        return self._G[:, guard.FAULT:guard.FAULT + guard.N_CHANNELS] == 0.0

    @property
    def rejected(self) -> np.ndarray:
        """(N,) int64 (copy): samples rejected since the vehicle's reset (:mod:`estimators.guard`)."""
        return self._G[:, guard.REJECTED].astype(np.int64)

    def screened(self, used: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The last step's screened samples (:mod:`estimators.guard`): brake torques (N, 4) [N m] and
        ``y`` (N, 7) as views of the guard's rows (valid until the next step; a rejected wheel speed
        replaced by its stand-in), and (N, 7) bool: the sample entered the update and its channel is
        not faulty, written into ``used`` when given (no new array).

        Raises:
            ValueError: the paper variant (it screens nothing).
        """
        if self.n_meas == N_MEAS:
            raise ValueError("screened: the paper variant does not screen its samples (variant='observable' does)")
        G = self._G
        if used is None:
            used = np.empty((self.num_vehicles, guard.N_Y), dtype=bool)
        np.equal(G[:, guard.VERDICT:guard.VERDICT + guard.N_Y], guard.USE, out=used)
        used &= G[:, guard.FAULT:guard.FAULT + guard.N_Y] == 0.0
        return G[:, guard.CLEAN + guard.BRAKE:guard.CLEAN + guard.BRAKE + 4], G[:, guard.CLEAN:guard.CLEAN + guard.N_Y], used

    @property
    def channels_used(self) -> np.ndarray:
        """(N,) int64 (copy): measurement rows of the last update (the NIS's expectation); ``n_meas``
        for the paper variant, fewer where the observable one left samples out."""
        if self.n_meas == N_MEAS:
            return np.full(self.num_vehicles, N_MEAS, dtype=np.int64)
        return self._G[:, guard.USED].astype(np.int64)

    @property
    def P(self) -> np.ndarray:
        """(N, 13, 13) covariance ``S Sᵀ`` (float64)."""
        S = self.S.astype(np.float64)
        return S @ S.transpose(0, 2, 1)

    def step(self, brake_torque, y, steer, out: dict | None = None) -> dict:
        """Advance every vehicle by one period.

        Args:
            brake_torque: (N, 4) brake torques applied over the last period [N m], > 0 braking.
            y: (N, 7) measurements at the new time: ax, ay [m/s^2], r [rad/s], wheel spins
                fl, fr, rl, rr [rad/s].
            steer: (N,) front road-wheel angle [rad], > 0 left.
            out: a dict that an earlier step returned, of this estimator or of another whose
                results have the same shapes (the same ``num_vehicles`` and number of
                innovations, for the filters the same ``variant``): its arrays are overwritten
                with this step's results and it is returned, instead of new arrays in a new dict
                (for one vehicle, those three arrays and 19 views take about a third of the
                step: ``abs-env bench estimator --split``). The values the step writes are the
                arrays the dict held when it was returned: a value replaced in the dict since
                is not written.

        Returns:
            dict with ``vx, vy`` [m/s], ``r`` [rad/s], ``omega`` (N,4) [rad/s], ``Fx`` (N,4)
            [N] (> 0 retarding), ``Fyf, Fyr`` [N] (> 0 left), ``slip`` (N,4) (> 0 braking;
            from the estimated velocity and the measured wheel speeds), ``std`` (the same
            keys: standard deviations), ``nis`` (N,) and ``innovation`` (N, p), the
            measurement residual against the prediction (pseudo-measurements last). Without
            ``out``, the values are C-contiguous views of this step's own result arrays: later
            steps do not overwrite them.

        Non-finite and implausible samples: the paper variant rejects the step (``ValueError``);
        the observable variant screens every channel (:mod:`estimators.guard`): a non-finite,
        out-of-range, stale or gated sample is left out of the update (an input is held at its last
        accepted value) and counted (:attr:`rejected`), and the faulty channels are in
        :attr:`sensor_ok`. The state and factor stay finite for any input.

        Raises:
            ValueError: an input of wrong shape, or not finite for the paper variant, or an
                ``out`` whose arrays are not writeable result arrays of this estimator's shapes
                (:func:`estimators.outputs.arrays_of`); nothing is updated then.
        """
        if out is None:  # the results, fresh every step (BatchEstimator._results, unrolled)
            shape_s, shape_v, shape_i = self._out_shapes
            res = np.empty(shape_s), np.empty(shape_v), np.empty(shape_i)
        elif out is self._out:  # checked when first given; since then the kernel checks the shapes
            res = self._out_arrays
        else:
            res = self._out_arrays = self._results(out)
            self._out = out
        try:  # C-contiguous float64 arrays of the right dimensions go in as they are: the kernel checks the rest
            bad = self._step(brake_torque, y, steer, *res, *self._state)
        except TypeError:  # any other form (compile_closed): converted, or rejected, by _inputs
            if out is not None:  # or out's arrays changed since it was checked (made read-only, say): rejected
                res = self._out_arrays = self._results(out)
            Tb, Y, d = self._inputs(brake_torque, y, steer, False)
            bad = self._step(Tb, Y, d, *res, *self._state)
        if bad == BAD_RESULTS:  # out's arrays reshaped in place since it was checked
            self._out = None
            raise outputs.out_error(self._out_shapes, "its arrays have been reshaped since it was first given")
        if bad:
            name = INPUT_NAMES[(bad - 1) % 3]
            if bad <= 3:
                raise shape_error(name, self._input_shapes[bad - 1], np.shape((brake_torque, y, steer)[bad - 1]))
            raise ValueError(f"{name} contains NaN or infinite values")
        return outputs.as_dicts(*res) if out is None else out
