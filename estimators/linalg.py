"""The square-root predict-and-update step of PAPER.md §7, in two equivalent forms.

Conventions: ``P = S Sᵀ`` with ``S`` upper triangular and a positive diagonal; ``Q = Bw Bwᵀ``;
``R = Dv Dvᵀ``. One call maps ``(x[k], S[k])`` with ``u[k]`` (through ``b = B u``) and
``y[k+1]`` to ``(x[k+1], S[k+1])`` and the normalised innovation squared (NIS).

``literal``: the paper's algorithm as written. The noise matrix
``[[A S, -Bw, 0], [0, 0, Dv]]`` is LQ-factorised into ``[Rb 0] Qb`` (``Rb`` lower), the stacked
equation is whitened by ``Rb⁻¹`` and ``Rb⁻¹ [[I, A x + b], [C, y]]`` is QR-factorised; the
factor ``Ra`` gives ``S[k+1] = Ra⁻¹`` and the augmented column gives ``x[k+1]``.

``structured`` (research/estimation.md §1.7): ``Rb`` is block diagonal, ``blkdiag(U, Dv)``
with ``U Uᵀ = A P Aᵀ + Q``, so the first factorisation reduces to an RQ step of
``[Bw, A S]`` (``n × (q+n)``, ``U`` upper) and the whitening to ``U⁻¹`` and ``Dv⁻¹``. Because
``U⁻¹`` is upper triangular, each Householder reflector of the second QR touches only one
row of the prior block and the ``p`` measurement rows (a square-root information update),
which is solved for the correction to the prediction. Exact zeros (the sparse vehicle
``A``, untouched noise columns) are skipped. For small ``n`` (:data:`WHOLE_ROWS_MAX`) ``A S``
and the two triangular inverses run over whole rows, the zeros of the triangles included:
faster there, at more flops (the literal form's inverse keeps to the triangle, as the paper's
flop count does); for larger ``n`` they use the triangularity.

All kernels are plain loops compiled with numba; the same source runs uncompiled on arrays
of counting scalars (:mod:`estimators.flops`). Arithmetic stays in the dtype of the arrays
(float32 stays float32): constants are made with ``dtype.type``. Inner loops run over
slices indexed from 0: an index the compiler cannot prove non-negative keeps numpy's
negative-index handling, which keeps a loop from vectorising or makes it vectorise with
gathers (in float32 with 512-bit index arithmetic).

Householder reflectors act on rows from the right (``M ← M H``): a row-LQ of a matrix is
a column-QR of its transpose, so the second QR runs on the transposed work array
``Wt = [[I, A x + b], [C, y]]ᵀ``-like layout, rows being the columns of the paper's matrix.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange


FORMS: dict[str, int] = {"structured": 0, "literal": 1}

#: Floating-point relaxations of the kernels: reassociation (vectorised dot products) and
#: fused multiply-add. No finite-math assumptions: NaN and inf propagate as usual.
_FAST = {"reassoc", "contract"}


@njit(cache=True, fastmath=_FAST, inline="always")
def _reflect(M, k, piv, c0, c1, r0, r1, trim, v):
    """Zero ``M[k, c0:c1]`` into ``M[k, piv]`` with one Householder reflector from the right.

    The reflector (sign-adjusted so that ``M[k, piv]`` ends non-negative) is applied to
    rows ``r0:r1`` over the columns ``{piv} ∪ [c0, c1)``; ``piv`` must lie outside
    ``[c0, c1)``. Columns outside that set are untouched. With ``trim`` the exact zeros at
    either end of ``M[k, c0:c1]`` are left out, which changes no result (their reflector
    entries are zero). The reflector is copied into the buffer ``v`` (at least ``c1 - c0``
    entries): the row updates write ``M``, and only a separate reflector lets the compiler
    vectorise them.
    """
    zero = M.dtype.type(0)
    one = M.dtype.type(1)
    if trim:
        while c0 < c1 and M[k, c0] == zero:
            c0 += 1
        while c1 > c0 and M[k, c1 - 1] == zero:
            c1 -= 1
    m = c1 - c0
    alpha = M[k, piv]
    ss = alpha * alpha
    src = M[k, c0:c1]
    for c in range(m):
        e = src[c]
        v[c] = e
        ss += e * e
    if ss == zero:
        return
    nrm = np.sqrt(ss)
    flip = alpha >= zero
    vp = alpha + nrm if flip else alpha - nrm
    scale = one / (nrm * abs(vp))
    for r in range(r0, r1):
        row = M[r, c0:c1]  # a slice indexed from 0 (module docstring)
        d = vp * M[r, piv]
        for c in range(m):
            d += v[c] * row[c]
        d *= scale
        u = M[r, piv] - d * vp
        M[r, piv] = -u if flip else u
        for c in range(m):
            row[c] -= d * v[c]
    M[k, piv] = nrm
    for c in range(m):
        src[c] = zero


#: Up to this many states the structured form's ``A S`` and triangular inverses run over whole rows (see :func:`_upper_inverse`).
WHOLE_ROWS_MAX = 16


@njit(cache=True, fastmath=_FAST)
def _upper_inverse(U, n, X, whole):
    """``X = U⁻¹`` for the upper triangle of ``U[:n, :n]`` (entries below it are not read).

    Row by row from the bottom, ``X[i] = (e_i - Σ_{k>i} U[i,k] X[k]) / U[i,i]``, so that the
    inner loops run along contiguous rows of ``X``. With ``whole``, up to :data:`WHOLE_ROWS_MAX`
    states, the updates run over whole rows, zeros included: loops of one fixed length, which
    the compiler unrolls when ``n`` is a compile-time constant, are faster there than the
    shorter loops over ``X[k, k:]``, at about three times the flops.
    """
    zero = X.dtype.type(0)
    one = X.dtype.type(1)
    wide = whole and n <= WHOLE_ROWS_MAX
    for i in range(n - 1, -1, -1):
        for j in range(n):
            X[i, j] = zero
        for k in range(i + 1, n):
            u = U[i, k]
            j0 = 0 if wide else k
            xi, xk = X[i, j0:], X[k, j0:]  # slices indexed from 0 (module docstring)
            for j in range(n - j0):
                xi[j] -= u * xk[j]
        d = one / U[i, i]
        j0 = 0 if wide else i + 1
        xi = X[i, j0:]
        for j in range(n - j0):
            xi[j] *= d  # zeros left of the diagonal stay +0 (d > 0)
        X[i, i] = d


@njit(cache=True, fastmath=_FAST)
def _lower_solve_rows(L, m, X, c0):
    """In place ``X ← (L⁻¹ Xᵀ)ᵀ`` on the columns ``c0:c0+m`` of ``X``: each row there is a
    right-hand side of the lower ``L``. The offset, rather than a column slice of ``X``, keeps
    the rows contiguous for the compiler (a 2-D slice has unknown strides, and its loops
    would be vectorised with gathers)."""
    for r in range(X.shape[0]):
        xr = X[r, c0:c0 + m]  # a slice indexed from 0 (module docstring)
        for i in range(m):
            t = xr[i]
            for k in range(i):
                t -= L[i, k] * xr[k]
            xr[i] = t / L[i, i]


@njit(cache=True, fastmath=_FAST)
def _whiten(C, Dv, y, Wt, n, Lv, v):
    """Write ``(Dv⁻¹ [C, y])ᵀ`` into ``Wt[:, n:n+p]``; diagonal ``Dv`` is a scaling, else ``Dv`` is LQ-triangularised into ``Lv``."""
    one = Wt.dtype.type(1)
    zero = Wt.dtype.type(0)
    p = y.shape[0]
    diagonal = True
    lower = True
    for i in range(p):
        for j in range(p):
            if i != j and Dv[i, j] != zero:
                diagonal = False
                if j > i:
                    lower = False
    if diagonal:
        for i in range(p):
            w = one / Dv[i, i]
            for j in range(n):
                Wt[j, n + i] = C[i, j] * w
            Wt[n, n + i] = y[i] * w
        return
    for i in range(p):
        for j in range(p):
            Lv[i, j] = Dv[i, j]
    if not lower:
        for i in range(p):
            _reflect(Lv, i, i, i + 1, p, i + 1, p, True, v)
    for i in range(p):
        for j in range(n):
            Wt[j, n + i] = C[i, j]
        Wt[n, n + i] = y[i]
    _lower_solve_rows(Lv, p, Wt, n)


@njit(cache=True, fastmath=_FAST)
def _finish(Wt, n, p, x1, S1, whole):
    """From the triangularised ``Wt``: ``S1 = Ra⁻¹`` (``whole``: see :func:`_upper_inverse`),
    ``x1 = S1 z1``; returns ``NIS = |z2|²``."""
    _upper_inverse(Wt[:n, :n].T, n, S1, whole)
    z1 = Wt[n, :n]
    for i in range(n):
        si, zi = S1[i, i:], z1[i:]  # slices indexed from 0 (module docstring)
        s = si[0] * zi[0]
        for k in range(1, n - i):
            s += si[k] * zi[k]
        x1[i] = s
    z2 = Wt[n, n:n + p]  # a slice indexed from 0 (module docstring)
    nis = z2[0] * z2[0]
    for i in range(1, p):
        nis += z2[i] * z2[i]
    return nis


@njit(cache=True, fastmath=_FAST)
def _structured(n, x, S, A, b, Bw, C, Dv, y, x1, S1, Mw, Ui, Wt, Lv, xp, res, v):
    """Structured two-QR step for ``n`` states; ``x1``/``S1`` may alias ``x``/``S``. ``xp`` receives ``A x + b``.

    The information update is solved for the correction ``x1 - xp`` (prior information
    vector zero, right-hand side the innovation ``y - C xp``): the same least-squares
    problem, but its right-hand sides are of the size of the uncertainty rather than of
    the state, which keeps float32 accurate when the state is large against its std.
    Exact zeros of ``A`` and at the ends of the reflected rows are skipped (no effect on the result).
    """
    zero = x.dtype.type(0)
    q = Bw.shape[1]
    p = y.shape[0]
    for i in range(n):
        for c in range(q):
            Mw[i, c] = Bw[i, c]
        row = Mw[i, q:]
        for j in range(n):
            row[j] = zero
        u = b[i]
        for k in range(n):
            a = A[i, k]
            if a != zero:
                j0 = 0 if n <= WHOLE_ROWS_MAX else k  # S is upper triangular: whole rows when small
                rk, sk = row[j0:], S[k, j0:]
                for j in range(n - j0):
                    rk[j] += a * sk[j]
                u += a * x[k]
        xp[i] = u
    for i in range(n - 1, -1, -1):
        _reflect(Mw, i, q + i, 0, q + i, 0, i, True, v)
    _upper_inverse(Mw[:, q:], n, Ui, True)
    for j in range(n):
        for i in range(n):
            Wt[j, i] = Ui[i, j]
        Wt[n, j] = zero
    for i in range(p):
        u = y[i]
        for k in range(n):
            u -= C[i, k] * xp[k]
        res[i] = u
    _whiten(C, Dv, res, Wt, n, Lv, v)
    for j in range(n):
        _reflect(Wt, j, j, n, n + p, j + 1, n + 1, True, v)
    nis = _finish(Wt, n, p, x1, S1, True)
    for i in range(n):
        x1[i] += xp[i]
    return nis


@njit(cache=True, fastmath=_FAST)
def _literal(n, x, S, A, b, Bw, C, Dv, y, x1, S1, L, Wt, v):
    """The paper's dense two-QR step for ``n`` states; ``x1``/``S1`` may alias ``x``/``S``."""
    zero = L.dtype.type(0)
    one = L.dtype.type(1)
    q = Bw.shape[1]
    p = y.shape[0]
    m = n + p
    w = n + q + p
    for i in range(n):
        for j in range(n):
            s = A[i, 0] * S[0, j]
            for k in range(1, n):
                s += A[i, k] * S[k, j]
            L[i, j] = s
        for c in range(q):
            L[i, n + c] = -Bw[i, c]
        for c in range(p):
            L[i, n + q + c] = zero
    for i in range(p):
        for j in range(n + q):
            L[n + i, j] = zero
        for c in range(p):
            L[n + i, n + q + c] = Dv[i, c]
    for i in range(m):
        _reflect(L, i, i, i + 1, w, i + 1, m, False, v)
    for j in range(n):
        for i in range(n):
            Wt[j, i] = one if i == j else zero
        for i in range(p):
            Wt[j, n + i] = C[i, j]
    for i in range(n):
        t = b[i]
        for k in range(n):
            t += A[i, k] * x[k]
        Wt[n, i] = t
    for i in range(p):
        Wt[n, n + i] = y[i]
    _lower_solve_rows(L, m, Wt, 0)
    for j in range(n):
        _reflect(Wt, j, j, j + 1, m, j + 1, n + 1, False, v)
    return _finish(Wt, n, p, x1, S1, False)


