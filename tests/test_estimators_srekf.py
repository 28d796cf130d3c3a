"""SquareRootEKF: consistency on its own model, observability, float32, interface and input checks."""

import numpy as np
import pytest
from scipy import stats

import estimators as E
from estimators.base import STD0_MOTION
from estimators.observability import OPERATING_POINT

PRIOR_MEAN = OPERATING_POINT  # the operating point of the observability check, also the prior of the others


def prior(est, N, mean=PRIOR_MEAN):
    std0 = np.concatenate([STD0_MOTION, est.force_std])
    est.reset(vx0=mean[0], omega0=mean[3:7], Fx0=mean[7:11])
    return np.tile(mean, (N, 1)), np.tile(std0, (N, 1))


def run(est, X, Y, Tb, steer):
    """Filter the data; returns per-step NEES (K, N), NIS (K, N), innovations (K, N, p), estimates (K, N, 13)."""
    nees, nis, innov, xs = [], [], [], []
    for k in range(Y.shape[0]):
        out = est.step(Tb, Y[k], steer)
        e = X[k + 1] - est.x.astype(np.float64)
        z = np.linalg.solve(est.S.astype(np.float64), e[..., None])[..., 0]
        nees.append(np.sum(z * z, axis=1))
        nis.append(out["nis"])
        innov.append(out["innovation"])
        xs.append(est.x.astype(np.float64))
    return np.array(nees), np.array(nis), np.array(innov), np.array(xs)


def chi2_band(dof, count):
    """95 % band of the mean of ``count`` independent χ²(dof) samples."""
    return stats.chi2.ppf([0.025, 0.975], dof * count) / count


def effective_count(series, lags):
    """Number of independent samples whose mean varies as much as the mean of ``series``:
    ``len / (1 + 2 Σ ρ_k)``, the autocorrelation ``ρ`` summed over ``k = 1..lags``."""
    a = series - series.mean()
    f = np.fft.rfft(a, 2 * len(a))  # zero-padded: the linear, not circular, autocorrelation
    ac = np.fft.irfft(f * np.conj(f))[: lags + 1]
    return len(a) / (1 + 2 * np.sum(ac[1:] / ac[0]))


def test_consistency_on_own_model():
    """Test 5 (paper variant: the data model is exactly the filter's, up to r* = r̂ in A).

    Forces have a quarter of the default std here (for data and filter alike): the free
    Gauss–Markov forces of the own model otherwise drive the yaw rate to tens of rad/s within
    3 s, far from the slowly varying r that the paper's linearisation assumes.

    NIS: innovations of a consistent filter are independent in time and across runs, so
    the mean over M runs x K steps is χ²(7MK)/(MK). NEES: errors are correlated in time, so
    the time average of the run-averaged NEES is tested against the band of ONE run-average,
    χ²(13M)/M; averaging correlated samples cannot increase the variance, so that band is
    conservative. Whiteness: pooled sample autocorrelation of each innovation channel at
    lags 1-3 is N(0, 1/(M K')) under H0 (innovations normalised by their ensemble std per
    step); Bonferroni over 21 tests.

    The own model's free forces random-walk the wheel spins by a few hundred rad/s in 3 s;
    they start at 1000 rad/s so that no wheel stops: a held wheel (``estimators.model``) is
    the model's one nonlinearity, which this exactness test leaves out.
    """
    M, K = 200, 300
    params = E.EstimatorParams(force_std_fraction=0.25)
    est = E.SquareRootEKF(params, variant="paper", num_vehicles=M)
    mean, std0 = prior(est, M, np.concatenate([PRIOR_MEAN[:3], [1000.0] * 4, PRIOR_MEAN[7:]]))
    Tb, steer = np.full((M, 4), 500.0), np.full(M, 0.02)
    X, Y = E.simulate_model(mean, std0, K, Tb, steer, params=params, seed=13)
    nees, nis, innov, _ = run(est, X, Y, Tb, steer)
    lo, hi = chi2_band(13, M)
    assert lo < nees.mean(axis=1).mean() < hi, (nees.mean(), lo, hi)
    lo, hi = chi2_band(7, M * K)
    assert lo < nis.mean() < hi, (nis.mean(), lo, hi)
    v = innov[20:] / innov[20:].std(axis=1, keepdims=True)
    bound = stats.norm.ppf(1 - 0.05 / (2 * 21)) / np.sqrt(M * v.shape[0])
    for lag in (1, 2, 3):
        rho = np.sum(v[lag:] * v[:-lag], axis=(0, 1)) / np.sum(v * v, axis=(0, 1))
        assert np.all(np.abs(rho) < bound), (lag, rho, bound)


