"""Named braking manoeuvres (SPEC §7) and the :class:`Scenario` type for user-defined ones.

A scenario fixes the initial speed and heading (optionally a steady circle), the road's
friction map, the driver's brake demand and steering as functions of time, the duration,
and optionally a payload and a sensor-noise scale. ``REGISTRY[name].sample(rng)`` returns
a concrete :class:`Scenario`; fixed scenarios return themselves, ``random`` draws one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable, Union

import numpy as np

from abs_env.checks import real, real_array
from abs_env.road import MAX_SLOPE, SURFACES, FrictionMap, as_friction_map
from abs_env.vehicle.params import GRAVITY, VehicleParams

FULL = "full"
"""Brake demand level meaning each wheel's actuator maximum (brake_max_front / _rear)."""
MIN_SPEED = 0.1
"""m/s: a scenario's speed must exceed this (``abs_env.metrics.STOP_SPEED``, where a stop counts as
done), so that its ideal stopping distance, the reward's denominator, is positive."""
MAX_SPEED = 70.0


def _torques(name: str, value) -> np.ndarray:
    """A brake torque (N m) for all wheels or four of them, as (4,) float64: real, finite, >= 0."""
    try:
        arr = real_array(name, value)
        lv = np.broadcast_to(arr, (4,))
    except ValueError:
        raise ValueError(f"{name} must be a torque >= 0 N m or four of them (shape () or (4,)), got {value!r}") from None
    if not (np.isfinite(lv).all() and (lv >= 0).all()):
        raise ValueError(f"{name} must be finite torques >= 0 N m, got {value!r}")
    return lv


def _angle(name: str, value) -> float:
    """A road-wheel angle (rad): a finite real number (or a numpy array of one)."""
    if isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in "iuf":
        value = value.reshape(()).item()
    return real(name, value)


@dataclass(frozen=True)
class BrakeDemand:
    """Driver brake torque per wheel: 0 before `start`, a linear ramp over `ramp` s to `level`,
    held until `release` (s, None = never). level: N m for all wheels, four values, or "full"."""

    level: Union[float, tuple[float, float, float, float], str] = FULL
    ramp: float = 0.15
    start: float = 0.0
    release: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.level, str):
            if self.level != FULL:
                raise ValueError(f"BrakeDemand.level must be {FULL!r} or torques >= 0 N m, got {self.level!r}")
        else:
            _torques("BrakeDemand.level", self.level)
        real("BrakeDemand.ramp", self.ramp, 0.0)
        real("BrakeDemand.start", self.start, 0.0)
        if self.release is not None:
            real("BrakeDemand.release", self.release, float(self.start), finite=False)

    def torque(self, t: float, brake_max: np.ndarray) -> np.ndarray:
        """Demand (4,) N m at time t for a car whose actuator limits are brake_max (4,)."""
        level = brake_max if self.level == FULL else np.broadcast_to(np.asarray(self.level, dtype=float), (4,))
        if t < self.start or (self.release is not None and t >= self.release):
            return np.zeros(4)
        frac = 1.0 if self.ramp == 0 else min((t - self.start) / self.ramp, 1.0)
        return frac * np.minimum(level, brake_max)


@dataclass(frozen=True)
class SteerProfile:
    """Road-wheel angle: `initial` until `start` (s), then `angle` (rad, > 0 left); a held step."""

    angle: float = 0.0
    start: float = 0.0
    initial: float = 0.0

    def __post_init__(self) -> None:
        real("SteerProfile.angle", self.angle)
        real("SteerProfile.start", self.start, 0.0)
        real("SteerProfile.initial", self.initial)

    def angle_at(self, t: float) -> float:
        return self.angle if t >= self.start else self.initial


