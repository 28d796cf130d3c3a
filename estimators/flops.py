"""Instrumented floating-point operation counts of one estimator step.

Method. The compiled kernels are plain Python loops; here the very same source (each numba
function's ``py_func``, re-linked so that nested kernels call each other uncompiled) runs
on object arrays of :class:`Flop` scalars, which count every operation they take part in.
The counts are therefore those of the implementation, branch for branch, not of a formula.

Counting rules:

* ``+ - * /`` between two numbers, at least one of them data (state, covariance, input or
  measurement dependent): 1 flop each. ``sqrt`` and ``cos``/``sin`` are counted apart
  (``sqrt``, ``trig``) and included in ``total``.
* Not counted: sign changes, ``abs``, comparisons, ``max``/``min``, copies and stores, and
  arithmetic between parameters alone (constants that a compiler or a set-up step folds).
* Structural zeros are counted wherever the code operates on them: the ``literal`` form is
  dense as the paper writes it; the ``structured`` form skips what its loops skip.

The filterpy baselines run their own numpy code, which cannot take counting scalars through
LAPACK; their counts are explicit per-stage formulas of the operations that code performs
(dense ``m×k @ k×n`` = ``mn(2k-1)`` flops, LU inverse of ``p×p`` = ``2p³``, Cholesky of
``n×n`` = ``n³/3`` plus ``n`` sqrt), documented in :func:`filterpy_ekf_flops` and
:func:`filterpy_ukf_flops`.
"""

from __future__ import annotations

import types

import numpy as np

from . import guard, kinematics, linalg, model, outputs, srekf
from .params import EstimatorParams

PAPER_FLOPS = 38_569
STRUCTURED_TARGET = 25_000


class Flop:
    """A float that counts the arithmetic it takes part in (class-level tallies)."""

    __slots__ = ("v",)
    counts = {"add": 0, "mul": 0, "div": 0, "sqrt": 0, "trig": 0}

    def __init__(self, v):
        self.v = float(v)

    @classmethod
    def reset(cls) -> None:
        for k in cls.counts:
            cls.counts[k] = 0

    @classmethod
    def _op(cls, kind, value):
        cls.counts[kind] += 1
        return Flop(value)

    def __add__(self, o):
        return self._op("add", self.v + _val(o))

    __radd__ = __add__

    def __sub__(self, o):
        return self._op("add", self.v - _val(o))

    def __rsub__(self, o):
        return self._op("add", _val(o) - self.v)

    def __mul__(self, o):
        return self._op("mul", self.v * _val(o))

    __rmul__ = __mul__

    def __truediv__(self, o):
        return self._op("div", self.v / _val(o))

    def __rtruediv__(self, o):
        return self._op("div", _val(o) / self.v)

    def __pow__(self, k):
        if k != 2:
            raise NotImplementedError("only squares are used")
        return self._op("mul", self.v * self.v)

    def __neg__(self):
        return Flop(-self.v)

    def __abs__(self):
        return Flop(abs(self.v))

    def __float__(self):
        return self.v

    def sqrt(self):
        return self._op("sqrt", np.sqrt(self.v))

    def cos(self):
        return self._op("trig", np.cos(self.v))

    def sin(self):
        return self._op("trig", np.sin(self.v))

    def __lt__(self, o):
        return self.v < _val(o)

    def __le__(self, o):
        return self.v <= _val(o)

    def __gt__(self, o):
        return self.v > _val(o)

    def __ge__(self, o):
        return self.v >= _val(o)

    def __eq__(self, o):
        return self.v == _val(o)

    def __ne__(self, o):
        return self.v != _val(o)

    __hash__ = None


def _val(o):
    return o.v if isinstance(o, Flop) else o


