"""Steady-state initial conditions that need a settling run (steady circles)."""

from __future__ import annotations

import functools

import numpy as np

from abs_env.road import Surface, resolve_surface
from abs_env.vehicle import layout as L
from abs_env.vehicle.model import Vehicle
from abs_env.vehicle.params import VehicleParams

SETTLE_TIME = 6.0  # s, long against the yaw and roll modes (time constants < 0.5 s)
ENERGY_AND_ODOMETER = slice(L.E_DAMPER, L.ODO + 1)


@functools.lru_cache(maxsize=128)
def steady_turn(params: VehicleParams, tire: str, speed: float, radius: float, surface: Surface) -> tuple[np.ndarray, float]:
    """State (NS,) of the vehicle on a steady circle, and the road-wheel angle (rad) that holds it.

    speed m/s; radius m (> 0 left). Found by driving the car with a PI speed controller on
    drive torques shared by the four wheels and a PI yaw-rate controller on the steering for
    SETTLE_TIME; the returned state is moved to the origin, heading 0, with the energy integrals
    cleared. Each wheel's drive torque is capped at 70 % of what its tyre carries at the
    surface's peak friction and static load (without the cap the speed loop spins the wheels
    on ice; on one axle the cap would not cover drag and rolling resistance there).

    Raises:
        ValueError: the car does not settle on the circle (speed within 2 %, yaw rate within 5 %
            or 0.005 rad/s, every wheel slip below 0.05): the lateral acceleration speed²/radius
            is beyond what the surface carries.
    """
    mu = resolve_surface(surface)[1]
    drive_max = 0.7 * mu * params.static_wheel_loads * params.wheel_radius  # (4,) N m
    car = Vehicle(params, tire=tire)
    car.reset(speed=speed, road=surface)
    target = speed / radius
    steer = params.wheelbase / radius
    i_speed = 0.0
    i_yaw = 0.0
    dt = 0.01
    for _ in range(int(SETTLE_TIME / dt)):
        truth = car.truth
        e_speed = speed - float(truth["vx"][0])
        e_yaw = target - float(truth["r"][0])
        i_speed += e_speed * dt
        i_yaw += e_yaw * dt
        drive = np.clip(1500.0 * (e_speed + i_speed) + 150.0, -drive_max, drive_max)
        steer = float(np.clip(params.wheelbase / radius + 0.05 * e_yaw + 0.5 * i_yaw, -params.steer_max, params.steer_max))
        car.step(np.zeros((1, 4)), np.array([steer]), substeps=round(dt / car.physics_dt),
                 drive_torque=drive[None, :])
    truth = car.truth
    settled = (abs(float(truth["vx"][0]) - speed) <= 0.02 * speed
               and abs(float(truth["r"][0]) - target) <= max(0.05 * abs(target), 0.005)
               and float(np.abs(truth["slip"][0]).max()) < 0.05)  # fmt: skip
    if not settled:
        raise ValueError(f"cannot hold a steady circle of radius {radius} m at {speed} m/s on {surface!r}: "
                         f"lateral acceleration {speed**2 / abs(radius):.2f} m/s² is beyond the tyres' grip")
    state = car.state[0]
    state[[L.X, L.Y, L.YAW]] = 0.0
    state[ENERGY_AND_ODOMETER] = 0.0
    return state, steer
