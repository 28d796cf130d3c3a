"""Bounds on efficiency below the ideal stop of SPEC §8, from the plant's brake apply.

The ideal applies the driver's demand at once. A controller can only lower the demand (the
command is min(command, demand)), and in the plant the demand reaches the tyre through the
brake's lag, the control step's hold, the tyre's relaxation and the wheel's own spin-down. Two
bounds follow, each the ideal stop with the demand arriving ``delay`` s late:

- the **actuation bound**: delay = brake time constant + half a control period (what a lag
  and a hold cost a ramp, the tyre aside);
- the **apply bound**: delay = the apply of the plant, measured: truth-fed PI at the dry peak
  slip passes the demand until its wheels reach that slip, then holds every tyre within 1 %
  of its peak friction to the cut-off, so it stops as short as the plant allows on dry asphalt;
  the delay that makes the ideal stop as long is the plant's apply. A scenario that starts
  with the same apply (same speed, surface and ramp) cannot beat its own delayed ideal.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from scipy.optimize import brentq

import abs_env
from abs_env.metrics import ideal_distance, surface_peak
from abs_env.road import SURFACE_NAMES, SURFACES
from abs_env.scenarios import REGISTRY
from abs_env.tires import get_tire
from abs_env.vehicle import VehicleParams
from agents.controllers import make_controller
from agents.harness import CONTROL_DT


@dataclass(frozen=True)
class Apply:
    """The measured apply on dry asphalt: its delay (s), the stop's efficiency and the lowest
    friction use of any wheel after 0.25 s above 3 m/s, as a fraction of the peak friction."""

    delay: float
    efficiency: float
    friction_use: float


def measure_apply(seed: int = 0) -> Apply:
    """Truth-fed PI at the dry peak slip (0.15, fixed) on ``straight_dry``; see the module docstring."""
    env = gym.make(abs_env.ENV_ID, scenario="straight_dry", obs_mode="true")
    obs, _ = env.reset(seed=seed)
    controller = make_controller("pi_slip", target_slip=0.15, follow_surface=False)
    car, tire = VehicleParams.paper_sedan(), get_tire("sti")
    mu_peak = surface_peak(tire, float(car.static_wheel_loads.mean()), SURFACES["dry_asphalt"],
                           SURFACE_NAMES.index("dry_asphalt"))[1]
    use = 1.0
    while True:
        obs, _, terminated, truncated, info = env.step(controller.predict(obs)[0])
        t = info["true"]
        if t["t"] > 0.25 and t["vx"] > 3.0:
            use = min(use, float(np.min(t["Fx"] / t["Fz"])) / mu_peak)
        if terminated or truncated:
            break
    m = info["episode_metrics"]
    dry = REGISTRY["straight_dry"]
    delay = brentq(lambda d: ideal_distance(dry, tire, car, delay=d) - m["stopping_distance"], 0.0, 0.3, xtol=1e-6)
    return Apply(float(delay), float(m["efficiency"]), use)


def bound(scenario: str, delay: float) -> float:
    """ideal_distance / ideal_distance(delay) of a named scenario, default car and tyre."""
    s, car, tire = REGISTRY[scenario], VehicleParams.paper_sedan(), get_tire("sti")
    return ideal_distance(s, tire, car) / ideal_distance(s, tire, car, delay=delay)


def table(apply: Apply) -> str:
    """Markdown: per named scenario (not `paper`, `random`) the ideal stop and both bounds."""
    actuation = VehicleParams.paper_sedan().brake_time_constant + CONTROL_DT / 2
    lines = [f"Apply measured on straight_dry (truth-fed pi_slip at slip 0.15): efficiency {apply.efficiency:.4f}, "
             f"every tyre at >= {apply.friction_use:.4f} of its peak after 0.25 s; equivalent delay "
             f"{1000 * apply.delay:.1f} ms (actuation alone: {1000 * actuation:.0f} ms).", "",
             "| scenario | ideal_distance [m] | actuation bound | apply bound |", "|---|---:|---:|---:|"]
    car, tire = VehicleParams.paper_sedan(), get_tire("sti")
    for name, s in REGISTRY.items():
        if name in ("paper", "random"):
            continue
        lines.append(f"| {name} | {ideal_distance(s, tire, car):.2f} | {bound(name, actuation):.4f} | "
                     f"{bound(name, apply.delay):.4f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """``abs-env bounds``: print the table."""
    import argparse

    parser = argparse.ArgumentParser(prog="abs-env bounds", allow_abbrev=False,
                                     description="Efficiency bounds from the plant's brake apply (agents.bounds).")
    parser.add_argument("--seed", type=int, default=0, help="noise seed of the measured apply (default 0)")
    args = parser.parse_args(argv)
    print(table(measure_apply(args.seed)))
