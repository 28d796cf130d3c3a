"""Validated parameters of the 16-DOF truth plant.

All values in SI units. Positions are relative to the centre of gravity of the whole
vehicle (sprung plus unsprung masses), ISO 8855 axes (x forward, y left, z up).
The preset :meth:`VehicleParams.paper_sedan` is the source paper's Table 1 plus the
documented defaults for what the paper omits (README, "Parameters").
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np

from abs_env.vehicle import layout as L

GRAVITY = 9.81
"""Gravitational acceleration, m/s²."""


def _field(default: float, lo: float, hi: float, unit: str, doc: str):
    return dataclasses.field(default=default, metadata={"range": (lo, hi), "unit": unit, "doc": doc})


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the truth plant; every field is range-checked on construction."""

    # --- the paper's Table 1 ---
    mass: float = _field(1301.0, 500.0, 5000.0, "kg", "total vehicle mass (sprung + unsprung)")
    yaw_inertia: float = _field(1627.0, 200.0, 10000.0, "kg m²", "yaw moment of inertia of the whole vehicle")
    wheel_inertia: float = _field(4.07, 0.2, 10.0, "kg m²", "spin inertia of one wheel")
    wheel_radius: float = _field(0.33, 0.15, 0.6, "m", "rolling radius Rw")
    lf: float = _field(1.0, 0.3, 3.0, "m", "CG to front axle")
    lr: float = _field(1.45, 0.3, 3.0, "m", "CG to rear axle")
    half_track_front: float = _field(0.78, 0.4, 1.2, "m", "half front track Tf")
    half_track_rear: float = _field(0.77, 0.4, 1.2, "m", "half rear track Tr")
    # --- documented defaults (research notes, vehicle and tires §1.5(c)) ---
    unsprung_mass_front: float = _field(40.0, 5.0, 150.0, "kg", "unsprung mass of one front corner")
    unsprung_mass_rear: float = _field(38.0, 5.0, 150.0, "kg", "unsprung mass of one rear corner")
    cg_height: float = _field(0.55, 0.2, 1.5, "m", "height of the vehicle CG above ground at rest")
    roll_inertia: float = _field(450.0, 50.0, 5000.0, "kg m²", "sprung-mass roll inertia about its CG")
    pitch_inertia: float = _field(1500.0, 100.0, 10000.0, "kg m²", "sprung-mass pitch inertia about its CG")
    spring_front: float = _field(27000.0, 5000.0, 200000.0, "N/m", "suspension spring rate at one front wheel")
    spring_rear: float = _field(24000.0, 5000.0, 200000.0, "N/m", "suspension spring rate at one rear wheel")
    damper_front: float = _field(1800.0, 100.0, 20000.0, "N s/m", "suspension damping at one front wheel")
    damper_rear: float = _field(1500.0, 100.0, 20000.0, "N s/m", "suspension damping at one rear wheel")
    antiroll_front: float = _field(15000.0, 0.0, 200000.0, "N m/rad", "front anti-roll bar, per rad of axle roll")
    antiroll_rear: float = _field(5000.0, 0.0, 200000.0, "N m/rad", "rear anti-roll bar, per rad of axle roll")
    roll_centre_front: float = _field(0.08, 0.0, 0.5, "m", "front roll-centre height above ground")
    roll_centre_rear: float = _field(0.15, 0.0, 0.5, "m", "rear roll-centre height above ground")
    tire_vertical_stiffness: float = _field(200000.0, 50000.0, 1000000.0, "N/m", "tire radial stiffness")
    tire_vertical_damping: float = _field(200.0, 0.0, 10000.0, "N s/m", "tire radial damping")
    tire_unloaded_radius: float = _field(0.345, 0.15, 0.7, "m", "unloaded tire radius (vertical model)")
    relaxation_length_long: float = _field(0.25, 0.02, 2.0, "m", "longitudinal relaxation length")
    relaxation_length_lat: float = _field(0.5, 0.02, 2.0, "m", "lateral relaxation length")
    low_speed_damping_speed: float = _field(3.0, 0.1, 10.0, "m/s", "speed below which tire low-speed damping fades in")
    low_speed_damping: float = _field(0.03, 0.0, 1.0, "s/m", "tire low-speed damping: slip added per m/s of slip velocity at standstill")
    drag_coefficient: float = _field(0.30, 0.0, 2.0, "-", "aerodynamic drag coefficient Cd")
    frontal_area: float = _field(2.2, 0.5, 10.0, "m²", "frontal area A")
    air_density: float = _field(1.204, 0.5, 1.5, "kg/m³", "air density")
    rolling_resistance: float = _field(0.013, 0.0, 0.05, "-", "rolling-resistance coefficient fr")
    rolling_resistance_speed: float = _field(1.0, 0.01, 10.0, "rad/s", "wheel speed over which the rolling-resistance sign is smoothed (tanh)")
    brake_time_constant: float = _field(0.02, 0.001, 0.5, "s", "brake actuator first-order lag")
    brake_rate_limit: float = _field(20000.0, 100.0, 1.0e6, "N m/s", "brake torque rate limit")
    brake_max_front: float = _field(2500.0, 100.0, 10000.0, "N m", "maximum brake torque, front wheel")
    brake_max_rear: float = _field(1500.0, 100.0, 10000.0, "N m", "maximum brake torque, rear wheel")
    brake_stiction_time: float = _field(0.002, 0.0005, 0.1, "s", "time constant with which a holding brake stops a wheel (stiction regularisation)")
    steer_time_constant: float = _field(0.05, 0.005, 1.0, "s", "first-order steering actuator time constant")
    steer_max: float = _field(0.6, 0.05, 1.2, "rad", "largest road-wheel angle accepted")
    ackermann: float = _field(0.0, 0.0, 1.0, "-", "Ackermann fraction (0 parallel steer, 1 full Ackermann)")
    standstill_speed: float = _field(0.05, 0.001, 0.5, "m/s", "speed below which a vehicle is held at standstill")

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            lo, hi = f.metadata["range"]
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"VehicleParams.{f.name} must be a finite number, got {value!r}")
            if not lo <= value <= hi:
                raise ValueError(
                    f"VehicleParams.{f.name} = {value} is outside its valid range [{lo}, {hi}] {f.metadata['unit']}"
                )
        if self.tire_unloaded_radius <= self.wheel_radius * 0.9:
            raise ValueError(
                "VehicleParams.tire_unloaded_radius must exceed 0.9 * wheel_radius "
                f"({0.9 * self.wheel_radius:.3f} m), got {self.tire_unloaded_radius}"
            )
        for name, load in zip(("front", "rear"), self.static_wheel_loads[::2]):
            deflection = load / self.tire_vertical_stiffness
            if deflection >= 0.5 * self.tire_unloaded_radius:
                raise ValueError(
                    f"VehicleParams.tire_vertical_stiffness too low: static {name} tire deflection "
                    f"{deflection:.3f} m exceeds half the unloaded radius"
                )
        if self.sprung_cg_height <= self.wheel_radius * 0.5:
            raise ValueError("VehicleParams.cg_height is too low for the given unsprung masses and wheel radius")

    @classmethod
    def paper_sedan(cls) -> "VehicleParams":
        """The source paper's car (Table 1) with the documented defaults."""
        return cls()

    def replace(self, **changes: float) -> "VehicleParams":
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    # ----- derived quantities -----
    @property
    def wheelbase(self) -> float:
        return self.lf + self.lr

    @property
    def unsprung_masses(self) -> np.ndarray:
        """Unsprung mass per corner (fl, fr, rl, rr), kg."""
        f, r = self.unsprung_mass_front, self.unsprung_mass_rear
        return np.array([f, f, r, r])

    @property
    def sprung_mass(self) -> float:
        return self.mass - float(self.unsprung_masses.sum())

    @property
    def corner_x(self) -> np.ndarray:
        """Longitudinal corner positions from the vehicle CG, m (fl, fr, rl, rr)."""
        return np.array([self.lf, self.lf, -self.lr, -self.lr])

    @property
    def corner_y(self) -> np.ndarray:
        """Lateral corner positions from the vehicle CG, m (left positive)."""
        tf, tr = self.half_track_front, self.half_track_rear
        return np.array([tf, -tf, tr, -tr])

    @property
    def sprung_cg_x(self) -> float:
        """Longitudinal offset of the sprung-mass CG from the vehicle CG, m."""
        return -float(self.unsprung_masses @ self.corner_x) / self.sprung_mass

    @property
    def sprung_cg_height(self) -> float:
        """Sprung-mass CG height at rest such that the whole vehicle's CG is at cg_height, m."""
        mu = float(self.unsprung_masses.sum())
        return (self.mass * self.cg_height - mu * self.wheel_radius) / self.sprung_mass

    @property
    def static_wheel_loads(self) -> np.ndarray:
        """Static vertical tire loads (fl, fr, rl, rr), N: m g Lr / (2L) front, m g Lf / (2L) rear."""
        w = self.mass * GRAVITY / (2.0 * self.wheelbase)
        return np.array([w * self.lr, w * self.lr, w * self.lf, w * self.lf])

    @property
    def brake_max(self) -> np.ndarray:
        return np.array([self.brake_max_front, self.brake_max_front, self.brake_max_rear, self.brake_max_rear])

    @property
    def rotating_mass(self) -> float:
        """Translational mass equivalent of the four wheels' spin inertia, Σ Iw / Rw², kg."""
        return 4.0 * self.wheel_inertia / self.wheel_radius**2

    def static_state(self) -> dict[str, np.ndarray]:
        """Static equilibrium at rest: sprung height, wheel-centre heights and spring free lengths."""
        fz = self.static_wheel_loads
        zu = self.tire_unloaded_radius - fz / self.tire_vertical_stiffness
        f_sus = fz - self.unsprung_masses * GRAVITY
        k = np.array([self.spring_front, self.spring_front, self.spring_rear, self.spring_rear])
        h_s = self.sprung_cg_height
        length = h_s - zu  # body corners level at rest: z_s,i = Z
        return {"Z": np.array(h_s), "zu": zu, "free_length": length + f_sus / k}

    def to_array(self) -> np.ndarray:
        """Pack into the flat float64 array read by the compiled kernels (layout in ``layout.py``)."""
        p = np.zeros(L.NP)
        st = self.static_state()
        p[L.P_M] = self.mass
        p[L.P_MS] = self.sprung_mass
        p[L.P_MU : L.P_MU + 4] = self.unsprung_masses
        p[L.P_CX : L.P_CX + 4] = self.corner_x
        p[L.P_CY : L.P_CY + 4] = self.corner_y
        p[L.P_XS] = self.sprung_cg_x
        p[L.P_HS] = self.sprung_cg_height
        p[L.P_IX] = self.roll_inertia
        p[L.P_IY] = self.pitch_inertia
        p[L.P_IZ] = self.yaw_inertia
        p[L.P_IW] = self.wheel_inertia
        p[L.P_RW] = self.wheel_radius
        p[L.P_R0] = self.tire_unloaded_radius
        p[L.P_KS : L.P_KS + 4] = [self.spring_front] * 2 + [self.spring_rear] * 2
        p[L.P_CS : L.P_CS + 4] = [self.damper_front] * 2 + [self.damper_rear] * 2
        p[L.P_L0 : L.P_L0 + 4] = st["free_length"]
        p[L.P_KARB_F] = self.antiroll_front
        p[L.P_KARB_R] = self.antiroll_rear
        p[L.P_HRC_F] = self.roll_centre_front
        p[L.P_HRC_R] = self.roll_centre_rear
        p[L.P_KT] = self.tire_vertical_stiffness
        p[L.P_CT] = self.tire_vertical_damping
        p[L.P_AERO] = 0.5 * self.air_density * self.drag_coefficient * self.frontal_area
        p[L.P_FR] = self.rolling_resistance
        p[L.P_WRR] = self.rolling_resistance_speed
        p[L.P_SIGX] = self.relaxation_length_long
        p[L.P_SIGY] = self.relaxation_length_lat
        p[L.P_VLS] = self.low_speed_damping_speed
        p[L.P_CLS] = self.low_speed_damping
        p[L.P_TAUB] = self.brake_time_constant
        p[L.P_RATEB] = self.brake_rate_limit
        p[L.P_TBMAX : L.P_TBMAX + 4] = self.brake_max
        p[L.P_TAUS] = self.brake_stiction_time
        p[L.P_TAUD] = self.steer_time_constant
        p[L.P_ACK] = self.ackermann
        p[L.P_WB] = self.wheelbase
        p[L.P_VSTOP] = self.standstill_speed
        p[L.P_G] = GRAVITY
        return p

    def describe(self) -> list[tuple[str, float, str, str]]:
        """(name, value, unit, meaning) for every field, for documentation tables."""
        return [(f.name, getattr(self, f.name), f.metadata["unit"], f.metadata["doc"]) for f in fields(self)]