@dataclass(frozen=True)
class Scenario:
    """One concrete manoeuvre. speed m/s, heading rad, duration s, payload kg.

    brake: a BrakeDemand or a function t -> (4,) N m; steer: a SteerProfile or a function t -> rad.
    turn_radius (m, > 0 left turn): start on a steady circle at `speed` (the steering then
    holds the trimmed angle); passthrough: the driver's demand reaches the brakes unmodulated
    (the action is ignored: an estimator test). grade, bank (rad): the road's slope, > 0 rising
    along world +x and to world +y (``abs_env.road.FrictionMap``: a 10 % downhill for a car
    heading 0 is grade = -atan(0.1)); they set the slope of a road given by name or friction, or
    of a FrictionMap that has none of its own. The steady-circle trim is that of a level road.

    Ranges (each a real number, numpy scalars included; bools, strings and NaN are a
    ValueError naming the field): speed in (MIN_SPEED, MAX_SPEED] = (0.1, 70] m/s, duration in
    (0, 600] s, payload in [0, 1000] kg, noise_scale in [0, 10], heading finite, turn_radius None
    or finite with |turn_radius| >= 10 m, |grade| and |bank| <= ``abs_env.road.MAX_SLOPE``. A brake or steer function is called once at t = 0 here
    (and then at every control step): it must return a torque >= 0 or four (shape () or (4,)),
    respectively one finite angle.
    """

    name: str
    description: str
    speed: float
    road: Union[str, float, FrictionMap]
    duration: float
    brake: Union[BrakeDemand, Callable[[float], np.ndarray]] = field(default_factory=BrakeDemand)
    steer: Union[SteerProfile, Callable[[float], float]] = field(default_factory=SteerProfile)
    heading: float = 0.0
    turn_radius: float | None = None
    payload: float = 0.0
    noise_scale: float = 1.0
    passthrough: bool = False
    grade: float = 0.0
    bank: float = 0.0

    def __post_init__(self) -> None:
        where = f"Scenario {self.name!r}"
        numbers = {  # stored as floats (a numpy scalar too)
            "speed": real(f"{where}: speed (m/s)", self.speed, MIN_SPEED, MAX_SPEED, lo_open=True),
            "duration": real(f"{where}: duration (s)", self.duration, 0.0, 600.0, lo_open=True),
            "payload": real(f"{where}: payload (kg)", self.payload, 0.0, 1000.0),
            "noise_scale": real(f"{where}: noise_scale", self.noise_scale, 0.0, 10.0),
            "heading": real(f"{where}: heading (rad)", self.heading),
            "grade": real(f"{where}: grade (rad)", self.grade, -MAX_SLOPE, MAX_SLOPE),
            "bank": real(f"{where}: bank (rad)", self.bank, -MAX_SLOPE, MAX_SLOPE),
        }
        if self.turn_radius is not None:
            numbers["turn_radius"] = real(f"{where}: turn_radius (m)", self.turn_radius)
            if abs(self.turn_radius) < 10.0:
                raise ValueError(f"{where}: |turn_radius| must be >= 10 m, got {self.turn_radius}")
        for key, value in numbers.items():
            object.__setattr__(self, key, value)
        if not isinstance(self.passthrough, (bool, np.bool_)):
            raise ValueError(f"{where}: passthrough must be a bool, got {self.passthrough!r}")
        road = as_friction_map(self.road)
        if (self.grade or self.bank) and road.has_slope:
            raise ValueError(f"{where}: grade and bank set both here and in the road's FrictionMap; set the slope "
                             f"in one place")
        if not isinstance(self.brake, BrakeDemand):
            if not callable(self.brake):
                raise ValueError(f"{where}: brake must be a BrakeDemand or a function t -> torques, got {self.brake!r}")
            self.brake_torque(0.0, np.full(4, np.inf))
        if not isinstance(self.steer, SteerProfile):
            if not callable(self.steer):
                raise ValueError(f"{where}: steer must be a SteerProfile or a function t -> rad, got {self.steer!r}")
            self.steer_angle(0.0)

    def sample(self, rng: np.random.Generator) -> "Scenario":
        return self

    def brake_torque(self, t: float, brake_max: np.ndarray) -> np.ndarray:
        """Driver demand (4,) N m at time t, never above the actuator limits brake_max."""
        if isinstance(self.brake, BrakeDemand):
            return self.brake.torque(t, brake_max)
        demand = _torques(f"Scenario {self.name!r}: the brake function's demand at t={t}", self.brake(t))
        return np.minimum(demand, brake_max)

    def steer_angle(self, t: float) -> float:
        """Driver's road-wheel angle (rad) at time t (ignored while a turn_radius trim holds the wheel)."""
        if isinstance(self.steer, SteerProfile):
            angle = self.steer.angle_at(t)
            if not np.isfinite(angle):
                raise ValueError(f"Scenario {self.name!r}: steering at t={t} is not finite")
            return angle
        return _angle(f"Scenario {self.name!r}: the steer function's angle at t={t}", self.steer(t))

    @property
    def friction_map(self) -> FrictionMap:
        """The road as a FrictionMap, with the scenario's grade and bank where it sets them."""
        road = as_friction_map(self.road)
        if self.grade or self.bank:
            road = dataclasses.replace(road, grade=self.grade, bank=self.bank)
        return road

    def vehicle_params(self, base: VehicleParams) -> VehicleParams:
        """`base` with the payload added at the CG (yaw and pitch inertia grow with a 0.8 m radius of gyration)."""
        if self.payload == 0.0:
            return base
        k = self.payload * 0.8**2
        return base.replace(mass=base.mass + self.payload, yaw_inertia=base.yaw_inertia + k,
                            pitch_inertia=base.pitch_inertia + k)


