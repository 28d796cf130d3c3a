"""Open-loop and closed-loop runs of a :class:`Vehicle` with recorded time series."""

from __future__ import annotations

from typing import Callable, Sequence, Union

import numpy as np
from tqdm import tqdm

from abs_env.checks import real
from abs_env.vehicle.model import Vehicle

Input = Union[None, float, np.ndarray, Callable[[float, dict], np.ndarray]]

DEFAULT_SIGNALS = ("t", "x", "y", "psi", "vx", "vy", "r", "ax", "ay", "z", "roll", "pitch", "omega", "slip",
                   "slip_angle", "Fx", "Fy", "Fz", "brake_torque", "distance")


def _value(source: Input, t: float, truth: dict, default: np.ndarray) -> np.ndarray:
    if source is None:
        return default
    if callable(source):
        return source(t, truth)
    return source


def simulate(
    car: Vehicle,
    duration: float,
    brake: Input = None,
    steer: Input = None,
    drive: Input = None,
    control_dt: float = 0.01,
    signals: Sequence[str] = DEFAULT_SIGNALS,
    until_stopped: float | None = None,
    progress: bool = False,
) -> dict[str, np.ndarray]:
    """Step `car` from its current state for `duration` s and record `signals` every control step.

    brake / steer / drive: a constant, an array, or a function (t, truth) -> command, with the
    shapes of :meth:`Vehicle.step`. until_stopped: stop early once every vehicle's vx is below
    this speed (m/s). Returns arrays of shape (steps + 1, N, ...), the first row the start state.

    duration: a finite number of seconds >= 0; control_dt: > 0 s, a multiple of the car's
    physics_dt; until_stopped: None or a finite speed >= 0 m/s. Constant inputs are checked by
    :meth:`Vehicle.step` before the first step changes anything.
    """
    if not isinstance(car, Vehicle):
        raise ValueError(f"car must be a Vehicle, got {type(car).__name__}")
    duration = real("duration (s)", duration, 0.0)
    control_dt = real("control_dt (s)", control_dt, 0.0, lo_open=True)
    if until_stopped is not None:
        until_stopped = real("until_stopped (m/s)", until_stopped, 0.0)
    if isinstance(signals, str):
        raise ValueError(f"signals must be a sequence of truth keys, got the string {signals!r}")
    substeps = round(control_dt / car.physics_dt)
    if substeps < 1 or abs(substeps * car.physics_dt - control_dt) > 1e-9:
        raise ValueError(f"control_dt ({control_dt}) must be a positive multiple of physics_dt ({car.physics_dt})")
    n = car.num_vehicles
    zeros4 = np.zeros((n, 4))
    steps = int(round(duration / control_dt))
    truth = car.truth
    rows = {k: [truth[k]] for k in signals}
    for _ in tqdm(range(steps), disable=not progress, desc="simulate", unit="step"):
        t = float(truth["t"][0])
        car.step(
            _value(brake, t, truth, zeros4),
            None if steer is None else _value(steer, t, truth, np.zeros(n)),
            substeps=substeps,
            drive_torque=None if drive is None else _value(drive, t, truth, zeros4),
        )
        truth = car.truth
        for k in signals:
            rows[k].append(truth[k])
        if until_stopped is not None and (truth["vx"] < until_stopped).all():
            break
    return {k: np.array(v) for k, v in rows.items()}