def _pure(modules) -> dict:
    """Uncompiled copies of every kernel in ``modules``, linked to each other."""
    scopes = {m.__name__: dict(vars(m)) for m in modules}
    pure = {}
    for scope in scopes.values():
        for name, obj in list(scope.items()):
            if callable(getattr(obj, "py_func", None)) and obj.py_func.__module__ in scopes:  # a numba dispatcher
                f = obj.py_func
                key = (f.__module__, f.__name__)
                if key not in pure:
                    pure[key] = types.FunctionType(f.__code__, scopes[f.__module__], f.__name__, f.__defaults__,
                                                   f.__closure__)  # fmt: skip
                scope[name] = pure[key]
    return {k[1]: v for k, v in pure.items()}


_KERNELS = _pure([guard, kinematics, linalg, model, srekf])


def _counting(a) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    out = np.empty(a.shape, dtype=object)
    out.ravel()[:] = [Flop(v) for v in a.ravel()]
    return out


def _tally() -> dict:
    c = dict(Flop.counts)
    c["total"] = sum(c.values())
    return c


def _example(variant: str, params: EstimatorParams, dt: float):
    """A braking-in-a-turn operating point after 100 steps (dense factor): (X, S, Tb, y, steer)."""
    est = srekf.SquareRootEKF(params, variant=variant, dt=dt)
    est.reset(vx0=20.0, r0=0.1, vy0=0.2)
    Tb = np.full((1, 4), 700.0)
    y = np.array([[-6.0, 2.0, 0.1, 58.0, 59.0, 57.0, 58.5]])
    for k in range(100):  # the observable variant leaves out repeated samples (estimators.guard): vary them
        est.step(Tb, y if variant == "paper" else y + 0.01 * (k % 3), 0.05)
    return est.x.astype(np.float64), est.S.astype(np.float64), Tb, y, np.array([0.05])


def count_sqrt_step(form: str, variant: str = "paper", params: EstimatorParams | None = None,
                    dt: float = 0.01) -> dict:  # fmt: skip
    """Flops of one :func:`estimators.sqrt_step` of the vehicle model (filter core only)."""
    params = params or EstimatorParams()
    X, S, Tb, y, steer = _example(variant, params, dt)
    mats = model.linear_model(X, Tb, y, steer, params, dt, variant)
    A, b, Bw, C, Dv, yv = (_counting(m[0]) for m in mats)
    n, p, q = 13, yv.shape[0], Bw.shape[1]
    ws = _KERNELS["workspace"](n, p, q, object)
    Flop.reset()
    _KERNELS["step_one"](linalg.FORMS[form], n, _counting(X[0]), _counting(S[0]), A, b, Bw, C, Dv, yv,
                         np.empty(n, object), np.empty((n, n), object), ws)  # fmt: skip
    return _tally()


def count_srekf_step(variant: str = "observable", params: EstimatorParams | None = None, dt: float = 0.01) -> dict:
    """Flops of one full :meth:`SquareRootEKF.step` of one vehicle: model build, filter, outputs."""
    params = params or EstimatorParams()
    X, S, Tb, y, steer = _example(variant, params, dt)
    p = model.VARIANTS[variant]
    Xc, Sc = _counting(X), _counting(S)
    res = tuple(a.astype(object) for a in outputs.empty(1, p))
    prm, buf = params.packed(dt).tolist(), np.zeros((1, srekf.scratch_size(p)), object)
    _KERNELS["_set_up_models"](buf, prm, p, False)  # once per estimator, not counted
    G = np.zeros((1, guard.WIDTH))  # the guard's row (estimators.guard), its counters' arithmetic counted too
    guard.reset_rows(G, np.arange(1))
    G = _counting(G)
    Flop.reset()
    _KERNELS["_run_range"](0, 1, Xc, Sc, G, _counting(Tb), _counting(y), _counting(steer), prm, p, res, buf[0],
                           np.zeros(srekf.REPORT_ROWS + 1, object))  # fmt: skip
    return _tally()


def _dense(m: int, k: int, n: int) -> int:
    return m * n * (2 * k - 1)