def test_factor_invariants_at_every_step():
    """Test 2 on the estimator: S upper triangular, positive diagonal, every step, both dtypes and variants."""
    for variant in ("paper", "observable"):
        for dtype in (np.float64, np.float32):
            est = E.SquareRootEKF(variant=variant, num_vehicles=4, dtype=dtype)
            mean, std0 = prior(est, 4)
            Tb, steer = np.full((4, 4), 500.0), np.full(4, 0.02)
            X, Y = E.simulate_model(mean, std0, 100, Tb, steer, seed=1)
            for k in range(100):
                est.step(Tb, Y[k], steer)
                S = est.S
                assert S.dtype == dtype
                assert np.all(np.tril(S, -1) == 0) and np.all(np.diagonal(S, axis1=1, axis2=2) > 0)
                assert np.all(np.isfinite(S))


@pytest.mark.parametrize("steer,r0", [(0.0, 0.0), (0.05, 0.15)])
def test_observability_rank(steer, r0):
    """Test 6: paper 11 of 13 with null space {e_vx, e_vy}; observable 13 of 13."""
    paper = E.trajectory_observability("paper", steer, r0)
    assert paper["rank"] == 11
    assert paper["unmeasured"] == ["vx", "vy"]  # nothing measured depends on vx, vy: the null space is e_vx, e_vy
    assert np.all(paper["matrix"][:, :2] == 0) and np.all(np.any(paper["matrix"][:, 2:], axis=0))
    observable = E.trajectory_observability("observable", steer, r0)
    assert observable["rank"] == 13 and observable["unmeasured"] == []
    sv, O = observable["singular_values"], observable["matrix"]
    assert sv[-1] / sv[0] > 1e6 * np.finfo(float).eps * max(O.shape)


def test_trajectory_observability_rejects_too_few_steps():
    with pytest.raises(ValueError, match="steps must be an integer >= 2"):
        E.trajectory_observability("paper", steps=1)


def test_velocity_link_bounds_the_speed_error_when_rolling():
    """Free rolling at 20 m/s from a 2 m/s wrong start: observable converges, paper's std keeps growing.
    The samples alternate by one quantum (0.01 rad/s, SPEC §4): the observable variant leaves a
    sample out that repeats the previous two exactly (a frozen sensor, estimators.guard)."""
    y = np.array([[0.0, 0.0, 0.0] + [20.0 / 0.33] * 4])
    dither = np.array([[0.0] * 3 + [0.01] * 4])
    stds = {}
    for variant in ("paper", "observable"):
        est = E.SquareRootEKF(variant=variant)
        est.reset(vx0=22.0, omega0=20.0 / 0.33, Fx0=0.0)
        hist = [est.step(np.zeros((1, 4)), y + dither * (k % 2), 0.0) for k in range(1000)]
        stds[variant] = [h["std"]["vx"][0] for h in hist]
        if variant == "observable":
            assert abs(hist[-1]["vx"][0] - 20.0) < 3 * stds[variant][-1] + 0.05
            assert abs(hist[-1]["slip"][0]).max() < 0.01
    assert stds["paper"][-1] > stds["paper"][499] > stds["paper"][100]
    assert stds["observable"][-1] < 0.5 and abs(stds["observable"][-1] - stds["observable"][499]) < 1e-3