def _straight(name: str, surface: str, kmh: float, description: str) -> Scenario:
    speed = kmh / 3.6
    mu = SURFACES[surface]
    return Scenario(name, description, speed, surface, duration=_stop_time(speed, mu))


def _stop_time(speed: float, mu: float) -> float:
    """Generous episode length (s): a locked-wheel stop at 80 % of the peak friction, plus 2 s."""
    return float(np.ceil(speed / (0.8 * mu * GRAVITY) + 2.0))


@dataclass(frozen=True)
class RandomScenario:
    """Domain randomisation: surface and friction map, 40-130 km/h, payload 0-300 kg,
    straight or on a circle, sensor noise scale 0.5-2."""

    name: str = "random"
    description: str = "domain randomisation: surface and map, 40–130 km/h, payload 0–300 kg, straight or curved, noise 0.5–2"

    def sample(self, rng: np.random.Generator) -> Scenario:
        names = list(SURFACES)
        speed = rng.uniform(40.0, 130.0) / 3.6
        a, b = rng.choice(len(names), size=2)
        kind = rng.integers(4)
        if kind == 0:
            road: FrictionMap | str = names[a]
        elif kind == 1:
            road = FrictionMap.mu_jump(names[a], names[b], float(rng.uniform(5.0, 60.0)))
        elif kind == 2:
            road = FrictionMap.split(names[a], names[b])
        else:
            x0 = float(rng.uniform(5.0, 40.0))
            road = FrictionMap.patches(names[a], [(x0, x0 + float(rng.uniform(5, 30)), -10.0, 10.0, names[b])])
        mu_low = min(SURFACES[names[a]], SURFACES[names[b]])
        radius = None
        if rng.random() < 0.3:  # curved: lateral acceleration at most 60 % of the lower peak friction
            min_radius = speed**2 / (0.6 * mu_low * GRAVITY)
            radius = float(max(min_radius, 50.0) * rng.uniform(1.0, 3.0) * rng.choice([-1.0, 1.0]))
        return Scenario(
            "random", self.description, speed, road, duration=_stop_time(speed, mu_low),
            turn_radius=radius, payload=float(rng.uniform(0.0, 300.0)), noise_scale=float(rng.uniform(0.5, 2.0)),
        )


