"""Observability of the estimator's model along a trajectory: which states the measurements see.

The stacked observability matrix ``[C_1; C_2 A_1; C_3 A_2 A_1; …]`` of the model linearised
along the estimator's own estimates, on data of its own model (:func:`estimators.simulate_model`)
about a braking operating point (:data:`OPERATING_POINT`, 500 N m of brake torque per wheel, a
held steer). Its numerical rank says how many of the 13 states the measurements determine: 11
for ``variant="paper"`` (nothing measured depends on vx or vy), 13 for ``"observable"``.
"""

from __future__ import annotations

import numpy as np

from .model import STATE_NAMES, linear_model, observability_matrix
from .simulate import simulate_model
from .srekf import SquareRootEKF

#: The operating point, state order of :data:`estimators.model.STATE_NAMES`: vx 20 m/s, the
#: wheels near free rolling (60.6 rad/s), Fx 1500 N front and 1000 N rear (> 0 retarding).
OPERATING_POINT = np.array([20.0, 0.0, 0.0, 60.6, 60.6, 60.6, 60.6, 1500, 1500, 1000, 1000, 0.0, 0.0])
OPERATING_POINT.flags.writeable = False
BRAKE_TORQUE = 500.0  # N m per wheel


def trajectory_observability(variant: str, steer: float = 0.0, r0: float = 0.0, steps: int = 30,
                             seed: int = 2) -> dict:  # fmt: skip
    """Rank of the observability matrix over ``steps`` periods of the model along its estimates.

    The truth starts within about 1 % of the prior std of :data:`OPERATING_POINT`, the estimate
    at it with yaw rate ``r0`` [rad/s]; the steer ``steer`` [rad] is held. Each column is scaled
    by its state's prior std, so that a unit change of every state is equally "large"; the rank
    tolerance is numpy's ``σ_max · max(shape) · eps``, the round-off level of the SVD.

    Returns:
        dict with ``rank`` (of 13), ``singular_values`` (descending), ``matrix`` (the scaled
        observability matrix, ``(steps - 1) p × 13``) and ``unmeasured`` (the names of the states
        whose column is exactly zero: no measurement depends on them).
    """
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2:
        raise ValueError(f"steps must be an integer >= 2, got {steps!r}")
    est = SquareRootEKF(variant=variant)
    std0 = est.default_std0
    x0 = OPERATING_POINT
    est.reset(vx0=x0[0], r0=r0, omega0=x0[3:7], Fx0=x0[7:11])
    Tb, d = np.full((1, 4), BRAKE_TORQUE), np.array([float(steer)])
    _, Y = simulate_model(x0[None], std0[None] * 0.01, steps, Tb, d, seed=seed)
    As, Cs = [], []
    for k in range(steps):
        A, _, _, C, _, _ = linear_model(est.x, Tb, Y[k], d, variant=variant)
        est.step(Tb, Y[k], d)
        As.append(A[0])
        Cs.append(C[0])
    O = observability_matrix(np.array(As[1:]), np.array(Cs[:-1])) * std0
    unmeasured = [name for name, column in zip(STATE_NAMES, O.T) if not np.any(column)]
    return {"rank": int(np.linalg.matrix_rank(O)), "singular_values": np.linalg.svd(O, compute_uv=False),
            "matrix": O, "unmeasured": unmeasured}  # fmt: skip
