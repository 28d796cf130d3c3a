"""The square-root step: equivalence with the Kalman filter, invariants, float32 robustness, input checks."""

import numpy as np
import pytest
import scipy.linalg as sla
from filterpy.kalman import KalmanFilter

from estimators import sqrt_step
from estimators.model import linear_model

FORMS = ("structured", "literal")


def random_system(rng, n, p, q):
    """A random stable system (spectral radius 0.95) with full-rank noise factors."""
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = Q @ np.diag(rng.uniform(-0.95, 0.95, n)) @ Q.T + 0.1 * np.triu(rng.standard_normal((n, n)), 1)
    A *= 0.95 / max(1.0, np.max(np.abs(np.linalg.eigvals(A))))
    Bw = rng.standard_normal((n, q)) * 0.3
    C = rng.standard_normal((p, n))
    Dv = np.tril(rng.standard_normal((p, p))) * 0.2 + np.eye(p) * 0.5
    return A, Bw, C, Dv


def assert_factor(S):
    """Test 2: S finite, upper triangular, positive diagonal; P = S Sᵀ symmetric positive definite.

    A triangular S with positive diagonal is nonsingular, so P = S Sᵀ is positive definite
    exactly; the eigenvalues of P formed in float64 are checked as well, down to the
    round-off of forming it (n eps64 ‖P‖), below which they cannot be resolved.
    """
    assert np.all(np.isfinite(S))
    assert np.all(np.tril(S, -1) == 0)
    assert np.all(np.diagonal(S, axis1=-2, axis2=-1) > 0)
    P = S.astype(np.float64) @ np.swapaxes(S, -1, -2).astype(np.float64)
    assert np.array_equal(P, np.swapaxes(P, -1, -2))
    eig = np.linalg.eigvalsh(P)
    assert np.all(eig > -S.shape[-1] * np.finfo(np.float64).eps * eig.max(axis=-1, keepdims=True))


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def run_against_filterpy(systems, x0, S0, ys):
    """Step sqrt_step (both forms) and filterpy's predict-then-update side by side; returns the worst errors."""
    n = x0.shape[0]
    kf = KalmanFilter(dim_x=n, dim_z=ys.shape[1], dim_u=n)
    kf.x, kf.P, kf.B = x0.reshape(-1, 1).copy(), S0 @ S0.T, np.eye(n)
    state = {f: (x0.copy(), S0.copy()) for f in FORMS}
    worst = {"x": 0.0, "P": 0.0, "forms_x": 0.0, "forms_S": 0.0}
    for k, y in enumerate(ys):
        A, b, Bw, C, Dv = systems(k, state["structured"][0])
        kf.predict(u=b.reshape(-1, 1), F=A, Q=Bw @ Bw.T)
        kf.update(y.reshape(-1, 1), R=Dv @ Dv.T, H=C)
        for f in FORMS:
            x, S, _ = sqrt_step(*state[f], A, b, Bw, C, Dv, y, form=f)
            assert_factor(S)
            state[f] = (x, S)
        x, S = state["structured"]
        worst["x"] = max(worst["x"], rel(x, kf.x.ravel()))
        worst["P"] = max(worst["P"], rel(S @ S.T, kf.P))
        worst["forms_x"] = max(worst["forms_x"], rel(state["literal"][0], x))
        worst["forms_S"] = max(worst["forms_S"], rel(state["literal"][1], S))
    return worst


# Tolerances (test 1): both filters are backward-stable O(n) eps per step and the Kalman
# recursion is contractive, so 200 steps stay near 1e-13; 1e-9 (filterpy, a different
# algorithm: Joseph form with an explicit inverse) and 1e-12 (the two square-root forms:
# the same factor computed by different orthogonal transforms) leave room for conditioning.
@pytest.mark.parametrize("seed,n,p,q", [(0, 4, 2, 3), (1, 13, 7, 13), (2, 6, 6, 2)])
def test_equals_filterpy_on_random_stable_systems(seed, n, p, q):
    rng = np.random.default_rng(seed)
    A, Bw, C, Dv = random_system(rng, n, p, q)
    u = rng.standard_normal((200, n)) * 0.1
    xt = rng.standard_normal(n)
    ys = []
    for k in range(200):
        xt = A @ xt + u[k] + Bw @ rng.standard_normal(q)
        ys.append(C @ xt + Dv @ rng.standard_normal(p))
    S0 = np.triu(rng.standard_normal((n, n))) * 0.3 + np.eye(n)
    worst = run_against_filterpy(lambda k, x: (A, u[k], Bw, C, Dv), np.zeros(n), S0, np.array(ys))
    assert worst["x"] < 1e-9 and worst["P"] < 1e-9, worst
    assert worst["forms_x"] < 1e-12 and worst["forms_S"] < 1e-12, worst