@njit(cache=True)
def workspace_size(n, p, q):
    """Length of the flat buffer that :func:`carve` splits."""
    return n * (q + n) + n * n + (n + 1) * (n + p) + p * p + n + (n + p) * (n + q + p) + p + (n + q + p)


@njit(cache=True, inline="always")
def view(buf, offset, shape):
    """``buf[offset:offset + prod(shape)].reshape(shape)``: a C-contiguous view of the 1-D
    C-contiguous ``buf`` (``shape`` a tuple of integers; the range must lie inside ``buf``)."""
    size = 1
    for d in shape:
        size *= d
    return buf[offset:offset + size].reshape(shape)


@njit(cache=True, inline="always")
def carve(buf, n, p, q):
    """Scratch arrays of one step, ``(Mw, Ui, Wt, Lv, xp, L, res, v)``, as views of the 1-D
    ``buf`` (``v`` the reflector buffer of :func:`_reflect`). Inlined: no tuple of arrays
    returned through a call."""
    o0 = n * (q + n)  # ends of Mw, Ui, Wt, Lv, xp, L, res, v (no list: the views are made every step)
    o1 = o0 + n * n
    o2 = o1 + (n + 1) * (n + p)
    o3 = o2 + p * p
    o4 = o3 + n
    o5 = o4 + (n + p) * (n + q + p)
    o6 = o5 + p
    o7 = o6 + n + q + p
    return (view(buf, 0, (n, q + n)), view(buf, o0, (n, n)), view(buf, o1, (n + 1, n + p)),
            view(buf, o2, (p, p)), buf[o3:o4], view(buf, o4, (n + p, n + q + p)), buf[o5:o6], buf[o6:o7])


