"""The flat, normalised observation vector (SPEC §6) and :func:`decode_obs`.

Layout (float32, 30 entries): six per-wheel blocks of four (fl, fr, rl, rr), then six
global entries. Each value is its physical quantity divided by the scale below (nominal
constants of the paper car, independent of payload), then clipped to ±OBS_LIMIT.

| index | name | physical quantity (estimated mode) | unit | scale |
|---|---|---|---|---|
| 0–3 | slip | braking slip from the estimator | - | 1 |
| 4–7 | Fx | estimated longitudinal tire force (> 0 retarding) | N | m g / 4 = 3191 N |
| 8–11 | wheel_speed | wheel circumferential speed R ω | m/s | 30 m/s |
| 12–15 | wheel_accel | wheel circumferential acceleration R dω/dt | m/s² | g |
| 16–19 | torque | brake torque (pressure sensor) | N m | 2500 N m |
| 20–23 | demand | driver's brake demand | N m | 2500 N m |
| 24 | vx | longitudinal speed | m/s | 30 m/s |
| 25 | vy | lateral speed | m/s | 5 m/s |
| 26 | r | yaw rate | rad/s | 1 rad/s |
| 27 | ax | longitudinal acceleration (sensor) | m/s² | g |
| 28 | ay | lateral acceleration (sensor) | m/s² | g |
| 29 | steer | road-wheel steering angle (sensor) | rad | 0.5 rad |

``abs_env/ABS-v1`` appends eight entries (OBS_SIZE_V1 = 38; docs/env_card.md):

| index | name | quantity | unit | scale |
|---|---|---|---|---|
| 30–33 | action | the last action on [-1, 1] (+1, the neutral action, at reset; valve mode: command / T_max) | - | 1 |
| 34–37 | mu_used | friction use Fx / Fz: the observation's Fx over the load from static load and the measured ax (true mode: the plant's) | - | 1 |
"""

from __future__ import annotations

import numpy as np

from abs_env.vehicle.params import GRAVITY, VehicleParams

_P = VehicleParams.paper_sedan()
WHEEL_FIELDS = ("slip", "Fx", "wheel_speed", "wheel_accel", "torque", "demand")
GLOBAL_FIELDS = ("vx", "vy", "r", "ax", "ay", "steer")
SCALES = {
    "slip": 1.0,
    "Fx": _P.mass * GRAVITY / 4.0,
    "wheel_speed": 30.0,
    "wheel_accel": GRAVITY,
    "torque": _P.brake_max_front,
    "demand": _P.brake_max_front,
    "vx": 30.0,
    "vy": 5.0,
    "r": 1.0,
    "ax": GRAVITY,
    "ay": GRAVITY,
    "steer": 0.5,
}
OBS_SIZE = 4 * len(WHEEL_FIELDS) + len(GLOBAL_FIELDS)
OBS_LIMIT = 10.0
"""Normalised values are clipped to [-OBS_LIMIT, OBS_LIMIT] (documented; only reached by faults)."""

SLICES: dict[str, slice | int] = {name: slice(4 * k, 4 * k + 4) for k, name in enumerate(WHEEL_FIELDS)}
SLICES.update({name: 4 * len(WHEEL_FIELDS) + k for k, name in enumerate(GLOBAL_FIELDS)})
SCALE_VECTOR = np.concatenate([np.full(4, SCALES[n]) for n in WHEEL_FIELDS] + [[SCALES[n] for n in GLOBAL_FIELDS]])

V1_FIELDS = ("action", "mu_used")
"""Per-wheel blocks that ABS-v1 appends after the v0 layout (scale 1)."""
OBS_SIZE_V1 = OBS_SIZE + 4 * len(V1_FIELDS)
SLICES_V1: dict[str, slice | int] = {**SLICES, **{name: slice(OBS_SIZE + 4 * k, OBS_SIZE + 4 * k + 4)
                                                  for k, name in enumerate(V1_FIELDS)}}
SCALE_VECTOR_V1 = np.concatenate([SCALE_VECTOR, np.ones(4 * len(V1_FIELDS))])


def decode_obs(obs: np.ndarray) -> dict[str, np.ndarray]:
    """Named physical values (SI units) of an observation (OBS_SIZE,) or a batch (N, OBS_SIZE);
    an ABS-v1 observation (OBS_SIZE_V1 entries) adds ``action`` and ``mu_used``."""
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim == 0:
        raise ValueError(f"obs must have shape ({OBS_SIZE},) or (N, {OBS_SIZE}) (ABS-v0), ({OBS_SIZE_V1},) or "
                         f"(N, {OBS_SIZE_V1}) (ABS-v1), got a scalar")
    if obs.shape[-1] == OBS_SIZE_V1:
        physical = obs * SCALE_VECTOR_V1
        return {name: physical[..., SLICES_V1[name]] for name in (*WHEEL_FIELDS, *GLOBAL_FIELDS, *V1_FIELDS)}
    if obs.shape[-1] != OBS_SIZE:
        raise ValueError(f"obs must have {OBS_SIZE} (ABS-v0) or {OBS_SIZE_V1} (ABS-v1) entries in its last axis, "
                         f"got shape {obs.shape}")
    physical = obs * SCALE_VECTOR
    return {name: physical[..., SLICES[name]] for name in (*WHEEL_FIELDS, *GLOBAL_FIELDS)}