def filterpy_ekf_flops(n: int = 13, p: int = 7) -> int:
    """``ExtendedKalmanFilter.predict(); update()`` as filterpy 2.0 codes them.

    predict: ``x = f(x)`` (model: ``A x + b``, 2n² flops), ``P = F P Fᵀ + Q``.
    update: ``PHT = P Hᵀ``, ``S = H PHT + R``, ``SI = inv(S)``, ``K = PHT SI``,
    ``y = z - Hx``, ``x += K y``, Joseph ``P = (I-KH) P (I-KH)ᵀ + K R Kᵀ``.
    """
    predict = 2 * n * n + 2 * _dense(n, n, n) + n * n
    update = (_dense(n, n, p) + _dense(p, n, p) + p * p + 2 * p**3 + _dense(n, p, p) + 2 * n * p + p + 2 * n
              + _dense(n, p, n) + n + 2 * _dense(n, n, n) + _dense(n, p, p) + _dense(n, p, n) + n * n)  # fmt: skip
    return predict + update


def filterpy_ukf_flops(n: int = 13, p: int = 7) -> int:
    """``UnscentedKalmanFilter.predict(); update()`` (Merwe points, 2n+1 sigma points) as filterpy 2.0 codes them.

    predict: Cholesky of ``(λ+n) P`` and ``2n`` point offsets, ``f`` at every point (2n²
    each), unscented transform (weighted mean, ``2n+1`` outer products), then the sigma
    points are redrawn (second Cholesky). update: ``h`` at every point (``2pn``), transform
    in measurement space, cross covariance, ``SI = inv(S)``, ``K``, ``x``, ``P -= K S Kᵀ``.
    """
    s = 2 * n + 1
    points = n * n + n**3 // 3 + n + 2 * n * n
    ut = lambda d: 2 * s * d + s * (d + 2 * d * d) + d * d  # noqa: E731 - mean, residuals + weighted outer products
    predict = 2 * points + s * 2 * n * n + ut(n)
    update = s * 2 * p * n + ut(p) + s * (n + p + 2 * n * p) + 2 * p**3 + _dense(n, p, p) + 2 * n * p + p \
        + _dense(n, p, p) + _dense(n, p, n) + n * n
    return predict + update


def table(params: EstimatorParams | None = None) -> list[dict]:
    """Counted flops per step of every estimator, with the paper's figure and the target."""
    rows = []
    for form in ("literal", "structured"):
        c = count_sqrt_step(form, "paper", params)
        ref = PAPER_FLOPS if form == "literal" else STRUCTURED_TARGET
        rows.append({"estimator": f"sqrt_step {form}, paper measurements (n=13, p=7, q=13)", **c,
                     "reference": ref})  # fmt: skip
    for variant in ("paper", "observable"):
        c = count_srekf_step(variant, params)
        rows.append({"estimator": f"SquareRootEKF.step {variant} (build + filter + outputs)", **c, "reference": None})
    for name, f in (("filterpy EKF (formula)", filterpy_ekf_flops), ("filterpy UKF (formula)", filterpy_ukf_flops)):
        for variant, p in model.VARIANTS.items():
            rows.append({"estimator": f"{name}, {variant} measurements (p={p})", "add": None, "mul": None,
                         "div": None, "sqrt": None, "trig": None, "total": f(p=p), "reference": None})  # fmt: skip
    return rows


def markdown(rows: list[dict]) -> str:
    """The flop table as Markdown."""
    head = "| estimator | add/sub | mul | div | sqrt | trig | total | reference |\n|---|---:|---:|---:|---:|---:|---:|---:|"
    fmt = lambda v: "" if v is None else f"{v:,}"  # noqa: E731
    lines = [head] + [
        f"| {r['estimator']} | {fmt(r['add'])} | {fmt(r['mul'])} | {fmt(r['div'])} | {fmt(r['sqrt'])} | "
        f"{fmt(r['trig'])} | {fmt(r['total'])} | {fmt(r['reference'])} |"
        for r in rows
    ]
    return "\n".join(lines)
