"""Estimators of vehicle velocity and tire-road friction forces (Samadi & Nikravesh).

Public signs (SPEC §2): slip > 0 braking, ``Fx`` > 0 retarding, ``Fy`` > 0 to the left.
The package depends on numpy, scipy, numba and (for the baselines) filterpy only.
"""

from .baselines import FilterpyEKF, FilterpyUKF, ReferenceVelocity
from .linalg import sqrt_step
from .model import STATE_NAMES, linear_model, observability_matrix
from .params import EstimatorParams
from .simulate import simulate_model
from .observability import trajectory_observability
from .kinematics import slip
from .srekf import SquareRootEKF
from .cache import refresh

refresh()  # before any kernel runs: a cache of other sources is dropped (estimators.cache)

__all__ = [
    "EstimatorParams",
    "FilterpyEKF",
    "FilterpyUKF",
    "ReferenceVelocity",
    "STATE_NAMES",
    "SquareRootEKF",
    "linear_model",
    "observability_matrix",
    "simulate_model",
    "slip",
    "sqrt_step",
    "trajectory_observability",
]