@njit(cache=True)
def workspace(n, p, q, dtype):
    """Freshly allocated scratch arrays of one step (see :func:`carve`)."""
    return carve(np.zeros(workspace_size(n, p, q), dtype), n, p, q)


@njit(cache=True, fastmath=_FAST)
def step_one(form, n, x, S, A, b, Bw, C, Dv, y, x1, S1, ws):
    """One step of the chosen form (0 structured, 1 literal) with workspace ``ws``; returns NIS.

    ``n`` is the state dimension, ``x.shape[0]``. A caller that passes a compile-time constant
    gets kernels compiled for that size, in which the compiler can unroll the loops over the state.
    """
    Mw, Ui, Wt, Lv, xp, L, res, v = ws
    if form == 0:
        return _structured(n, x, S, A, b, Bw, C, Dv, y, x1, S1, Mw, Ui, Wt, Lv, xp, res, v)
    return _literal(n, x, S, A, b, Bw, C, Dv, y, x1, S1, L, Wt, v)


@njit(cache=True, fastmath=_FAST)
def _batch_range(lo, hi, form, X, S, A, b, Bw, C, Dv, Y, X1, S1, nis):
    ws = workspace(X.shape[1], Y.shape[1], Bw.shape[2], X.dtype)
    for v in range(lo, hi):
        nis[v] = step_one(form, X.shape[1], X[v], S[v], A[v], b[v], Bw[v], C[v], Dv[v], Y[v], X1[v], S1[v], ws)