def test_equals_filterpy_on_linearised_vehicle_model():
    """The 13-state model, relinearised at every step about the square-root estimate (forces in N)."""
    rng = np.random.default_rng(3)
    Tb = np.full((1, 4), 600.0)
    steer = np.array([0.03])
    y0 = np.array([[-4.0, 1.0, 0.05, 55.0, 56.0, 54.0, 55.0]])
    ys = y0 + rng.standard_normal((200, 7)) * np.array([0.1, 0.1, 0.01, 0.1, 0.1, 0.1, 0.1])

    def systems(k, x):
        A, b, Bw, C, Dv, _ = linear_model(x, Tb, ys[k], steer, variant="paper")
        return A[0], b[0], Bw[0], C[0], Dv[0]

    x0 = np.array([19.0, 0.0, 0.0, 57.6, 57.6, 57.6, 57.6, 1500, 1500, 1000, 1000, 0, 0])
    S0 = np.diag([1.0, 0.5, 0.05, 0.5, 0.5, 0.5, 0.5, 4000, 4000, 3000, 3000, 8000, 6000])
    worst = run_against_filterpy(systems, x0, S0, ys)
    assert worst["x"] < 1e-9 and worst["P"] < 1e-9, worst
    assert worst["forms_x"] < 1e-12 and worst["forms_S"] < 1e-12, worst


@pytest.mark.parametrize("form", FORMS)
def test_batch_axis_matches_single_calls_and_shared_arguments_broadcast(form):
    rng = np.random.default_rng(4)
    n, p, q, N = 5, 3, 2, 6
    A, Bw, C, Dv = random_system(rng, n, p, q)
    x = rng.standard_normal((N, n))
    S = np.triu(rng.standard_normal((N, n, n))) + 2 * np.eye(n)
    S[:, np.arange(n), np.arange(n)] = np.abs(S[:, np.arange(n), np.arange(n)])
    b = rng.standard_normal((N, n))
    y = rng.standard_normal((N, p))
    x1, S1, nis = sqrt_step(x, S, A, b, Bw, C, Dv, y, form=form)
    assert x1.shape == (N, n) and S1.shape == (N, n, n) and nis.shape == (N,)
    for v in range(N):
        xv, Sv, nv = sqrt_step(x[v], S[v], A, b[v], Bw, C, Dv, y[v], form=form)
        np.testing.assert_array_equal(xv, x1[v])
        np.testing.assert_array_equal(Sv, S1[v])
        assert nv == nis[v]


def test_nis_equals_innovation_quadratic_form():
    rng = np.random.default_rng(5)
    n, p, q = 6, 4, 6
    A, Bw, C, Dv = random_system(rng, n, p, q)
    x, S, b, y = rng.standard_normal(n), np.eye(n), rng.standard_normal(n), rng.standard_normal(p)
    Pp = A @ S @ S.T @ A.T + Bw @ Bw.T
    nu = y - C @ (A @ x + b)
    expected = nu @ np.linalg.solve(C @ Pp @ C.T + Dv @ Dv.T, nu)
    for f in FORMS:
        assert sqrt_step(x, S, A, b, Bw, C, Dv, y, form=f)[2] == pytest.approx(expected, rel=1e-12)


def test_float32_is_computed_in_float32():
    """float32 inputs give float32 outputs that differ from the float64 result rounded to float32."""
    rng = np.random.default_rng(6)
    n, p, q = 13, 7, 13
    A, Bw, C, Dv = random_system(rng, n, p, q)
    args = [rng.standard_normal(n), np.eye(n), A, rng.standard_normal(n), Bw, C, Dv, rng.standard_normal(p)]
    for f in FORMS:
        x64, S64, _ = sqrt_step(*[np.asarray(a, np.float32).astype(np.float64) for a in args], form=f)
        x32, S32, nis32 = sqrt_step(*[np.asarray(a, np.float32) for a in args], form=f)
        assert x32.dtype == S32.dtype == nis32.dtype == np.float32
        assert np.any(x32 != x64.astype(np.float32))
        # float32 unit roundoff 6e-8 times the O(n^2) operations of a step and cond(P) ~ 10
        assert rel(x32, x64) < 1e-4 and rel(S32, S64) < 1e-4


