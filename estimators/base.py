"""What every estimator shares: construction checks, the prior of ``reset`` and step inputs."""

from __future__ import annotations

import math

import numpy as np

from . import outputs
from .model import N_MEAS, N_STATE, VARIANTS, force_stds
from .params import EstimatorParams

#: Default initial standard deviations of vx, vy [m/s], r [rad/s] and the wheel spins [rad/s];
#: the forces start with their stationary std.
STD0_MOTION = np.array([1.0, 0.5, 0.05, 0.5, 0.5, 0.5, 0.5])

INPUT_NAMES = ("brake_torque", "y", "steer")
#: Per-vehicle shapes of the step inputs (same order).
INPUT_SHAPES = ((4,), (N_MEAS,), ())


def shape_error(name: str, shape: tuple, got: tuple) -> ValueError:
    """The error for the step input ``name`` of shape ``got`` where ``shape`` is expected."""
    return ValueError(f"{name} must have shape {shape}, got {got}")


class BatchEstimator:
    """Base of the estimators: ``reset(...)`` then ``step(brake_torque, y, steer, out=None) -> dict``.

    Args:
        params: vehicle data and tuning (default: the paper's car, documented tuning).
        variant: ``"observable"`` (the paper's measurements plus the velocity link of
            :mod:`estimators.model`) or ``"paper"`` (exactly the paper's measurements).
        dt: sample period T [s], in (0, 0.1].
        num_vehicles: batch size N.
    """

    def __init__(self, params: EstimatorParams | None = None, variant: str = "observable", dt: float = 0.01,
                 num_vehicles: int = 1):  # fmt: skip
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or not 0.0 < dt <= 0.1:
            raise ValueError(f"dt must be a number in (0, 0.1] s, got {dt!r}")
        if isinstance(num_vehicles, bool) or not isinstance(num_vehicles, (int, np.integer)) or num_vehicles < 1:
            raise ValueError(f"num_vehicles must be a positive integer, got {num_vehicles!r}")
        if params is not None and not isinstance(params, EstimatorParams):
            raise ValueError(f"params must be an EstimatorParams, got {type(params).__name__}")
        self.params = params or EstimatorParams()
        self.variant = variant
        self.dt = float(dt)
        self.num_vehicles = int(num_vehicles)
        self.n_meas = VARIANTS[variant]
        self._prm = self.params.packed(self.dt)
        self._input_shapes = tuple((self.num_vehicles,) + shape for shape in INPUT_SHAPES)
        #: Shapes of the result arrays (:func:`estimators.outputs.shapes`).
        self._out_shapes = outputs.shapes(self.num_vehicles, self.n_meas)

    @property
    def default_std0(self) -> np.ndarray:
        """(13,) default initial standard deviations of :meth:`reset`: :data:`STD0_MOTION`, then
        the stationary force stds (:attr:`force_std`)."""
        return np.concatenate([STD0_MOTION, self.force_std])

    @property
    def force_std(self) -> np.ndarray:
        """Stationary std of the six friction forces [N] (Fx fl..rr, Fyf, Fyr)."""
        out = np.empty(6)
        force_stds(self._prm, out)
        return out

    def reset(self, vx0=0.0, vy0=0.0, r0=0.0, omega0=None, Fx0=0.0, Fyf0=0.0, Fyr0=0.0, std0=None,
              indices=None) -> None:
        """Set the initial estimate and covariance of every vehicle.

        Scalars or (N,) arrays: ``vx0, vy0`` [m/s], ``r0`` [rad/s], ``Fyf0, Fyr0`` [N];
        ``omega0`` (N, 4) or scalar [rad/s], default free rolling ``vx0 / Rw``; ``Fx0`` (N, 4)
        or scalar [N], > 0 retarding. ``std0`` (13,) or (N, 13): initial standard deviations,
        default :data:`STD0_MOTION` and the stationary force stds; the prior is uncorrelated.
        ``indices``: reset only these vehicles (the arrays then have one row per index); the
        others keep their estimates.
        """
        if indices is None:
            idx = np.arange(self.num_vehicles)
        else:
            idx = np.asarray(indices)
            if idx.ndim != 1 or idx.dtype.kind not in "iu" or np.any(idx < 0) or np.any(idx >= self.num_vehicles):
                raise ValueError(f"indices must be a 1-D array of vehicle indices in [0, {self.num_vehicles})")
        N = len(idx)

        def field(name, value, shape):
            a = np.asarray(value, dtype=np.float64)
            try:
                a = np.broadcast_to(a, (N,) + shape)
            except ValueError:
                raise ValueError(f"{name} must broadcast to {(N,) + shape}, got shape {a.shape}") from None
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} contains NaN or infinite values")
            return a

        X = np.empty((N, N_STATE))
        X[:, 0] = field("vx0", vx0, ())
        X[:, 1] = field("vy0", vy0, ())
        X[:, 2] = field("r0", r0, ())
        X[:, 3:7] = X[:, :1] / self.params.Rw if omega0 is None else field("omega0", omega0, (4,))
        X[:, 7:11] = field("Fx0", Fx0, (4,))
        X[:, 11] = field("Fyf0", Fyf0, ())
        X[:, 12] = field("Fyr0", Fyr0, ())
        std = field("std0", self.default_std0 if std0 is None else std0, (N_STATE,))
        if np.any(std <= 0.0):
            raise ValueError("std0 must be positive")
        self._set_prior(X, np.array(std), idx)

    @property
    def sensor_ok(self) -> np.ndarray:
        """(N, 12) bool: sensor channels not declared faulty (ax, ay, r, ω fl..rr, δ, Tb fl..rr);
        all True for an estimator that does not screen its inputs."""
        return np.ones((self.num_vehicles, 12), dtype=bool)

    @property
    def rejected(self) -> np.ndarray:
        """(N,) int64: samples rejected since reset (0 for an estimator that does not screen its inputs)."""
        return np.zeros(self.num_vehicles, dtype=np.int64)

    @property
    def channels_used(self) -> np.ndarray:
        """(N,) int64: measurement rows of the last update, the NIS's expectation (``n_meas``)."""
        return np.full(self.num_vehicles, self.n_meas, dtype=np.int64)

    def _set_prior(self, X: np.ndarray, std: np.ndarray, idx: np.ndarray) -> None:
        """Set the prior of vehicles idx: estimates X (len, 13) and uncorrelated stds (len, 13)."""
        raise NotImplementedError

    def _input(self, name: str, value, shape: tuple) -> np.ndarray:
        """``value`` as a C-contiguous float64 (N, *shape) array; the bare ``shape`` is broadcast."""
        full = (self.num_vehicles,) + shape
        a = np.asarray(value, dtype=np.float64)
        if a.shape != full:
            if a.shape != shape:
                raise shape_error(name, full, a.shape)
            a = np.broadcast_to(a, full).copy()
        return np.ascontiguousarray(a)

    def _inputs(self, brake_torque, y, steer, check_finite: bool = True):
        """Validated ``(Tb (N,4), y (N,7), steer (N,))``, C-contiguous float64 (arrays already in
        that form are passed on as they are)."""
        arrays = tuple(self._input(*a) for a in zip(INPUT_NAMES, (brake_torque, y, steer), INPUT_SHAPES))
        if check_finite:
            for name, a in zip(INPUT_NAMES, arrays):
                if not np.all(np.isfinite(a)):
                    raise ValueError(f"{name} contains NaN or infinite values")
        return arrays

    def _results(self, out: dict | None) -> tuple:
        """The ``(scalars, vectors, innovation)`` a step writes (:mod:`estimators.outputs`): new
        arrays, or with ``out`` (a dict an earlier step returned) the arrays behind it, checked
        (``ValueError`` naming ``out``)."""
        if out is None:
            return tuple(np.empty(shape) for shape in self._out_shapes)
        return outputs.arrays_of(out, self._out_shapes)

    def step(self, brake_torque, y, steer, out: dict | None = None) -> dict:
        """Advance every vehicle by one period (see :meth:`estimators.SquareRootEKF.step`)."""
        raise NotImplementedError
