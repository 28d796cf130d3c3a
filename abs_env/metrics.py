"""Episode metrics shared by the environment, the harness and the docs (SPEC §8)."""

from __future__ import annotations

import numpy as np

STOP_SPEED = 0.1
"""Speed (m/s) at which a stop is complete (SPEC §3, §8)."""


def stopping_distance(distance: np.ndarray, vx: np.ndarray, onset: int = 0, stop_speed: float = STOP_SPEED) -> float:
    """Distance (m) from sample `onset` to the first crossing of vx below stop_speed, linearly interpolated.

    distance: travelled path length per sample (m); vx: forward speed per sample (m/s).
    Returns NaN if the speed never drops below stop_speed.
    """
    distance = np.asarray(distance, dtype=float)
    vx = np.asarray(vx, dtype=float)
    below = np.flatnonzero(vx[onset:] < stop_speed)
    if below.size == 0:
        return float("nan")
    k = onset + int(below[0])
    if k == onset:
        return 0.0
    frac = (vx[k - 1] - stop_speed) / (vx[k - 1] - vx[k])
    return float(distance[k - 1] + frac * (distance[k] - distance[k - 1]) - distance[onset])
