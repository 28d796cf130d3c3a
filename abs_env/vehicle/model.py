"""The batched 16-DOF truth plant: :class:`Vehicle`."""

from __future__ import annotations

import functools
from typing import Sequence, Union

import numpy as np

from abs_env.checks import is_integer, is_real, real_array
from abs_env.road import FrictionMap, Surface, as_friction_map, pack_roads
from abs_env.steering import wheel_angle_commands
from abs_env.tires import get_tire
from abs_env.vehicle import layout as L
from abs_env.vehicle.integrator import advance_batch, evaluate, evaluate_truth
from abs_env.vehicle.outputs import NT, public_truth
from abs_env.vehicle.params import GRAVITY, VehicleParams

Road = Union[Surface, FrictionMap]
MAX_DRIVE_TORQUE = 1e5
"""N m: the largest drive torque magnitude per wheel that :meth:`Vehicle.step` accepts."""


@functools.lru_cache(maxsize=256)
def _packed(params: VehicleParams) -> np.ndarray:
    return params.to_array()


@functools.lru_cache(maxsize=256)
def _static_heights(params: VehicleParams) -> tuple[float, np.ndarray]:
    st = params.static_state()
    return float(st["Z"]), st["zu"]


@functools.lru_cache(maxsize=256)
def _static_loads(params: VehicleParams) -> np.ndarray:
    return params.static_wheel_loads


def _per_vehicle(value, m: int, name: str) -> list:
    """One value for all m reset vehicles, or a list/tuple of m values."""
    if isinstance(value, (list, tuple)):
        if len(value) != m:
            raise ValueError(f"{name}: expected one value or a sequence of {m}, got {len(value)}")
        return list(value)
    return [value] * m


