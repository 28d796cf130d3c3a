"""Named braking manoeuvres (SPEC §7) and the :class:`Scenario` type for user-defined ones.

A scenario fixes the initial speed and heading (optionally a steady circle), the road's
friction map, the driver's brake demand and steering as functions of time, the duration,
and optionally a payload and a sensor-noise scale. ``REGISTRY[name].sample(rng)`` returns
a concrete :class:`Scenario`; fixed scenarios return themselves, ``random`` draws one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Union

import numpy as np

from abs_env.road import SURFACES, FrictionMap, as_friction_map
from abs_env.vehicle.params import GRAVITY, VehicleParams

FULL = "full"
"""Brake demand level meaning each wheel's actuator maximum (brake_max_front / _rear)."""


@dataclass(frozen=True)
class BrakeDemand:
    """Driver brake torque per wheel: 0 before `start`, a linear ramp over `ramp` s to `level`,
    held until `release` (s, None = never). level: N m for all wheels, four values, or "full"."""

    level: Union[float, tuple[float, float, float, float], str] = FULL
    ramp: float = 0.15
    start: float = 0.0
    release: float | None = None

    def __post_init__(self) -> None:
        if self.level != FULL:
            lv = np.broadcast_to(np.asarray(self.level, dtype=float), (4,))
            if not (np.isfinite(lv).all() and (lv >= 0).all()):
                raise ValueError(f"BrakeDemand.level must be 'full' or torques >= 0 N m, got {self.level!r}")
        if not (self.ramp >= 0 and self.start >= 0 and (self.release is None or self.release >= self.start)):
            raise ValueError("BrakeDemand needs ramp >= 0, start >= 0 and release >= start")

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

    def angle_at(self, t: float) -> float:
        return self.angle if t >= self.start else self.initial


@dataclass(frozen=True)
class Scenario:
    """One concrete manoeuvre. speed m/s, heading rad, duration s, payload kg.

    brake: a BrakeDemand or a function t -> (4,) N m; steer: a SteerProfile or a function t -> rad.
    turn_radius (m, > 0 left turn): start on a steady circle at `speed` (the steering then
    holds the trimmed angle); passthrough: the driver's demand reaches the brakes unmodulated
    (the action is ignored: an estimator test).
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

    def __post_init__(self) -> None:
        if not 0.0 < self.speed <= 70.0:
            raise ValueError(f"Scenario {self.name!r}: speed must be in (0, 70] m/s, got {self.speed}")
        if not 0.0 < self.duration <= 600.0:
            raise ValueError(f"Scenario {self.name!r}: duration must be in (0, 600] s, got {self.duration}")
        if not 0.0 <= self.payload <= 1000.0:
            raise ValueError(f"Scenario {self.name!r}: payload must be in [0, 1000] kg, got {self.payload}")
        if not 0.0 <= self.noise_scale <= 10.0:
            raise ValueError(f"Scenario {self.name!r}: noise_scale must be in [0, 10], got {self.noise_scale}")
        if self.turn_radius is not None and abs(self.turn_radius) < 10.0:
            raise ValueError(f"Scenario {self.name!r}: |turn_radius| must be >= 10 m, got {self.turn_radius}")
        as_friction_map(self.road)

    def sample(self, rng: np.random.Generator) -> "Scenario":
        return self

    def brake_torque(self, t: float, brake_max: np.ndarray) -> np.ndarray:
        """Driver demand (4,) N m at time t, never above the actuator limits brake_max."""
        if isinstance(self.brake, BrakeDemand):
            return self.brake.torque(t, brake_max)
        demand = np.broadcast_to(np.asarray(self.brake(t), dtype=float), (4,))
        if not (np.isfinite(demand).all() and (demand >= 0).all()):
            raise ValueError(f"Scenario {self.name!r}: brake demand at t={t} must be finite torques >= 0, got {demand}")
        return np.minimum(demand, brake_max)

    def steer_angle(self, t: float) -> float:
        """Driver's road-wheel angle (rad) at time t (ignored while a turn_radius trim holds the wheel)."""
        angle = self.steer.angle_at(t) if isinstance(self.steer, SteerProfile) else float(self.steer(t))
        if not np.isfinite(angle):
            raise ValueError(f"Scenario {self.name!r}: steering at t={t} is not finite")
        return angle

    @property
    def friction_map(self) -> FrictionMap:
        return as_friction_map(self.road)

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

