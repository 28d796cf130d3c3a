"""Baseline estimators with the SR-EKF's model, tuning and interface.

* :class:`FilterpyEKF`: conventional EKF, ``filterpy.kalman.ExtendedKalmanFilter``.
* :class:`FilterpyUKF`: unscented filter, ``filterpy.kalman.UnscentedKalmanFilter``.
* :class:`ReferenceVelocity`: the industrial wheel-speed reference-velocity heuristic.

The filters use the nonlinear Euler transition of the 7-DOF model (the ``r vy`` and
``-r vx`` terms with the state's own yaw rate) and the measurement matrix of
:func:`estimators.model.linear_model` (linear, with the velocity link frozen at the prior as
in the SR-EKF). The EKF's Jacobian includes the yaw-rate columns that the paper's
linearisation drops. The filterpy objects run one per vehicle (a Python loop).

filterpy issues handled (research/estimation.md §2.3): ``EKF.predict_update`` linearises H
before the prediction (#271), so ``predict()`` and ``update()`` are called separately with
``predict_x`` overridden for the nonlinear transition and ``F`` set to its Jacobian first;
the UKF's ``P - K S Kᵀ`` update can lose symmetry/definiteness (#62, #218, #296), so ``P``
is symmetrised after every update and the sigma-point square root falls back to an
eigenvalue-clipped factor when Cholesky fails.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from numba import njit

from . import outputs
from .base import BatchEstimator
from .kinematics import heading_speed, slip_ratio
from .model import N_STATE, linear_model
from .params import IDX, EstimatorParams
from .srekf import REPORT_ROWS, _report

_T, _Lf, _Lr, _Tf, _Tr, _Rw = IDX["dt"], IDX["Lf"], IDX["Lr"], IDX["Tf"], IDX["Tr"], IDX["Rw"]
_m, _Iz, _Iw, _vmin = IDX["m"], IDX["Iz"], IDX["Iw"], IDX["slip_v_min"]


def upper_factor(P: np.ndarray) -> np.ndarray:
    """Upper-triangular ``U`` with ``U Uᵀ = P`` (reversed Cholesky), for the shared output code."""
    J = slice(None, None, -1)
    return np.linalg.cholesky(P[J, J])[J, J]


def _robust_sqrt(P: np.ndarray) -> np.ndarray:
    """Upper Cholesky factor ``Uᵀ U = P`` (filterpy's convention), eigenvalue-clipped if P is not PD."""
    P = 0.5 * (P + P.T)
    try:
        return sla.cholesky(P)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(P)
        w = np.maximum(w, 1e-12 * max(w.max(), 1e-300))
        return sla.cholesky((V * w) @ V.T)


class _FilterpyBaseline(BatchEstimator):
    """Shared per-vehicle loop: model matrices, transition, outputs."""

    def __init__(self, params: EstimatorParams | None = None, variant: str = "observable", dt: float = 0.01,
                 num_vehicles: int = 1):  # fmt: skip
        super().__init__(params, variant, dt, num_vehicles)
        self._report_scratch = np.zeros((REPORT_ROWS, 1))
        self.reset()

    def _transition(self, A0, b):
        """``f(x) = A(r=x[2]) x + b``: the Euler step with the state's own yaw rate."""
        T = self.dt

        def f(x, *_args, **_kwargs):
            out = A0 @ x + b
            out[0] += T * x[2] * x[1]
            out[1] -= T * x[2] * x[0]
            return out

        return f

    def step(self, brake_torque, y, steer, out: dict | None = None) -> dict:
        """Advance every vehicle by one period; arguments and result as :meth:`estimators.SquareRootEKF.step`."""
        Tb, Y, d = self._inputs(brake_torque, y, steer)
        res = self._results(out)
        for v, f in enumerate(self._filters):
            x = self._x_of(f)
            A, b, Bw, C, Dv, yv = (m[0] for m in linear_model(x[None], Tb[v], Y[v], d[v], self.params, self.dt,
                                                             self.variant))  # fmt: skip
            A0 = A.copy()
            A0[0, 1] = A0[1, 0] = 0.0
            xp, x1, P1, nis = self._filter_step(f, self._transition(A0, b), A0, Bw @ Bw.T, C, Dv @ Dv.T, yv)
            _report(v, 1, x1[:, None], upper_factor(P1)[:, :, None], Y, d, self._prm, (yv - C @ xp)[:, None],
                    np.array([nis]), res, self._report_scratch)
        return outputs.as_dicts(*res) if out is None else out


class FilterpyEKF(_FilterpyBaseline):
    """Conventional EKF (Joseph-form update) on ``filterpy.kalman.ExtendedKalmanFilter``."""

    def _set_prior(self, X, std, idx):
        from filterpy import kalman  # imported on first use: with scipy.stats, 0.8 s

        if not hasattr(self, "_filters"):
            self._filters = [None] * self.num_vehicles
        for j, v in enumerate(idx):
            f = kalman.ExtendedKalmanFilter(dim_x=N_STATE, dim_z=self.n_meas)
            f.x = X[j].reshape(-1, 1).copy()
            f.P = np.diag(std[j] ** 2)
            self._filters[v] = f

    @staticmethod
    def _x_of(f):
        return f.x.ravel().copy()

    def _filter_step(self, f, fx, A0, Q, C, R, y):
        T = self.dt
        F = A0.copy()
        x = f.x.ravel()
        F[0, 1] += T * x[2]
        F[1, 0] -= T * x[2]
        F[0, 2] += T * x[1]
        F[1, 2] -= T * x[0]
        f.F, f.Q = F, Q
        f.predict_x = lambda u=0: setattr(f, "x", fx(f.x.ravel()).reshape(-1, 1))
        f.predict()
        xp = f.x.ravel().copy()
        f.update(y.reshape(-1, 1), HJacobian=lambda _x: C, Hx=lambda s: C @ s, R=R)
        nis = float(f.y.ravel() @ f.SI @ f.y.ravel())
        return xp, f.x.ravel().copy(), f.P, nis


class FilterpyUKF(_FilterpyBaseline):
    """Unscented filter on ``filterpy.kalman.UnscentedKalmanFilter`` (Merwe points, α = 1, β = 2, κ = 0).

    α = 1 keeps all sigma-point weights non-negative except none (λ = 0, W0 = 0): with forces in
    newtons, small α would give the centre point a weight of -1e6 and lose all precision.
    """

    def _set_prior(self, X, std, idx):
        from filterpy import kalman  # imported on first use: with scipy.stats, 0.8 s

        if not hasattr(self, "_filters"):
            self._filters = [None] * self.num_vehicles
        for j, v in enumerate(idx):
            points = kalman.MerweScaledSigmaPoints(N_STATE, alpha=1.0, beta=2.0, kappa=0.0, sqrt_method=_robust_sqrt)
            f = kalman.UnscentedKalmanFilter(dim_x=N_STATE, dim_z=self.n_meas, dt=self.dt, hx=None, fx=None, points=points)
            f.x = X[j].copy()
            f.P = np.diag(std[j] ** 2)
            self._filters[v] = f

    @staticmethod
    def _x_of(f):
        return f.x.copy()

    def _filter_step(self, f, fx, A0, Q, C, R, y):
        f.Q = Q
        f.predict(fx=fx)
        xp = f.x.copy()
        f.update(y, R=R, hx=lambda s: C @ s)
        f.P = 0.5 * (f.P + f.P.T)
        nis = float(f.y @ f.SI @ f.y)
        return xp, f.x.copy(), f.P, nis


class ReferenceVelocity(BatchEstimator):
    """Industrial reference velocity: the fastest wheel, with a deceleration-limited slope.

    ``vx[k] = clip(max_i v_i, vx[k-1] - decel_limit T, vx[k-1] + accel_limit T)`` where
    ``v_i`` is wheel i's speed ``Rw ω_i`` moved to the CG with the measured yaw rate and steer
    (``vy = 0`` assumed). While one wheel rolls freely it is the vehicle speed; under full
    braking every wheel is slower and the reference falls at ``decel_limit`` (default
    ``mu_max g``, the largest deceleration the road allows). Forces come from inverting the
    measured dynamics: ``Fx_i = (Tb_i + Iw dω_i/dt) / Rw``, and the axle lateral forces from
    ``m ay`` and ``Iz dr/dt`` (finite differences of the measurements). There is no
    covariance: the ``std`` entries and ``nis`` are NaN, ``innovation`` is empty.

    Args:
        decel_limit, accel_limit: slope limits [m/s^2]; defaults ``mu_max g`` and ``0.3 g``.
    """

    def __init__(self, params: EstimatorParams | None = None, variant: str = "observable", dt: float = 0.01,
                 num_vehicles: int = 1, decel_limit: float | None = None, accel_limit: float | None = None):  # fmt: skip
        super().__init__(params, variant, dt, num_vehicles)
        self._out_shapes = outputs.shapes(self.num_vehicles, 0)  # no innovation
        p = self.params
        self.decel_limit = p.mu_max * p.g if decel_limit is None else float(decel_limit)
        self.accel_limit = 0.3 * p.g if accel_limit is None else float(accel_limit)
        for name in ("decel_limit", "accel_limit"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        self.reset()

    def _set_prior(self, X, std, idx):
        if not hasattr(self, "_vx"):
            self._vx = np.zeros(self.num_vehicles)
            self._prev_w = np.zeros((self.num_vehicles, 4))
            self._prev_r = np.zeros(self.num_vehicles)
            self._has_prev = np.zeros(self.num_vehicles, dtype=bool)
        self._vx[idx] = X[:, 0]
        self._has_prev[idx] = False

    def step(self, brake_torque, y, steer, out: dict | None = None) -> dict:
        """Advance every vehicle by one period; arguments and result as :meth:`estimators.SquareRootEKF.step`."""
        Tb, Y, d = self._inputs(brake_torque, y, steer)
        scalars, vectors, innovation = self._results(out)  # no innovation: an (N, 0) array
        _reference_step(Tb, Y, d, self._prm, self.decel_limit, self.accel_limit, self._vx, self._prev_w,
                        self._prev_r, self._has_prev, scalars, vectors)  # fmt: skip
        return outputs.as_dicts(scalars, vectors, innovation) if out is None else out


@njit(cache=True)
def _reference_step(Tb, Y, steer, prm, decel_limit, accel_limit, vx, prev_w, prev_r, has_prev, scalars, vectors):
    """:meth:`ReferenceVelocity.step` for every vehicle: its state ``vx``, ``prev_w``, ``prev_r``
    and ``has_prev`` updated in place, results into the arrays of :func:`estimators.outputs.empty`."""
    T, Lf, Lr, Tf, Tr, Rw = prm[_T], prm[_Lf], prm[_Lr], prm[_Tf], prm[_Tr], prm[_Rw]
    for v in range(vx.shape[0]):
        r, w, d = Y[v, 2], Y[v, 3:7], steer[v]
        c, s = np.cos(d), np.sin(d)
        fastest = max((Rw * w[0] - Lf * r * s) / c + Tf * r, (Rw * w[1] - Lf * r * s) / c - Tf * r,
                      Rw * w[2] + Tr * r, Rw * w[3] - Tr * r)  # fmt: skip
        vx[v] = min(max(fastest, vx[v] - decel_limit * T), vx[v] + accel_limit * T)
        dr = (r - prev_r[v]) / T if has_prev[v] else 0.0
        for k in range(outputs.STD_S, outputs.N_SCALARS):  # no covariance: stds and NIS undefined
            scalars[k, v] = np.nan
        scalars[0, v], scalars[1, v], scalars[2, v] = vx[v], 0.0, r
        scalars[3, v] = (Lr * prm[_m] * Y[v, 1] + prm[_Iz] * dr) / ((Lf + Lr) * c)  # Fyf
        scalars[4, v] = (Lf * prm[_m] * Y[v, 1] - prm[_Iz] * dr) / (Lf + Lr)  # Fyr
        for i in range(4):
            dw = (w[i] - prev_w[v, i]) / T if has_prev[v] else 0.0
            vectors[outputs.OMEGA, v, i] = w[i]
            vectors[outputs.FX, v, i] = (Tb[v, i] + prm[_Iw] * dw) / Rw
            vc = heading_speed(vx[v], 0.0, r, c, s, i, Lf, Tf, Tr)
            vectors[outputs.SLIP, v, i] = slip_ratio(vc, Rw * w[i], prm[_vmin])[0]
            for k in range(outputs.STD_V, outputs.N_VECTORS):
                vectors[k, v, i] = np.nan
            prev_w[v, i] = w[i]
        prev_r[v], has_prev[v] = r, True
