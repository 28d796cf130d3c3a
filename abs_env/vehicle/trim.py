"""Steady-state initial conditions that need a settling run (steady circles)."""

from __future__ import annotations

import functools

import numpy as np

from abs_env.road import Surface
from abs_env.vehicle import layout as L
from abs_env.vehicle.model import Vehicle
from abs_env.vehicle.params import VehicleParams

SETTLE_TIME = 6.0  # s, long against the yaw and roll modes (time constants < 0.5 s)
ENERGY_AND_ODOMETER = slice(L.E_DAMPER, L.ODO + 1)


@functools.lru_cache(maxsize=128)
def steady_turn(params: VehicleParams, tire: str, speed: float, radius: float, surface: Surface) -> tuple[np.ndarray, float]:
    """State (NS,) of the vehicle on a steady circle, and the road-wheel angle (rad) that holds it.

    speed m/s; radius m (> 0 left). Found by driving the car with a PI speed controller on
    the rear-wheel drive torques and a PI yaw-rate controller on the steering for SETTLE_TIME;
    the returned state is moved to the origin, heading 0, with the energy integrals cleared.
    """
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
        drive = 3000.0 * (e_speed + i_speed) + 300.0
        steer = float(np.clip(params.wheelbase / radius + 0.05 * e_yaw + 0.5 * i_yaw, -params.steer_max, params.steer_max))
        car.step(np.zeros((1, 4)), np.array([steer]), substeps=round(dt / car.physics_dt),
                 drive_torque=np.array([[0.0, 0.0, drive, drive]]))
    state = car.state[0]
    state[[L.X, L.Y, L.YAW]] = 0.0
    state[ENERGY_AND_ODOMETER] = 0.0
    return state, steer