PAPER = Scenario(
    "paper",
    "80 km/h; 700 N·m on all wheels from t = 0; steer 0.05 rad left at 1.5 s; release at 2.0 s; "
    "dry → wet asphalt at 1.0 s; 3 s; driver demand passes unmodulated (an estimator test)",
    80 / 3.6, FrictionMap.time_change("dry_asphalt", "wet_asphalt", 1.0), duration=3.0,
    brake=BrakeDemand(level=700.0, ramp=0.0, release=2.0), steer=SteerProfile(angle=0.05, start=1.5),
    passthrough=True,
)

REGISTRY: dict[str, Union[Scenario, RandomScenario]] = {
    "paper": PAPER,
    "straight_dry": _straight("straight_dry", "dry_asphalt", 100, "ISO 21994-like: 100 km/h, dry asphalt, full braking (0.15 s ramp) to standstill"),
    "straight_wet": _straight("straight_wet", "wet_asphalt", 100, "ISO 21994-like: 100 km/h, wet asphalt, full braking to standstill"),
    "straight_snow": _straight("straight_snow", "snow", 100, "ISO 21994-like: 100 km/h, snow, full braking to standstill"),
    "straight_ice": _straight("straight_ice", "ice", 50, "ISO 21994-like: 50 km/h, ice, full braking to standstill"),
    "braking_in_turn": Scenario(
        "braking_in_turn", "ISO 7975-like: steady circle R = 100 m at 20 m/s (ay = 4 m/s²), full braking, steering held",
        20.0, "dry_asphalt", duration=6.0, turn_radius=100.0,
    ),
    "split_mu": Scenario(
        "split_mu", "100 km/h, left wheels dry asphalt, right wheels snow, steering held at 0",
        100 / 3.6, FrictionMap.split("dry_asphalt", "snow"), duration=_stop_time(100 / 3.6, SURFACES["snow"]),
    ),
    "mu_jump_high_low": Scenario(
        "mu_jump_high_low", "100 km/h on dry asphalt, snow from x = 20 m",
        100 / 3.6, FrictionMap.mu_jump("dry_asphalt", "snow", 20.0), duration=_stop_time(100 / 3.6, SURFACES["snow"]),
    ),
    "mu_jump_low_high": Scenario(
        "mu_jump_low_high", "80 km/h on snow, dry asphalt from x = 40 m",
        80 / 3.6, FrictionMap.mu_jump("snow", "dry_asphalt", 40.0), duration=_stop_time(80 / 3.6, SURFACES["snow"]),
    ),
    "random": RandomScenario(),
}
"""All named scenarios."""

NAMED = tuple(REGISTRY)


def get_scenario(scenario: Union[str, Scenario, RandomScenario]) -> Union[Scenario, RandomScenario]:
    """A registered scenario by name, or a user's Scenario object as it is."""
    if isinstance(scenario, (Scenario, RandomScenario)):
        return scenario
    if isinstance(scenario, str) and scenario in REGISTRY:
        return REGISTRY[scenario]
    raise ValueError(f"unknown scenario {scenario!r}; valid: {', '.join(REGISTRY)} (or an abs_env.scenarios.Scenario)")


def max_duration(scenario: Union[Scenario, RandomScenario]) -> float:
    """Longest episode the scenario can produce (s): for ``random``, its slowest draw; for another
    randomised scenario its ``max_duration`` (a number or a method) if it has one, else the longest
    of its ``names`` (a mix of named scenarios), else 600 s, the longest any Scenario may last."""
    if isinstance(scenario, Scenario):
        return scenario.duration
    own = getattr(scenario, "max_duration", None)
    if own is not None:
        return float(own() if callable(own) else own)
    if type(scenario) is RandomScenario:
        return _stop_time(130 / 3.6, min(SURFACES.values()))
    names = getattr(scenario, "names", None)
    if names:
        return max(max_duration(get_scenario(n)) for n in names)
    return 600.0


def describe() -> list[tuple[str, str]]:
    """(name, one-line description) of every registered scenario."""
    return [(name, s.description) for name, s in REGISTRY.items()]

