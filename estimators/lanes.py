"""The structured square-root step for a block of vehicles, the vehicle index innermost.

The math of :func:`estimators.linalg._structured`, operation for operation, for up to
:data:`LANES` vehicles at once: every array carries a trailing lane axis (one vehicle a
lane) and every arithmetic loop runs over the ``w`` used lanes innermost, so that the
compiler vectorises across vehicles (research/estimation.md §5.1). The branches of a
reflector become per-lane selects. An exact zero is skipped only where it is zero in every
lane of the block, so that each lane gets the one-vehicle kernel's result up to the order
of its sums. ``Bw`` and ``Dv`` must be diagonal (as the vehicle model's are) and are
passed as their diagonals ``bw`` and ``dv``.

Shapes (``n`` states, ``p`` measurements, ``L`` = :data:`LANES`, ``w <= L`` lanes used):
the model ``x`` (n, L), ``S`` (n, n, L), ``A`` (n, n, L), ``b`` (n, L), ``bw`` (n, L),
``C`` (p, n, L), ``dv`` (p, L), ``y`` (p, L); the scratch ``Mw`` (n, 2n, L), ``Wt``
(n+1, n+p, L), ``xp`` (n, L), ``res`` (p, L), ``V`` (4, L), ``nis`` (L,) (see
:func:`carve`) and the column list ``idx`` (2n, :data:`INDEX_DTYPE`). The state ``x``, ``S`` of
a block is a block of the estimator's own state, which is kept in this layout
(:class:`estimators.SquareRootEKF`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .linalg import _FAST, view

#: Vehicles per block: enough for full vector registers, small enough for the block's
#: arrays to stay in the core's cache.
LANES = 64

#: dtype of the column list ``idx``: unsigned, so that numba indexes with its entries directly
#: (a signed index gets a test for a negative value, and a fix-up, in every column's loop).
INDEX_DTYPE = np.uint32

#: The kernels' compilation: a division by zero gives inf or NaN (numpy's rule) instead of
#: raising, so that a loop with a division vectorises (no check of every divisor). No divisor
#: here is zero: reflector scales are taken only where the row is nonzero, and the triangles'
#: diagonals and ``dv`` are at least the noise stds, whose squares
#: :class:`estimators.SquareRootEKF` requires to be normal numbers of its dtype.
_KERNEL = {"cache": True, "fastmath": _FAST, "error_model": "numpy"}


@njit(**_KERNEL)
def _nonzero_columns(M, k, c0, c1, w, idx):
    """The columns ``c`` in ``[c0, c1)`` where ``M[k, c, :w]`` has a nonzero lane, into ``idx``; returns their count."""
    zero = M.dtype.type(0)
    cnt = 0
    for c in range(c0, c1):
        nonzero = 0
        for l in range(w):  # a count rather than an early exit: it vectorises
            nonzero += M[k, c, l] != zero
        if nonzero:
            idx[cnt] = c
            cnt += 1
    return cnt


@njit(**_KERNEL)
def _reflect(M, k, piv, c0, c1, r0, r1, w, idx, V):
    """:func:`estimators.linalg._reflect` (sparse) in every lane; ``V`` (4, L) scratch.

    A lane whose row is zero is left as it is (scale 0, sign +1), as the one-vehicle
    reflector returns early there.
    """
    zero = M.dtype.type(0)
    one = M.dtype.type(1)
    cnt = _nonzero_columns(M, k, c0, c1, w, idx)
    vp, scale, sign, d = V[0], V[1], V[2], V[3]
    for l in range(w):
        d[l] = M[k, piv, l] * M[k, piv, l]
    for t in range(cnt):
        c = idx[t]
        for l in range(w):
            d[l] += M[k, c, l] * M[k, c, l]
    for l in range(w):
        ss = d[l]
        alpha = M[k, piv, l]
        nrm = np.sqrt(ss)
        v = alpha + nrm if alpha >= zero else alpha - nrm
        vp[l] = v
        scale[l] = one / (nrm * abs(v)) if ss != zero else zero
        sign[l] = -one if alpha >= zero and ss != zero else one
        M[k, piv, l] = nrm if ss != zero else alpha
    for r in range(r0, r1):
        for l in range(w):
            d[l] = vp[l] * M[r, piv, l]
        for t in range(cnt):
            c = idx[t]
            for l in range(w):
                d[l] += M[k, c, l] * M[r, c, l]
        for l in range(w):
            d[l] *= scale[l]
            M[r, piv, l] = sign[l] * (M[r, piv, l] - d[l] * vp[l])
        for t in range(cnt):
            c = idx[t]
            for l in range(w):
                M[r, c, l] -= d[l] * M[k, c, l]
    for t in range(cnt):
        c = idx[t]
        for l in range(w):
            M[k, c, l] = zero


@njit(**_KERNEL)
def _upper_inverse(M, c0, transposed, w, X, into_transposed, n):
    """:func:`estimators.linalg._upper_inverse` in every lane: ``X = U⁻¹`` (``n × n`` upper
    triangular, lanes last), written and read in its upper triangle only; with
    ``into_transposed``, ``X[:n, :n] = U⁻ᵀ`` in its lower triangle instead. ``n`` sets the size
    (``X`` may be larger: the information rows ``Wt``).

    ``U`` is read from the upper triangle of ``M[:, c0:c0+n]``, or with ``transposed``
    from the lower triangle of ``M[:n, :n]`` (``U = M[:n, :n]ᵀ``); a view would not be
    contiguous along the lanes, which the vectorised loops need.
    """
    one = X.dtype.type(1)
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):  # the first term (k = i + 1) covers every j > i: assigned, not added to zero
            r, c = (k, i) if transposed else (i, c0 + k)
            for j in range(k, n):
                a, b, e, f = (j, i, j, k) if into_transposed else (i, j, k, j)  # X[a, b] (+)= U[i, k] X[e, f]
                if k == i + 1:
                    for l in range(w):
                        X[a, b, l] = M[r, c, l] * X[e, f, l]
                else:
                    for l in range(w):
                        X[a, b, l] += M[r, c, l] * X[e, f, l]
        d = (i, i) if transposed else (i, c0 + i)
        for l in range(w):
            X[i, i, l] = one / M[d[0], d[1], l]
        for j in range(i + 1, n):
            a, b = (j, i) if into_transposed else (i, j)
            for l in range(w):
                X[a, b, l] = -X[a, b, l] * X[i, i, l]


@njit(**_KERNEL)
def _predict(w, x, S, A, b, bw, Mw, xp, idx):
    """``Mw = [Bw, A S]`` and ``xp = A x + b``; ``S`` is read in its upper triangle.

    Only the diagonal of ``Bw`` is written: the rest of ``Mw[:, :n]`` must be zero already,
    as :func:`structured` leaves it (and as a scratch allocated with zeros starts).
    """
    zero = x.dtype.type(0)
    n = x.shape[0]
    for i in range(n):
        cnt = _nonzero_columns(A, i, 0, n, w, idx)
        for l in range(w):
            Mw[i, i, l] = bw[i, l]
        for j in range(n):  # the first term assigned, not added to zero (S is upper triangular: k <= j)
            k = idx[0] if cnt else n
            if k > j:
                for l in range(w):
                    Mw[i, n + j, l] = zero
                continue
            for l in range(w):
                Mw[i, n + j, l] = A[i, k, l] * S[k, j, l]
            for t in range(1, cnt):
                k = idx[t]
                if k > j:
                    break
                for l in range(w):
                    Mw[i, n + j, l] += A[i, k, l] * S[k, j, l]
        for l in range(w):
            xp[i, l] = b[i, l]
        for t in range(cnt):
            k = idx[t]
            for l in range(w):
                xp[i, l] += A[i, k, l] * x[k, l]


@njit(**_KERNEL)
def _information_rows(w, C, dv, y, xp, Wt, res, V):
    """``Wt = [[U⁻ᵀ, (Dv⁻¹ C)ᵀ], [0, (Dv⁻¹ res)ᵀ]]`` with the innovation ``res = y - C xp``;
    ``U⁻ᵀ`` is in place already (:func:`_upper_inverse`)."""
    zero = Wt.dtype.type(0)
    one = Wt.dtype.type(1)
    n = xp.shape[0]
    p = y.shape[0]
    for i in range(p):
        for l in range(w):
            res[i, l] = y[i, l]
        for k in range(n):
            for l in range(w):
                res[i, l] -= C[i, k, l] * xp[k, l]
    for i in range(p):
        for l in range(w):
            V[0, l] = one / dv[i, l]
        for j in range(n):
            for l in range(w):
                Wt[j, n + i, l] = C[i, j, l] * V[0, l]
        for l in range(w):
            Wt[n, n + i, l] = res[i, l] * V[0, l]
    for j in range(n):
        for l in range(w):
            Wt[n, j, l] = zero


@njit(**_KERNEL)
def _finish(w, Wt, xp, x, S, nis):
    """From the triangularised ``Wt``: ``S = Ra⁻¹``, ``x = xp + S z1``, ``nis = |z2|²``."""
    n = x.shape[0]
    p = Wt.shape[1] - n
    _upper_inverse(Wt, 0, True, w, S, False, n)
    for i in range(n):
        for l in range(w):
            x[i, l] = S[i, i, l] * Wt[n, i, l]
        for k in range(i + 1, n):
            for l in range(w):
                x[i, l] += S[i, k, l] * Wt[n, k, l]
        for l in range(w):
            x[i, l] += xp[i, l]
    for l in range(w):
        nis[l] = Wt[n, n, l] * Wt[n, n, l]
    for i in range(n + 1, n + p):
        for l in range(w):
            nis[l] += Wt[n, i, l] * Wt[n, i, l]


@njit(**_KERNEL)
def structured(w, model, scratch, idx):
    """One structured step of lanes ``[0, w)`` in place: ``x``, ``S`` become ``x[k+1]``, ``S[k+1]``.

    ``model = (x, S, A, b, bw, C, dv, y)``, ``scratch = (Mw, Wt, xp, res, V, nis)``; on
    return ``xp = A x + b`` (the prediction), ``res = y - C xp`` (the innovation) and
    ``nis`` hold the step's values. ``S`` is read and written in its upper triangle only, and
    ``Wt[:n, :n]`` in its lower (:func:`_upper_inverse`; the second QR changes each reflector's
    pivot column below its row). Requires zeros in ``Mw[:, :n]`` off its diagonal: the
    first QR leaves ``Mw[i, :n+i]`` zero (each reflector zeroes its row left of its pivot, and
    the later ones act on the rows above it only), so a scratch that starts zeroed, as
    :func:`estimators.srekf.scratch_arrays` makes it, has them at every step.
    """
    x, S, A, b, bw, C, dv, y = model
    Mw, Wt, xp, res, V, nis = scratch
    n = x.shape[0]
    p = y.shape[0]
    _predict(w, x, S, A, b, bw, Mw, xp, idx)
    for i in range(n - 1, -1, -1):
        _reflect(Mw, i, n + i, 0, n + i, 0, i, w, idx, V)
    _upper_inverse(Mw, n, False, w, Wt, True, n)
    _information_rows(w, C, dv, y, xp, Wt, res, V)
    for j in range(n):
        _reflect(Wt, j, j, n, n + p, j + 1, n + 1, w, idx, V)
    _finish(w, Wt, xp, x, S, nis)


@njit(**_KERNEL)
def step_block(w, model, scratch, idx):
    """:func:`structured` for lanes ``[0, w)``. A full block passes the constant :data:`LANES`
    itself, for which numba compiles :func:`structured` apart (a literal argument): every
    lane loop then has a length that the compiler knows, and it unrolls them whole."""
    if w == LANES:
        structured(LANES, model, scratch, idx)
    else:
        structured(w, model, scratch, idx)


@njit(cache=True)
def block_count(N):
    """Number of lane blocks that hold ``N`` vehicles (the last one partly used)."""
    return -(-N // LANES)


@njit(cache=True)
def workspace_size(n, p):
    """Length of the flat buffer that :func:`carve` splits."""
    return LANES * (n * n + p * n + 2 * n * n + (n + 1) * (n + p) + 3 * n + 3 * p + 5)


@njit(cache=True, inline="always")
def carve(buf, n, p):
    """``(matrices, scratch)`` for :func:`structured` as views of the flat ``buf`` (C-contiguous):
    the model's ``(A, b, bw, C, dv, y)``, its ``model`` without the state (``x`` and ``S`` are
    the caller's, kept lanes last), and ``(Mw, Wt, xp, res, V, nis)``. Inlined, like
    :func:`estimators.linalg.carve`: no list, and no array returned by a call."""
    L = LANES
    o0 = n * n * L  # ends of A, C, Mw, Wt (lanes last), then of b, bw, dv, y, xp, res, V, nis
    o1 = o0 + p * n * L
    o2 = o1 + 2 * n * n * L
    o3 = o2 + (n + 1) * (n + p) * L
    A, C = view(buf, 0, (n, n, L)), view(buf, o0, (p, n, L))
    Mw, Wt = view(buf, o1, (n, 2 * n, L)), view(buf, o2, (n + 1, n + p, L))
    o4 = o3 + n * L
    o5 = o4 + n * L
    o6 = o5 + p * L
    o7 = o6 + p * L
    o8 = o7 + n * L
    o9 = o8 + p * L
    o10 = o9 + 4 * L
    b, bw, dv = view(buf, o3, (n, L)), view(buf, o4, (n, L)), view(buf, o5, (p, L))
    y, xp, res = view(buf, o6, (p, L)), view(buf, o7, (n, L)), view(buf, o8, (p, L))
    V, nis = view(buf, o9, (4, L)), buf[o10:o10 + L]
    return (A, b, bw, C, dv, y), (Mw, Wt, xp, res, V, nis)
