"""Baselines (filterpy EKF/UKF, reference velocity), the flop counter and the bench."""

import re
import warnings

import numpy as np
import pytest

import estimators as E
from estimators import bench, flops
from estimators.base import STD0_MOTION

FILTERS = (E.SquareRootEKF, E.FilterpyEKF, E.FilterpyUKF)


def own_data(N=2, K=60, seed=5):
    est = E.SquareRootEKF(variant="paper")
    std0 = np.tile(np.concatenate([STD0_MOTION, est.force_std]) * 0.2, (N, 1))
    mean = np.tile([20.0, 0, 0, 60.6, 60.6, 60.6, 60.6, 1500, 1500, 1000, 1000, 0, 0], (N, 1))
    return E.simulate_model(mean, std0, K, np.full((N, 4), 500.0), np.zeros(N), seed=seed)


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
def test_filters_agree_on_the_paper_model():
    """Same model and tuning: on mildly nonlinear own-model data the three filters track alike.

    The EKF/UKF differ from the SR-EKF only by the yaw-rate Jacobian columns (EKF) and the
    unscented transform (UKF) of ``r vy``/``r vx``; the force estimates are set by the same
    linear measurement model, so they agree to a small fraction of their std.
    """
    X, Y = own_data()
    outs = {}
    for cls in FILTERS:
        est = cls(variant="paper", num_vehicles=2)
        est.reset(vx0=20.0, omega0=60.6, Fx0=[1500, 1500, 1000, 1000])
        for k in range(Y.shape[0]):
            outs[cls] = est.step(np.full((2, 4), 500.0), Y[k], np.zeros(2))
    ref = outs[E.SquareRootEKF]
    for cls in FILTERS[1:]:
        for key in ("Fx", "omega", "r", "Fyf", "Fyr"):
            assert np.all(np.abs(outs[cls][key] - ref[key]) < 0.1 * ref["std"][key]), (cls, key)
        assert np.allclose(outs[cls]["std"]["Fx"], ref["std"]["Fx"], rtol=0.05)