@njit(cache=True, parallel=True, fastmath=_FAST)
def _batch_parallel(chunks, form, X, S, A, b, Bw, C, Dv, Y, X1, S1, nis):
    N = X.shape[0]
    for c in prange(chunks):
        _batch_range(c * N // chunks, (c + 1) * N // chunks, form, X, S, A, b, Bw, C, Dv, Y, X1, S1, nis)


#: Batches at least this large are split over threads.
PARALLEL_MIN_BATCH = 64


def chunks_for(N: int) -> int:
    """Number of thread chunks for a batch of ``N`` (1 means run serially)."""
    return 1 if N < PARALLEL_MIN_BATCH else min(N, 4 * numba.get_num_threads())


def _batch(form, X, S, A, b, Bw, C, Dv, Y):
    X1 = np.empty_like(X)
    S1 = np.empty_like(S)
    nis = np.empty(X.shape[0], X.dtype)
    chunks = chunks_for(X.shape[0])
    if chunks == 1:
        _batch_range(0, X.shape[0], form, X, S, A, b, Bw, C, Dv, Y, X1, S1, nis)
    else:
        _batch_parallel(chunks, form, X, S, A, b, Bw, C, Dv, Y, X1, S1, nis)
    return X1, S1, nis


def sqrt_step(x, S, A, b, Bw, C, Dv, y, form: str = "structured"):
    """One square-root Kalman predict-and-update step (PAPER.md §7).

    Args:
        x: (n,) state estimate ``x[k]``.
        S: (n, n) upper-triangular square root of its covariance, ``P = S Sᵀ``.
        A: (n, n) transition matrix. b: (n,) known input term ``B u[k]``.
        Bw: (n, q) process-noise square root, ``Q = Bw Bwᵀ``.
        C: (p, n) measurement matrix. Dv: (p, p) with ``R = Dv Dvᵀ``. y: (p,) ``y[k+1]``.
        form: ``"structured"`` (default, fast) or ``"literal"`` (the paper's dense form).

    Every argument may carry one leading batch axis ``N``; arguments without it are shared
    by the whole batch. Arithmetic is float32 when every argument is float32, else float64.

    Returns:
        ``(x1, S1, nis)``: ``x[k+1|k+1]``, its upper-triangular factor with positive
        diagonal, and the NIS ``νᵀ (C P⁻ Cᵀ + R)⁻¹ ν`` (scalar, or (N,) when batched).

    Raises:
        ValueError: unknown ``form``; an argument of wrong shape, not real, not finite; or
            ``S`` not upper triangular.
    """
    if form not in FORMS:
        raise ValueError(f"form must be one of {sorted(FORMS)}, got {form!r}")
    args = {"x": x, "S": S, "A": A, "b": b, "Bw": Bw, "C": C, "Dv": Dv, "y": y}
    arrays = {}
    for name, value in args.items():
        a = np.asarray(value)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"{name} must be a real array, got dtype {a.dtype}")
        arrays[name] = a
    dtype = np.float32 if all(a.dtype == np.float32 for a in arrays.values()) else np.float64
    n = arrays["x"].shape[-1] if arrays["x"].ndim else 0
    q = arrays["Bw"].shape[-1] if arrays["Bw"].ndim else 0
    p = arrays["y"].shape[-1] if arrays["y"].ndim else 0
    core = {"x": (n,), "S": (n, n), "A": (n, n), "b": (n,), "Bw": (n, q), "C": (p, n), "Dv": (p, p), "y": (p,)}
    batch = None
    for name, a in arrays.items():
        shape = core[name]
        if a.shape[a.ndim - len(shape):] != shape or a.ndim not in (len(shape), len(shape) + 1) or n == 0 or p == 0:
            raise ValueError(f"{name} must have shape {shape} or (N, *{shape}) for n={n}, p={p}, q={q}; got {a.shape}")
        if a.ndim > len(shape):
            if batch is not None and a.shape[0] != batch:
                raise ValueError(f"{name} has batch size {a.shape[0]}, other arguments {batch}")
            batch = a.shape[0]
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or infinite values")
    if np.any(np.tril(arrays["S"], -1)):
        raise ValueError("S must be upper triangular (P = S Sᵀ)")
    N = 1 if batch is None else batch
    full = [
        np.ascontiguousarray(np.broadcast_to(arrays[k].astype(dtype, copy=False), (N,) + core[k])) for k in core
    ]
    X1, S1, nis = _batch(FORMS[form], *full)
    if batch is None:
        return X1[0], S1[0], nis[0]
    return X1, S1, nis