@pytest.mark.slow
def test_float32_soak_matches_float64():
    """Test 4: 1e5 steps of the 13-state model in float32, forces in newtons (cond(P) ~ 1e9).

    The model is the estimator's, linearised once at a straight-braking point (r* = 0,
    δ = 0) and with the velocity link rows used as real measurements of the truth: the
    free-force own model with a moving r* is not stationary (the Euler rotation about a
    random-walk yaw rate grows without bound over 1000 s). The brake torque follows the
    true force moment, ``Tb = Rw Fx`` (a known input, as in the car), so that the wheel
    spins, integrators of ``Rw Fx - Tb``, stay near their start instead of random-walking
    to 1e4 rad/s, where float32 could not resolve them to the filter's std any more.
    Checks: valid factors at every
    step; float32 estimates within 0.5σ of float64 at every step (float32 round-off
    ~ 1e-7 relative, amplified by cond(S) ~ 3e4, stays ~1e-3 of σ); NEES time average inside
    the 95 % band of the mean of as many independent χ²(13) samples as the run's effective
    count (:func:`effective_count`, over 5,000 lags = 50 s, 100 force time constants: the NEES
    series stays correlated for thousands of steps, so the count keeps falling as lags are
    added, and a smaller count gives a wider band).
    """
    K = 100_000
    rng = np.random.default_rng(8)
    x0 = PRIOR_MEAN.copy()
    A, _, Bw, C, Dv, _ = (m[0] for m in E.linear_model(x0, np.zeros(4), np.zeros(7), 0.0))
    est = E.SquareRootEKF()
    S0 = np.diag(np.concatenate([STD0_MOTION, est.force_std]))
    xt = x0 + S0 @ rng.standard_normal(13)
    W, V = rng.standard_normal((K, 13)), rng.standard_normal((K, 13))
    X, Y, B = np.empty((K, 13)), np.empty((K, 13)), np.zeros((K, 13))
    for k in range(K):
        B[k, 3:7] = -est.dt * (est.params.Rw * xt[7:11]) / est.params.Iw  # b = B u for Tb = Rw Fx
        xt = A @ xt + B[k] + Bw @ W[k]
        X[k], Y[k] = xt, C @ xt + Dv @ V[k]
    runs = {}
    for dtype in (np.float64, np.float32):
        A_, Bw_, C_, Dv_ = (np.asarray(a, dtype) for a in (A, Bw, C, Dv))
        x, S = x0.astype(dtype), S0.astype(dtype)
        xs, sds, nees = np.empty((K, 13)), np.empty((K, 13)), np.empty(K)
        for k in range(K):
            x, S, _ = E.sqrt_step(x, S, A_, B[k].astype(dtype), Bw_, C_, Dv_, Y[k].astype(dtype))
            assert np.all(np.diag(S) > 0) and np.all(np.isfinite(S)) and not np.any(np.tril(S, -1))
            S64 = S.astype(np.float64)
            xs[k], sds[k] = x, np.sqrt(np.sum(S64 * S64, axis=1))
            z = np.linalg.solve(S64, X[k] - xs[k])
            nees[k] = z @ z
        runs[dtype] = (xs, sds, nees)
    (x64, sd64, nees64), (x32, _, nees32) = runs[np.float64], runs[np.float32]
    assert np.max(np.abs(x32 - x64) / sd64) < 0.5
    for nees in (nees64, nees32):
        lo, hi = chi2_band(13, effective_count(nees, 5000))
        assert lo < nees.mean() < hi, (nees.mean(), lo, hi)


def test_output_keys_shapes_and_signs():
    N = 3
    est = E.SquareRootEKF(num_vehicles=N)
    est.reset(vx0=20.0)
    # straight braking at 8 m/s^2 with 5 % slip; torque balances the wheel: Rw Fx - Iw dω/dt
    m, Rw, Iw = 1301.0, 0.33, 4.07
    torque = np.full((N, 4), Rw * m * 8.0 / 4 + Iw * 8.0 * 0.95 / Rw)
    for k in range(100):
        v = 20.0 - 8.0 * 0.01 * (k + 1)
        y = np.tile([-8.0, 0.0, 0.0] + [0.95 * v / Rw] * 4, (N, 1))
        out = est.step(torque, y, np.zeros(N))
    for key, shape in [("vx", (N,)), ("vy", (N,)), ("r", (N,)), ("omega", (N, 4)), ("Fx", (N, 4)), ("Fyf", (N,)),
                       ("Fyr", (N,)), ("slip", (N, 4))]:  # fmt: skip
        assert out[key].shape == shape and out["std"][key].shape == shape
        assert np.all(np.isfinite(out[key])) and np.all(out["std"][key] > 0)
    assert out["nis"].shape == (N,) and out["innovation"].shape == (N, 13)
    # braking: decelerating car, braked wheels slower than the road: Fx > 0 retarding, slip > 0
    assert np.all(out["Fx"] > 0) and np.all(out["slip"] > 0)
    # total braking force matches m * |ax| (the ax measurement) within a few std
    assert np.all(np.abs(out["Fx"].sum(axis=1) - 1301.0 * 8.0) < 0.05 * 1301.0 * 8.0)


