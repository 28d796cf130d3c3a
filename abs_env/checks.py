"""Argument checks shared by the public API: one rule for what counts as a real number.

A real number is an ``int``, a ``float`` or a numpy integer / floating scalar (anything
registered as :class:`numbers.Real`); a bool, a string, a complex value or None is not, even
where Python or numpy would convert it. Every error is a ValueError that names the argument.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def is_real(value) -> bool:
    """True for int, float and numpy integer / floating scalars; False for bools, strings, complex, None."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_integer(value) -> bool:
    """True for int and numpy integer scalars (never a bool)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def real(name: str, value, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
         hi_open: bool = False, finite: bool = True) -> float:
    """`value` as a float, after checking that it is a real number (:func:`is_real`) in the
    interval from lo to hi (closed unless lo_open / hi_open) and, with `finite`, not NaN or inf."""
    ok = is_real(value)
    if ok:
        v = float(value)
        ok = not math.isnan(v) and (not finite or math.isfinite(v))
        ok = ok and (lo < v if lo_open else lo <= v) and (v < hi if hi_open else v <= hi)
    if not ok:
        interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise ValueError(f"{name} must be a {'finite ' if finite else ''}number in {interval}, got {value!r}")
    return v


def real_array(name: str, value) -> np.ndarray:
    """`value` as a float64 array, after checking that it holds real numbers (integer or floating
    dtype: no bools, strings, complex or objects)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be real numbers, got {value!r} (dtype {arr.dtype})")
    return arr.astype(np.float64, copy=False)