def dyer_mcreynolds(delta, dtype, form):
    """One update of P0 = I3 with H = [[1,1,1],[1,1,1+δ]], R = δ² I (research/estimation.md §3.1)."""
    H = np.array([[1, 1, 1], [1, 1, 1 + delta]], dtype)
    args = (np.array([1, 1, -1], dtype), np.eye(3, dtype=dtype), np.eye(3, dtype=dtype), np.zeros(3, dtype),
            np.zeros((3, 1), dtype), H, np.eye(2, dtype=dtype) * dtype(delta), H @ np.array([1, 1, -1], dtype))
    _, S, _ = sqrt_step(*args, form=form)
    return S


def dyer_mcreynolds_exact(delta):
    d = delta
    a, c = 5 + 2 * d * (1 + d), -2 - d
    return np.array([[a, -3, c], [-3, a, c], [c, c, 4 + d * d]]) / (8 + 2 * d * (1 + d))


def conventional_update32(delta):
    """P - K C P in float32 (scipy keeps single precision)."""
    f = np.float32
    H = np.array([[1, 1, 1], [1, 1, 1 + delta]], f)
    P = np.eye(3, dtype=f)
    Sv = H @ P @ H.T + np.eye(2, dtype=f) * f(delta) ** 2
    K = P @ H.T @ sla.inv(Sv)
    assert K.dtype == np.float32
    return (P - K @ H @ P).astype(np.float64)


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
@pytest.mark.parametrize("form", FORMS)
def test_dyer_mcreynolds_float32(form):
    """Test 3. δ = 2^-k is exact in float32. Bounds from research/estimation.md §3.2: the
    two-QR form reaches 3e-2 at δ ≈ 2^-19 (whitening by δ⁻¹ and two triangular inversions
    cost ~ eps32/δ), so 5e-2 is the accuracy claim; below it only definiteness is claimed."""
    for k in range(1, 24):
        delta = 2.0**-k
        S = dyer_mcreynolds(delta, np.float32, form)
        assert S.dtype == np.float32 and np.all(np.isfinite(S))
        assert_factor(S)
        err = rel(S.astype(np.float64) @ S.T.astype(np.float64), dyer_mcreynolds_exact(delta))
        if k <= 19:
            assert err <= 5e-2, (k, err)
    P = conventional_update32(2.0**-10)
    err = rel(P, dyer_mcreynolds_exact(2.0**-10))
    assert np.min(np.linalg.eigvalsh(P)) < 0 or err > 5e-2, err


@pytest.mark.parametrize("form", FORMS)
def test_dyer_mcreynolds_float64(form):
    """float64 analogue down to δ = 2^-40: the error grows like eps64/δ (1e-16 / 1e-12 = 1e-4 at 2^-40)."""
    for k in range(1, 41):
        delta = 2.0**-k
        S = dyer_mcreynolds(delta, np.float64, form)
        assert_factor(S)
        assert rel(S @ S.T, dyer_mcreynolds_exact(delta)) < 100 * np.finfo(np.float64).eps / delta, k


def test_bad_inputs_raise_value_error_naming_the_argument():
    n, p = 3, 2
    good = dict(x=np.zeros(n), S=np.eye(n), A=np.eye(n), b=np.zeros(n), Bw=np.eye(n), C=np.ones((p, n)),
                Dv=np.eye(p), y=np.zeros(p))  # fmt: skip
    with pytest.raises(ValueError, match="form"):
        sqrt_step(**good, form="qr")
    for name, bad in [("S", np.eye(n + 1)), ("C", np.ones((p, n + 1))), ("Dv", np.eye(p + 1)), ("b", np.zeros(n + 1)),
                      ("y", np.full(p, np.nan)), ("A", np.full((n, n), np.inf)), ("x", np.zeros((2, 2, n))),
                      ("Bw", np.array([["a"] * n] * n))]:  # fmt: skip
        with pytest.raises(ValueError, match=rf"^{name} "):
            sqrt_step(**{**good, name: bad})
    with pytest.raises(ValueError, match="upper triangular"):
        sqrt_step(**{**good, "S": np.ones((n, n))})
    with pytest.raises(ValueError, match="batch size"):
        sqrt_step(**{**good, "x": np.zeros((2, n)), "y": np.zeros((3, p))})