def test_slip_definition_and_low_speed_regularisation():
    p = E.EstimatorParams()
    lam = E.slip([20.0, 20.0, 0.0, 0.1], 0.0, 0.0, [[18 / 0.33] * 4, [22 / 0.33] * 4, [0.0] * 4, [0.0] * 4], 0.0)
    np.testing.assert_allclose(lam[0], 0.1)  # 1 - Rω/V, braking
    np.testing.assert_allclose(lam[1], -1 + 20 / 22)  # -1 + V/(Rω), driving
    assert np.all(lam[2] == 0) and np.all(np.isfinite(lam))  # standstill
    np.testing.assert_allclose(lam[3], 0.1 / p.slip_v_min)  # below v_min: (V - Rω)/v_min


def test_bad_inputs_raise_value_error():
    with pytest.raises(ValueError, match="variant"):
        E.SquareRootEKF(variant="magic")
    for dt in (0.0, -0.01, float("nan"), 1.0, "0.01"):
        with pytest.raises(ValueError, match="dt"):
            E.SquareRootEKF(dt=dt)
    with pytest.raises(ValueError, match="num_vehicles"):
        E.SquareRootEKF(num_vehicles=0)
    with pytest.raises(ValueError, match="dtype"):
        E.SquareRootEKF(dtype=np.int32)
    with pytest.raises(ValueError, match=r"EstimatorParams\.m "):
        E.EstimatorParams(m=-1.0)
    with pytest.raises(ValueError, match=r"EstimatorParams\.tau_force "):
        E.EstimatorParams(tau_force=float("nan"))
    # a noise std whose square underflows in the dtype would make a factor's diagonal zero
    for name, value in (("sigma_ax", 1e-25), ("wheel_accel_noise", 1e-18)):
        tiny = E.EstimatorParams(**{name: value})
        with pytest.raises(ValueError, match=rf"EstimatorParams\.{name} must be at least .* float32"):
            E.SquareRootEKF(tiny, dtype=np.float32)
        E.SquareRootEKF(tiny, dtype=np.float64)  # representable there
    est = E.SquareRootEKF(num_vehicles=2)
    est.reset(vx0=20.0)
    good = (np.zeros((2, 4)), np.zeros((2, 7)), np.zeros(2))
    for i, (name, bad) in enumerate([("brake_torque", np.zeros((2, 3))), ("y", np.zeros((3, 7))),
                                     ("steer", np.zeros((2, 2)))]):  # fmt: skip
        args = list(good)
        args[i] = bad
        with pytest.raises(ValueError, match=name):
            est.step(*args)
    paper = E.SquareRootEKF(num_vehicles=2, variant="paper")  # the observable variant screens them instead
    paper.reset(vx0=20.0)
    x_before = paper.x
    for i, name in enumerate(("brake_torque", "y", "steer")):
        args = [a.copy() for a in good]
        args[i].flat[0] = np.nan
        with pytest.raises(ValueError, match=f"{name} contains NaN"):
            paper.step(*args)
    np.testing.assert_array_equal(paper.x, x_before)  # nothing updated on a rejected step
    with pytest.raises(ValueError, match="vx0"):
        est.reset(vx0=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="std0"):
        est.reset(vx0=20.0, std0=np.zeros(13))


def test_inputs_in_any_form_give_the_same_step():
    """Lists, a broadcast row, non-contiguous, read-only and Fortran-ordered views and float32 give
    what C-contiguous float64 arrays give, without compiling another version of the step, with
    and without ``out``."""
    N = 3
    Tb = np.full((N, 4), 700.0)
    y = np.tile([-6.0, 0.5, 0.02, 57.0, 57.5, 56.5, 57.0], (N, 1))
    steer = np.full(N, 0.01)
    wide = np.zeros((N, 12))
    wide[:, :4], wide[:, 4:11], wide[:, 11] = Tb, y, steer
    forms = [(Tb, y, steer), (Tb.tolist(), y.tolist(), steer.tolist()), (Tb[0], y[0], np.float64(0.01)),
             (wide[:, :4], wide[:, 4:11], wide[:, 11]), (Tb.astype(np.float32), y, steer),
             (np.broadcast_to(Tb[0], (N, 4)), np.asfortranarray(y), steer)]  # fmt: skip
    compiled = E.SquareRootEKF(num_vehicles=N)._step.signatures
    results = []
    for args in forms:
        est = E.SquareRootEKF(num_vehicles=N)
        est.reset(vx0=20.0)
        out = est.step(*args)
        results.append((est.x, out["vx"].copy()))
        est.reset(vx0=20.0)
        assert est.step(*args, out=out) is out
        results.append((est.x, out["vx"]))
    assert est._step.signatures == compiled
    for x, vx in results[1:]:
        np.testing.assert_array_equal(x, results[0][0])
        np.testing.assert_array_equal(vx, results[0][1])


