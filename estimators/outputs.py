"""Packing of estimator results into the public dictionaries (one place for all estimators).

Every estimator writes its results into three arrays made by :func:`empty`, and
:func:`as_dicts` turns them into the estimate and std dictionaries without copying (a step
given ``out=``, such a dictionary, writes into the arrays behind it instead, :func:`arrays_of`):

- ``scalars`` (:data:`N_SCALARS`, N): one row per scalar output, the rows :data:`SCALARS`;
- ``vectors`` (:data:`N_VECTORS`, N, 4): one (N, 4) block per wheel output, the blocks :data:`VECTORS`;
- ``innovation`` (N, p).

Each dictionary value is then a contiguous view made by plain first-axis indexing, numpy's
cheapest. Signs are the paper's, which are also the public ones (SPEC §2): ``Fx`` > 0
retarding, ``Fy`` > 0 to the left, slip > 0 braking.
"""

from __future__ import annotations

import numpy as np

#: Rows of ``scalars``: the scalar states, their standard deviations (same order), NIS.
SCALARS = ("vx", "vy", "r", "Fyf", "Fyr", "std vx", "std vy", "std r", "std Fyf", "std Fyr", "nis")
#: Blocks of ``vectors``: the wheel states and slip, then their standard deviations.
VECTORS = ("omega", "Fx", "slip", "std omega", "std Fx", "std slip")
N_SCALARS, N_VECTORS = len(SCALARS), len(VECTORS)
#: Offset of a std row (block) from its estimate's; the NIS row; the omega, Fx and slip blocks.
STD_S, STD_V = SCALARS.index("std vx"), VECTORS.index("std omega")
NIS = SCALARS.index("nis")
OMEGA, FX, SLIP = (VECTORS.index(k) for k in ("omega", "Fx", "slip"))


def shapes(N: int, p: int) -> tuple:
    """Shapes of ``(scalars, vectors, innovation)`` for ``N`` vehicles and ``p`` innovations."""
    return (N_SCALARS, N), (N_VECTORS, N, 4), (N, p)


def empty(N: int, p: int) -> tuple:
    """Fresh ``(scalars, vectors, innovation)`` (float64, unset)."""
    return tuple(np.empty(shape) for shape in shapes(N, p))


def out_error(shapes: tuple, problem: str) -> ValueError:
    """The error for an ``out`` whose arrays are not result arrays of ``shapes`` (:func:`shapes`)."""
    return ValueError(f"out must be a dict returned by step() of an estimator whose results have the shapes "
                      f"{list(shapes)} (the same num_vehicles and number of innovations): {problem}")


def arrays_of(out: dict, shapes: tuple) -> tuple:
    """The ``(scalars, vectors, innovation)`` that ``out``, a dictionary of :func:`as_dicts`, views.

    Raises:
        ValueError (:func:`out_error`): ``out`` is not such a dictionary, or its arrays do not
            have ``shapes`` or are not writeable C-contiguous float64.
    """
    if not isinstance(out, dict):
        raise out_error(shapes, f"got {type(out).__name__}")
    try:
        arrays = out["vx"].base, out["omega"].base, out["innovation"]
    except (KeyError, AttributeError):
        raise out_error(shapes, "this dict lacks the vx, omega or innovation array of a step") from None
    for name, a, shape in zip(("vx", "omega", "innovation"), arrays, shapes):
        if not isinstance(a, np.ndarray):
            problem = f"its {name} is not a view of a step's result array"
        elif a.shape != shape:
            problem = f"the array behind its {name} has shape {a.shape}"
        elif a.dtype != np.float64:
            problem = f"the array behind its {name} is {a.dtype}, not float64"
        elif not a.flags.c_contiguous:
            problem = f"the array behind its {name} is not C-contiguous"
        elif not a.flags.writeable:
            problem = f"the array behind its {name} is read-only"
        else:
            continue
        raise out_error(shapes, problem)
    return arrays


def as_dicts(scalars: np.ndarray, vectors: np.ndarray, innovation: np.ndarray) -> dict:
    """``{vx, vy, r, omega (N,4), Fx (N,4), Fyf, Fyr, slip (N,4), std: {...}, nis, innovation}``.

    Written out rather than looped: the dictionary is made every step, and a loop over index
    tables costs as much as the views.
    """
    s, w = scalars, vectors
    return {"vx": s[0], "vy": s[1], "r": s[2], "omega": w[0], "Fx": w[1], "Fyf": s[3], "Fyr": s[4], "slip": w[2],
            "std": {"vx": s[5], "vy": s[6], "r": s[7], "omega": w[3], "Fx": w[4], "Fyf": s[8], "Fyr": s[9],
                    "slip": w[5]},
            "nis": s[10], "innovation": innovation}  # fmt: skip
