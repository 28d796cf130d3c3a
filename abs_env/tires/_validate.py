"""Parameter validation shared by the tire parameter builders."""

from __future__ import annotations

import math


def require(name: str, value: float, ok: bool, rule: str) -> float:
    """Return ``float(value)`` if it is finite and ``ok``; else raise ValueError naming the field."""
    value = float(value)
    if not (math.isfinite(value) and ok):
        raise ValueError(f"tire parameter {name!r} = {value!r} is invalid: must be {rule}")
    return value