def _lane_and_single_runs(dtype, N, K):
    """Outputs of K (<= 10) steps of a batch of N (lane blocks) and of N single-vehicle filters (one at a time).

    Braking in a turn with per-vehicle speeds, torques, steer and measurements; every third
    vehicle's fr torque holds its wheel, so that the blocks mix held and turning wheels.
    """
    rng = np.random.default_rng(11)
    vx0, r0 = 20.0 + 3.0 * rng.standard_normal(N), 0.1 * rng.standard_normal(N)
    Tb = 700.0 + 200.0 * rng.standard_normal((10, N, 4))
    Tb[:, ::3, 1] = 5000.0
    steer = 0.05 * rng.standard_normal(N)
    y = np.array([-6.0, 2.0, 0.1, 58.0, 59.0, 57.0, 58.5]) + 0.3 * rng.standard_normal((10, N, 7))
    batch = E.SquareRootEKF(num_vehicles=N, dtype=dtype)
    batch.reset(vx0=vx0, r0=r0)
    singles = [E.SquareRootEKF(dtype=dtype) for _ in range(N)]
    for v, est in enumerate(singles):
        est.reset(vx0=vx0[v], r0=r0[v])
    lane, single = [], []
    for k in range(K):
        lane.append(batch.step(Tb[k], y[k], steer))
        outs = [est.step(Tb[k, v:v + 1], y[k, v:v + 1], steer[v:v + 1]) for v, est in enumerate(singles)]
        single.append({key: np.concatenate([o[key] for o in outs]) for key in ("vx", "Fx", "nis", "slip")})
        single[-1]["std"] = {key: np.concatenate([o["std"][key] for o in outs]) for key in ("vx", "Fx", "slip")}
    return lane, single, np.concatenate([est.S for est in singles]), batch.S


def _worst_relative(lane, single):
    """Largest difference over steps, vehicles and the compared outputs, relative to each output's magnitude."""
    worst = 0.0
    for a, b in zip(lane, single):
        for key in ("vx", "Fx", "nis", "slip"):
            worst = max(worst, np.max(np.abs(a[key] - b[key])) / np.max(np.abs(b[key])))
            if key != "nis":
                worst = max(worst, np.max(np.abs(a["std"][key] - b["std"][key]) / b["std"][key]))
    return worst


def test_lane_blocks_equal_one_vehicle_at_a_time():
    """Batches step in lane blocks (estimators.lanes): the same results as the one-vehicle kernel.

    N is not a multiple of the block, so the last block is partial. float64: equal to round-off
    (1e-10 relative, the kernels sum in different orders). float32: both kernels round
    differently, so the bound is the float32 round-off of the step itself, the float32
    one-vehicle kernel's distance from float64, with a factor 3 for the two roundings.
    """
    N = E.lanes.LANES + 13
    lane, single, S_single, S_lane = _lane_and_single_runs(np.float64, N, 10)
    assert _worst_relative(lane, single) < 1e-10
    np.testing.assert_allclose(S_lane, S_single, rtol=0, atol=1e-10 * np.abs(S_single).max())
    assert not np.any(np.tril(S_lane, -1)) and np.all(np.diagonal(S_lane, axis1=1, axis2=2) > 0)
    lane32, single32, _, S32 = _lane_and_single_runs(np.float32, N, 3)
    roundoff = _worst_relative(single32, single[:3])
    assert 0 < _worst_relative(lane32, single32) < 3 * roundoff
    assert S32.dtype == np.float32 and np.all(np.diagonal(S32, axis1=1, axis2=2) > 0)