@pytest.mark.parametrize("cls", [E.FilterpyEKF, E.FilterpyUKF, E.ReferenceVelocity])
def test_baseline_interface(cls):
    est = cls(num_vehicles=3)
    est.reset(vx0=20.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = est.step(np.full((3, 4), 300.0), np.tile([-2.0, 0, 0, 59.0, 59.0, 59.0, 59.0], (3, 1)), np.zeros(3))
    for key, shape in [("vx", (3,)), ("omega", (3, 4)), ("Fx", (3, 4)), ("Fyf", (3,)), ("slip", (3, 4))]:
        assert out[key].shape == shape and out["std"][key].shape == shape and np.all(np.isfinite(out[key]))
    with pytest.raises(ValueError, match="y contains NaN"):
        est.step(np.zeros((3, 4)), np.full((3, 7), np.nan), np.zeros(3))
    with pytest.raises(ValueError, match="brake_torque"):
        est.step(np.zeros((3, 5)), np.zeros((3, 7)), np.zeros(3))


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
@pytest.mark.parametrize("cls,N", [(E.SquareRootEKF, 3), (E.SquareRootEKF, 16), (E.FilterpyEKF, 3),
                                   (E.ReferenceVelocity, 3)])  # fmt: skip
def test_results_are_the_state_in_contiguous_arrays_of_their_own(cls, N):
    """Every value of the result is C-contiguous and survives later steps; the SR-EKF's values are
    its state (order of ``STATE_NAMES``) and the square roots of the diagonal of P."""
    est = cls(num_vehicles=N)
    est.reset(vx0=20.0 + np.arange(N), r0=0.05)
    Tb, y = np.full((N, 4), 600.0), np.tile([-5.0, 1.0, 0.05, 58.0, 59.0, 57.0, 58.5], (N, 1))
    first = est.step(Tb, y, np.full(N, 0.02))
    kept = {k: (v.copy() if k != "std" else {s: a.copy() for s, a in v.items()}) for k, v in first.items()}
    for key, value in list(first.items()) + [("std " + k, v) for k, v in first["std"].items()]:
        assert key == "std" or value.flags.c_contiguous, key
    if cls is E.SquareRootEKF:
        x, std = est.x, np.sqrt(np.diagonal(est.P, axis1=1, axis2=2))
        for key, cols in [("vx", 0), ("vy", 1), ("r", 2), ("omega", slice(3, 7)), ("Fx", slice(7, 11)),
                          ("Fyf", 11), ("Fyr", 12)]:  # fmt: skip
            np.testing.assert_allclose(first[key], x[:, cols], rtol=1e-12, err_msg=key)
            np.testing.assert_allclose(first["std"][key], std[:, cols], rtol=1e-10, err_msg=key)
    est.step(Tb * 2.0, y * 0.9, np.zeros(N))
    for key, value in kept.items():
        if key == "std":
            for s in value:
                np.testing.assert_array_equal(first["std"][s], value[s])
        else:
            np.testing.assert_array_equal(first[key], value)


def _flat(out):
    """Every array of a result dict, keyed by name (std entries as ``std <name>``)."""
    return {**{k: v for k, v in out.items() if k != "std"}, **{"std " + k: v for k, v in out["std"].items()}}


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
@pytest.mark.parametrize("cls,N", [(E.SquareRootEKF, 1), (E.SquareRootEKF, 16), (E.FilterpyEKF, 2),
                                   (E.FilterpyUKF, 2), (E.ReferenceVelocity, 2)])  # fmt: skip
def test_step_with_out_overwrites_that_dict_with_what_a_new_dict_would_hold(cls, N):
    """``step(..., out=d)`` returns ``d`` itself, holding exactly what a step without ``out``
    gives; other dicts keep their values."""
    fresh, into = cls(num_vehicles=N), cls(num_vehicles=N)
    Tb, y = np.full((N, 4), 600.0), np.tile([-5.0, 1.0, 0.05, 58.0, 59.0, 57.0, 58.5], (N, 1))
    for est in (fresh, into):
        est.reset(vx0=20.0 + np.arange(N))
    out = into.step(Tb, y, np.full(N, 0.02))
    other = fresh.step(Tb, y, np.full(N, 0.02))
    kept = {k: v.copy() for k, v in _flat(other).items()}
    for k in range(3):
        ref = fresh.step(Tb * (1 + k), y * (1 - 0.05 * k), np.zeros(N))
        assert into.step(Tb * (1 + k), y * (1 - 0.05 * k), np.zeros(N), out=out) is out
        for key, value in _flat(ref).items():
            np.testing.assert_array_equal(value, _flat(out)[key], err_msg=key)
    for key, value in _flat(other).items():
        np.testing.assert_array_equal(value, kept[key], err_msg=key)


def _assert_out_error(step, out, what):
    with pytest.raises(ValueError) as error:
        step(out=out)
    assert re.search(r"out must be a dict returned by step\(\).*\(2, 13\)", str(error.value)), what


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
@pytest.mark.parametrize("cls", [E.SquareRootEKF, E.FilterpyEKF])
def test_step_rejects_an_out_that_no_such_step_returned(cls):
    est, twin = cls(num_vehicles=2), cls(num_vehicles=2)  # the twin is given no bad out
    for e in (est, twin):
        e.reset(vx0=20.0)
    args = np.full((2, 4), 600.0), np.tile([-5.0, 1.0, 0.05, 58.0, 59.0, 57.0, 58.5], (2, 1)), np.zeros(2)
    out = est.step(*args)
    popped = dict(out)
    popped.pop("innovation")
    read_only = est.step(*args)
    read_only["vx"].base.flags.writeable = False
    bad = {"another N": E.SquareRootEKF(num_vehicles=3).step(np.zeros((3, 4)), np.zeros((3, 7)), np.zeros(3)),
           "another variant": E.SquareRootEKF(num_vehicles=2, variant="paper").step(*args),
           "no covariance": E.ReferenceVelocity(num_vehicles=2).step(*args),
           "copies": {k: (v.copy() if k != "std" else v) for k, v in out.items()}, "no innovation": popped,
           "read-only": read_only, "a list": [out]}  # fmt: skip
    for what, value in bad.items():
        _assert_out_error(lambda **kw: est.step(*args, **kw), value, what)
    twin.step(*args)
    twin.step(*args)
    assert est.step(*args, out=out) is out
    np.testing.assert_array_equal(out["vx"], twin.step(*args)["vx"])  # nothing updated by the rejected steps


@pytest.mark.parametrize("N", [2, 16])
def test_step_rejects_an_out_whose_arrays_changed_since_it_was_given(N):
    """A dict's arrays are checked when it is first given and by the kernel every step after:
    one reshaped or made read-only in place is rejected, nothing written out of its bounds."""
    est = E.SquareRootEKF(num_vehicles=N)
    est.reset(vx0=20.0)
    args = np.full((N, 4), 600.0), np.tile([-5.0, 1.0, 0.05, 58.0, 59.0, 57.0, 58.5], (N, 1)), np.zeros(N)
    changes = {"scalars reshaped": lambda o: setattr(o["vx"].base, "shape", (1, 11 * N)),
               "innovation reshaped": lambda o: setattr(o["innovation"], "shape", (13 * N, 1)),
               "vectors read-only": lambda o: setattr(o["Fx"].base.flags, "writeable", False)}  # fmt: skip
    for what, change in changes.items():
        out = est.step(*args, out=est.step(*args))
        x_before = est.x
        change(out)
        with pytest.raises(ValueError, match=r"out must be a dict returned by step\(\)") as error:
            est.step(*args, out=out)
        assert f"({N}, 13)" in str(error.value), what
        np.testing.assert_array_equal(est.x, x_before, err_msg=what)


def _reference_velocity_in_numpy(est, Tb, y, steer, state):
    """ReferenceVelocity's step written with numpy on the batch: vx, Fx, Fyf, Fyr, slip; ``state``
    is ``[vx, previous omega, previous r, has previous]``, updated."""
    p, T = est.params, est.dt
    vx, prev_w, prev_r, has = state
    r, w = y[:, 2], y[:, 3:7]
    c, s = np.cos(steer), np.sin(steer)
    speeds = np.stack([(p.Rw * w[:, 0] - p.Lf * r * s) / c + p.Tf * r, (p.Rw * w[:, 1] - p.Lf * r * s) / c - p.Tf * r,
                       p.Rw * w[:, 2] + p.Tr * r, p.Rw * w[:, 3] - p.Tr * r], axis=1)  # fmt: skip
    vx = np.clip(speeds.max(axis=1), vx - est.decel_limit * T, vx + est.accel_limit * T)
    dw = np.where(has[:, None], (w - prev_w) / T, 0.0)
    dr = np.where(has, (r - prev_r) / T, 0.0)
    state[:] = vx, w.copy(), r.copy(), np.ones_like(has)
    L = p.Lf + p.Lr
    return {"vx": vx, "Fx": (Tb + p.Iw * dw) / p.Rw, "Fyf": (p.Lr * p.m * y[:, 1] + p.Iz * dr) / (L * c),
            "Fyr": (p.Lf * p.m * y[:, 1] - p.Iz * dr) / L, "slip": E.slip(vx, 0.0, r, w, steer, p)}  # fmt: skip


def test_reference_velocity_equals_its_formulas_written_in_numpy():
    """The compiled step against the same formulas on the batch, through braking, release,
    steering, both slope limits and a reset of some vehicles (whose first step has no
    finite differences)."""
    N = 5
    rng = np.random.default_rng(3)
    est = E.ReferenceVelocity(num_vehicles=N, decel_limit=4.0, accel_limit=1.0)
    vx0 = 20.0 + rng.standard_normal(N)
    est.reset(vx0=vx0)
    state = [vx0, np.zeros((N, 4)), np.zeros(N), np.zeros(N, dtype=bool)]
    wheels = 20.0 / 0.33 + np.cumsum(rng.normal(-0.5, 1.5, (40, N, 4)), axis=0)  # falls and jumps: both limits
    for k in range(40):
        if k == 20:
            est.reset(vx0=[15.0, 16.0], indices=np.array([1, 3]))
            state[0][[1, 3]], state[3][[1, 3]] = [15.0, 16.0], False
        Tb = np.abs(rng.normal(800.0, 300.0, (N, 4)))
        y = np.column_stack([rng.normal(-5.0, 1.0, N), rng.normal(0.0, 2.0, N), rng.normal(0.0, 0.1, N), wheels[k]])
        steer = rng.normal(0.0, 0.05, N)
        out, ref = est.step(Tb, y, steer), _reference_velocity_in_numpy(est, Tb, y, steer, state)
        for key, value in ref.items():
            np.testing.assert_allclose(out[key], value, rtol=1e-13, atol=1e-9, err_msg=f"{key}, step {k}")
    assert est.step(Tb, y, steer, out=out) is out


def test_reference_velocity_follows_fastest_wheel_with_limited_slope():
    est = E.ReferenceVelocity(num_vehicles=1)
    est.reset(vx0=20.0)
    rolling = est.step(np.zeros((1, 4)), [[0, 0, 0] + [19.9 / 0.33] * 4], 0.0)
    assert rolling["vx"][0] == pytest.approx(19.9)
    locked = [est.step(np.full((1, 4), 2000.0), [[-9.0, 0, 0, 0, 0, 0, 0]], 0.0)["vx"][0] for _ in range(10)]
    np.testing.assert_allclose(np.diff(locked), -1.2 * 9.81 * 0.01)  # falls at mu_max g, not to the wheels
    assert np.all(np.isnan(rolling["std"]["vx"]))


def test_flop_counts():
    """Literal form within 2 % of the paper's 38,569 (dense Householder, q = 13 noise columns);
    structured at most the 25,000 target."""
    literal = flops.count_sqrt_step("literal")
    structured = flops.count_sqrt_step("structured")
    assert abs(literal["total"] - flops.PAPER_FLOPS) < 0.02 * flops.PAPER_FLOPS
    assert structured["total"] <= flops.STRUCTURED_TARGET
    assert structured["sqrt"] == 26 and literal["sqrt"] == 33  # one per reflector: 13 + 13 and 20 + 13
    table = flops.markdown(flops.table())
    assert "38,569" in table and table.count("\n") == 9
    assert "filterpy EKF (formula), observable measurements (p=13) |  |  |  |  |  | 47,879 |" in table


def test_flop_counter_runs_the_compiled_code_path():
    """The uncompiled kernels used for counting give the compiled results."""
    rng = np.random.default_rng(0)
    n, p = 13, 7
    args = [rng.standard_normal(n), np.eye(n), np.eye(n) + 0.01 * rng.standard_normal((n, n)),
            rng.standard_normal(n), np.eye(n) * 0.1, rng.standard_normal((p, n)), np.eye(p), rng.standard_normal(p)]
    for form, code in flops.linalg.FORMS.items():
        x1, S1 = np.empty(n), np.empty((n, n))
        nis = flops._KERNELS["step_one"](code, n, *[a.copy() for a in args], x1, S1, flops._KERNELS["workspace"](n, p, n, np.float64))
        ref = E.sqrt_step(*args, form=form)
        np.testing.assert_allclose(x1, ref[0], rtol=1e-12, atol=1e-12)
        assert nis == pytest.approx(ref[2], rel=1e-12)


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
def test_bench_runs_and_prints_a_table():
    rows = bench.run(repeats=1)
    assert {r["estimator"] for r in rows} == {"SquareRootEKF", "FilterpyEKF", "FilterpyUKF", "ReferenceVelocity"}
    assert all(0 < r["fastest_us"] <= r["us_per_vehicle_step"] for r in rows)
    assert {(r["N"], r["dtype"]) for r in rows if r["results"] == "into out"} == {(1, "float64"), (1, "float32")}
    table = bench.markdown(rows)
    assert table.count("\n") == len(rows) + 4 and "≥ 15×" in table and "≥ 100×" in table
    ratios = bench.ratios(rows)
    assert [(q["N"], q["target"]) for q in ratios] == [(1, 15.0), (1024, 100.0)]
    for q in ratios:
        assert q["ratio"] == pytest.approx(q["filterpy_us"] / q["us"]) and q["met"] == (q["ratio"] >= q["target"])
        assert ("met" if q["met"] else "NOT met") in table
    parts = bench.split(repeats=1, steps=3)
    assert len(parts) == 6 and all(0 < r["us"] < np.inf for r in parts)
    assert bench.split_markdown(parts).count("\n") == len(parts) + 1
