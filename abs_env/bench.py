"""Performance benchmarks: ``python -m abs_env.bench plant`` (or ``abs-env bench plant``).

Timings are medians over repeated runs on a warm (compiled) kernel; the machine is shared,
so compare numbers from one run only.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from abs_env.vehicle import Vehicle

CONTROL_SUBSTEPS = 10  # one 10 ms control step at physics_dt = 1 ms


def _time_steps(n: int, repeats: int, min_time: float) -> float:
    """Median wall time (s) of one control step for n vehicles braking on dry asphalt."""
    car = Vehicle(num_vehicles=n)
    brake = np.full((n, 4), 400.0)
    steer = np.zeros(n)
    car.reset(speed=27.8)
    car.step(brake, steer, CONTROL_SUBSTEPS)  # compile / warm up
    loops = 1
    while True:  # choose a loop count that takes at least min_time
        t0 = time.perf_counter()
        for _ in range(loops):
            car.step(brake, steer, CONTROL_SUBSTEPS)
        if time.perf_counter() - t0 >= min_time:
            break
        loops *= 2
    samples = []
    for _ in range(repeats):
        car.reset(speed=27.8)
        t0 = time.perf_counter()
        for _ in range(loops):
            car.step(brake, steer, CONTROL_SUBSTEPS)
        samples.append((time.perf_counter() - t0) / loops)
    return float(np.median(samples))


def bench_plant(sizes: tuple[int, ...] = (1, 1024), repeats: int = 7, min_time: float = 0.2) -> list[dict]:
    """µs per vehicle per 10 ms control step and the real-time factor for each batch size."""
    rows = []
    for n in sizes:
        step = _time_steps(n, repeats, min_time)
        rows.append({
            "vehicles": n,
            "us_per_step": step * 1e6,
            "us_per_vehicle": step * 1e6 / n,
            "real_time_factor": 0.01 * n / step,
        })
    return rows


def format_plant(rows: list[dict]) -> str:
    lines = [
        f"Plant: one 10 ms control step = {CONTROL_SUBSTEPS} RK4 substeps of 1 ms, 16-DOF, STI tire "
        f"(numba {numba.__version__}, {numba.get_num_threads()} threads)",
        "",
        "| vehicles N | µs per step | µs per vehicle | real-time factor (vehicle-seconds per second) |",
        "|---:|---:|---:|---:|",
    ]
    lines += [f"| {r['vehicles']} | {r['us_per_step']:.1f} | {r['us_per_vehicle']:.2f} | {r['real_time_factor']:.0f} |"
              for r in rows]
    return "\n".join(lines)


TARGETS = ("plant",)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="abs-env bench", description="Performance benchmarks (medians).")
    parser.add_argument("target", choices=TARGETS, nargs="?", default="plant")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.target == "plant":
        print(format_plant(bench_plant(repeats=args.repeats)))


if __name__ == "__main__":
    main()
