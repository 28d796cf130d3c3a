"""The 16-DOF truth plant: parameters, dynamics, integrator and the batched :class:`Vehicle`."""

from abs_env.vehicle.model import Vehicle, mechanical_energy
from abs_env.vehicle.params import GRAVITY, VehicleParams
from abs_env.vehicle.simulate import simulate

__all__ = ["Vehicle", "VehicleParams", "GRAVITY", "mechanical_energy", "simulate"]