def _batch(value, n: int, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Broadcast a scalar / per-vehicle input to (n, *shape) float64, rejecting NaN, inf, bad shapes and
    anything but real numbers (bools, strings, complex)."""
    arr = real_array(name, value)
    try:
        arr = np.broadcast_to(arr, (n, *shape)) if arr.shape != (n, *shape) else arr
    except ValueError:
        raise ValueError(f"{name} must have shape {(n, *shape)} (or broadcast to it), got {arr.shape}") from None
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


class Vehicle:
    """N independent 16-DOF vehicles advanced together with fixed-step RK4.

    >>> car = Vehicle(VehicleParams.paper_sedan(), tire="sti", num_vehicles=2)
    >>> car.reset(speed=27.8, road="dry_asphalt")
    >>> car.step(np.full((2, 4), 500.0), np.zeros(2), substeps=10)   # 10 ms
    >>> car.truth["vx"].shape
    (2,)

    Brake commands are N m per wheel (fl, fr, rl, rr), >= 0; the actuator saturates them at
    ``brake_max_front/rear`` (a physical limit, documented). Steering is the mean front
    road-wheel angle in rad (> 0 left), |steer| <= ``steer_max``. The optional drive torque
    (N m per wheel, either sign, |torque| <= MAX_DRIVE_TORQUE) is for validation runs such as
    constant-speed cornering.

    A vehicle has no state until :meth:`reset` (or :meth:`set_state`): stepping before that is a
    RuntimeError. A refused :meth:`reset` (any argument invalid) changes no vehicle: the whole
    call is checked before anything is written.
    """

    def __init__(
        self,
        params: VehicleParams | None = None,
        tire: str = "sti",
        num_vehicles: int = 1,
        physics_dt: float = 1e-3,
    ) -> None:
        self.params = params if params is not None else VehicleParams.paper_sedan()
        if not isinstance(self.params, VehicleParams):
            raise ValueError(f"params must be a VehicleParams, got {type(self.params).__name__}")
        self.tire = get_tire(tire)
        if not is_integer(num_vehicles) or num_vehicles < 1:
            raise ValueError(f"num_vehicles must be an integer >= 1, got {num_vehicles!r}")
        if not (is_real(physics_dt) and 1e-4 <= physics_dt <= 5e-3):
            raise ValueError(f"physics_dt must be in [1e-4, 5e-3] s, got {physics_dt!r}")
        self.num_vehicles = int(num_vehicles)
        self.physics_dt = float(physics_dt)
        n = self.num_vehicles
        self._vehicle_params = [self.params] * n
        self._p = np.tile(_packed(self.params), (n, 1))
        self._state = np.zeros((n, L.NS))
        self._time = np.zeros(n)
        self._k = np.zeros((n, 5, L.NS))
        self._work = np.zeros((n, L.NK))
        self._deriv = np.zeros((n, L.NS))
        self._mu = np.zeros((n, 4))
        self._surf = np.zeros((n, 4), dtype=np.int64)
        self._rule = np.zeros((n, 4), dtype=np.int64)
        self._steer_cmd = np.zeros((n, 2))
        self._gravity = np.zeros((n, 3))  # per unit g in the road plane under the CG (abs_env.road.slope_gravity)
        self._brake_cmd = np.zeros((n, 4))
        self._steer = np.zeros(n)
        self._drive = np.zeros((n, 4))
        self._maps = [FrictionMap.uniform("dry_asphalt")] * n
        self._roads, self._road_counts = pack_roads(self._maps)
        self._truth: dict[str, np.ndarray] | None = None
        self._ready = np.zeros(n, dtype=bool)  # reset (or set_state) at least once

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        speed: float | np.ndarray = 0.0,
        road: Road | Sequence[Road] = "dry_asphalt",
        steer: float | np.ndarray = 0.0,
        heading: float | np.ndarray = 0.0,
        params: VehicleParams | Sequence[VehicleParams] | None = None,
        indices: Sequence[int] | np.ndarray | None = None,
    ) -> None:
        """Static equilibrium, rolling straight ahead at `speed` (m/s, in [0, 70]) on `road`.

        road: one surface name, peak mu or FrictionMap, or a sequence with one per reset vehicle.
        steer: initial road-wheel angle (rad); heading: initial yaw angle (rad).
        params: new parameters (one, or one per reset vehicle); None keeps each vehicle's own.
        indices: the vehicles to reset (default all); the others are left untouched.
        Wheels start free-rolling (the slip that balances rolling resistance), brakes released.
        All or nothing: every argument is checked (and the new roads packed) before any vehicle
        changes, so a refused reset leaves every vehicle as it was.
        """
        idx = self._indices(indices)
        m = len(idx)
        speed = _batch(speed, m, (), "speed")
        if (speed < 0).any() or (speed > 70.0).any():
            raise ValueError("speed must be in [0, 70] m/s")
        steer = self._check_steer(steer, m)
        heading = _batch(heading, m, (), "heading")
        new_params = list(self._vehicle_params)
        for i, p in zip(idx, _per_vehicle(params, m, "params")) if params is not None else ():
            if not isinstance(p, VehicleParams):
                raise ValueError(f"params must be VehicleParams, got {type(p).__name__}")
            new_params[i] = p
        new_maps = list(self._maps)
        for i, r in zip(idx, _per_vehicle(road, m, "road")):
            new_maps[i] = as_friction_map(r)
        roads, road_counts = pack_roads(new_maps)
        packed = [_packed(new_params[i]) for i in idx] if params is not None else None
        heights = [_static_heights(new_params[i]) for i in idx]
        loads = [_static_loads(new_params[i]) for i in idx]
        # checked: from here on nothing is refused
        self._vehicle_params = new_params
        for j, i in enumerate(idx) if packed is not None else ():
            self._p[i] = packed[j]
        self._maps = new_maps
        self._roads, self._road_counts = roads, road_counts

        s = self._state
        s[idx] = 0.0
        self._time[idx] = 0.0
        self._steer[idx] = steer
        self._brake_cmd[idx] = 0.0
        self._drive[idx] = 0.0
        for j, i in enumerate(idx):
            p = self._vehicle_params[i]
            z, zu = heights[j]
            s[i, L.Z] = z
            s[i, L.ZU : L.ZU + 4] = zu
            s[i, L.YAW] = heading[j]
            s[i, L.DELTA], s[i, L.DELTA + 1] = wheel_angle_commands(steer[j], p.ackermann, p.wheelbase, p.half_track_front)
        self._refresh()  # road under the wheels, for the free-rolling slip below
        # free rolling: the tire force balances the rolling-resistance torque, Fx = -fr Fz
        fz = np.array(loads)
        c_kappa, _ = self.tire.stiffness(fz, self._mu[idx], self._surf[idx])
        kappa0 = np.where((speed > 0)[:, None], -self._p[idx, L.P_FR, None] * fz / c_kappa, 0.0)
        s[idx, L.KAPPA : L.KAPPA + 4] = kappa0
        s[idx, L.OMEGA : L.OMEGA + 4] = speed[:, None] * (1.0 + kappa0) / self._p[idx, L.P_RW, None]
        s[idx, L.U] = speed
        self._ready[idx] = True
        self._truth = None

    def _indices(self, indices) -> np.ndarray:
        if indices is None:
            return np.arange(self.num_vehicles)
        idx = np.asarray(indices)
        if idx.ndim != 1 or idx.dtype.kind not in "iu" or (idx < 0).any() or (idx >= self.num_vehicles).any():
            raise ValueError(f"indices must be a 1-D array of vehicle indices in [0, {self.num_vehicles})")
        return idx

    # ------------------------------------------------------------------ step
    def step(
        self,
        brake_torque: np.ndarray,
        steer: float | np.ndarray | None = None,
        substeps: int = 10,
        drive_torque: np.ndarray | None = None,
    ) -> None:
        """Advance by `substeps` x physics_dt with the inputs held constant.

        brake_torque: (N, 4) commanded brake torques, N m, >= 0 (broadcast allowed).
        steer: (N,) mean road-wheel angle command, rad; None keeps the last one.
        drive_torque: optional (N, 4) wheel drive torques, N m, |torque| <= MAX_DRIVE_TORQUE.
        Every input is checked before anything changes; stepping before reset() is a RuntimeError.
        """
        n = self.num_vehicles
        if not self._ready.all():
            raise RuntimeError(f"Vehicle.step() before reset(): vehicles {np.flatnonzero(~self._ready).tolist()} "
                               "have no state yet; call reset() (or set_state()) first")
        brake = _batch(brake_torque, n, (4,), "brake_torque")
        if (brake < 0).any():
            raise ValueError("brake_torque must be >= 0 N m")
        if not is_integer(substeps) or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        steer = None if steer is None else self._check_steer(steer)
        drive = None if drive_torque is None else _batch(drive_torque, n, (4,), "drive_torque")
        if drive is not None and (np.abs(drive) > MAX_DRIVE_TORQUE).any():
            raise ValueError(f"drive_torque must be within ±{MAX_DRIVE_TORQUE:g} N m per wheel")
        self._brake_cmd[:] = brake
        if steer is not None:
            self._steer[:] = steer
        self._drive[:] = 0.0 if drive is None else drive
        advance_batch(
            self._state, self._time, self._brake_cmd, self._steer, self._drive, self._roads, self._road_counts,
            self._p, self.tire.model_id, self.tire.params, self.physics_dt, int(substeps),
            self._k, self._work, self._mu, self._surf, self._rule, self._steer_cmd, self._gravity,
        )
        self._truth = None

    def _check_steer(self, steer, count: int | None = None) -> np.ndarray:
        steer = _batch(steer, self.num_vehicles if count is None else count, (), "steer")
        limit = self.params.steer_max
        if (np.abs(steer) > limit).any():
            raise ValueError(f"steer must be within ±{limit} rad (VehicleParams.steer_max)")
        return steer

    def _refresh(self) -> None:
        evaluate(
            self._state, self._time, self._brake_cmd, self._steer, self._drive, self._roads, self._road_counts,
            self._p, self.tire.model_id, self.tire.params, self._deriv, self._work, self._mu, self._surf,
            self._rule, self._steer_cmd, self._gravity,
        )

    # ------------------------------------------------------------------ outputs
    @property
    def truth(self) -> dict[str, np.ndarray]:
        """True plant signals in public-output signs (SPEC §2); arrays of shape (N,) or (N, 4).

        Keys: t, x, y, psi, vx, vy, r, ax, ay, z, roll, pitch, omega, slip, slip_angle, Fx, Fy,
        Fz, brake_torque (actuator capacity), brake_torque_applied, steer (N, 2), mu, surface (shape
        index of the surface under each wheel), rule (index of the friction-map rule under each
        wheel, 0 = base), distance.
        """
        if self._truth is None:
            packed = np.empty((self.num_vehicles, NT))
            evaluate_truth(
                self._state, self._time, self._brake_cmd, self._steer, self._drive, self._roads, self._road_counts,
                self._p, self.tire.model_id, self.tire.params, self._deriv, self._work, self._mu, self._surf,
                self._rule, self._steer_cmd, self._gravity, packed,
            )
            self._truth = public_truth(packed)
        return self._truth

    @property
    def state(self) -> np.ndarray:
        """Copy of the raw (N, NS) state in plant-internal ISO signs (layout in ``layout.py``)."""
        return self._state.copy()

    def derivative(self, state: np.ndarray | None = None) -> np.ndarray:
        """d(state)/dt (N, NS) at `state` (default: the current state) and the last inputs.

        Plant-internal signs; the continuous-time right-hand side integrated by RK4, exposed
        for reference integrations (e.g. scipy's Radau) and analysis.
        """
        if state is None:
            self._refresh()
            return self._deriv.copy()
        saved = self._state.copy()
        try:
            self._state[:] = _batch(state, self.num_vehicles, (L.NS,), "state")
            self._refresh()
            return self._deriv.copy()
        finally:
            self._state[:] = saved

    def set_state(self, state: np.ndarray, indices: Sequence[int] | np.ndarray | None = None) -> None:
        """Overwrite the raw state of all vehicles, or of `indices`; shape (len, NS), finite."""
        idx = self._indices(indices)
        self._state[idx] = _batch(state, len(idx), (L.NS,), "state")
        self._ready[idx] = True
        self._truth = None

    @property
    def vehicle_params(self) -> list[VehicleParams]:
        """The parameters of each vehicle (set by reset(params=...))."""
        return list(self._vehicle_params)


def mechanical_energy(s: np.ndarray, p: VehicleParams) -> dict[str, np.ndarray]:
    """Kinetic + potential energy of states s (N, NS) and the energy integrals carried in the state.

    "dissipated" counts the tires' share as the work done on them at the rims, which includes the
    elastic energy their carcasses hold (F^2/(2k) per tire, ~100 J for the whole car at the friction
    limit) until they give it back or the car sticks at rest.
    """
    st = p.static_state()
    mu = p.unsprung_masses
    kin = 0.5 * p.mass * (s[:, L.U] ** 2 + s[:, L.V] ** 2) + 0.5 * p.yaw_inertia * s[:, L.R] ** 2
    kin += 0.5 * p.sprung_mass * s[:, L.W] ** 2 + 0.5 * p.roll_inertia * s[:, L.P] ** 2
    kin += 0.5 * p.pitch_inertia * s[:, L.Q] ** 2
    kin += 0.5 * (mu * s[:, L.ZUD : L.ZUD + 4] ** 2).sum(axis=1)
    kin += 0.5 * p.wheel_inertia * (s[:, L.OMEGA : L.OMEGA + 4] ** 2).sum(axis=1)
    xr = p.corner_x - p.sprung_cg_x
    length = s[:, [L.Z]] - xr * s[:, [L.PITCH]] + p.corner_y * s[:, [L.ROLL]] - s[:, L.ZU : L.ZU + 4]
    k = np.array([p.spring_front] * 2 + [p.spring_rear] * 2)
    pot = GRAVITY * (p.sprung_mass * s[:, L.Z] + (mu * s[:, L.ZU : L.ZU + 4]).sum(axis=1))
    pot += 0.5 * (k * (length - st["free_length"]) ** 2).sum(axis=1)
    for i, k_arb, t in ((0, p.antiroll_front, p.half_track_front), (2, p.antiroll_rear, p.half_track_rear)):
        pot += 0.5 * k_arb * ((length[:, i] - length[:, i + 1]) / (2 * t)) ** 2
    # the gravity moments' potential (vehicle.dynamics), at the static suspension forces: the
    # actual forces differ by the load transfer, a term of third order in the angles' size
    f_static = p.static_wheel_loads - mu * GRAVITY
    lean = p.sprung_cg_height - np.array([p.roll_centre_front] * 2 + [p.roll_centre_rear] * 2)
    pot -= 0.5 * (f_static * lean).sum() * s[:, L.ROLL] ** 2
    pot -= 0.5 * f_static.sum() * p.sprung_cg_height * s[:, L.PITCH] ** 2
    deflection = np.maximum(p.tire_unloaded_radius - s[:, L.ZU : L.ZU + 4], 0.0)
    pot += 0.5 * p.tire_vertical_stiffness * (deflection**2).sum(axis=1)
    sinks = s[:, L.E_DAMPER : L.E_DRIVE].sum(axis=1)
    return {"kinetic": kin, "potential": pot, "dissipated": sinks, "drive_work": s[:, L.E_DRIVE].copy()}
