"""Estimator timings (SPEC §11): ``python -m estimators.bench``.

Every figure is the median over ``repeats`` blocks of back-to-back steps (after a warm-up
that includes compilation), in µs per vehicle-step, with the counted flops of
:mod:`estimators.flops` beside it. Targets (2-core CI machine): SR-EKF ≤ 15 µs for one
vehicle, ≤ 3 µs per vehicle at N = 1024.
"""

from __future__ import annotations

import time

import numpy as np

from . import flops
from .baselines import FilterpyEKF, FilterpyUKF, ReferenceVelocity
from .srekf import SquareRootEKF

TARGETS = {("SquareRootEKF", 1): 15.0, ("SquareRootEKF", 1024): 3.0}


def _inputs(N: int):
    y = np.tile([-6.0, 0.5, 0.02, 57.0, 57.5, 56.5, 57.0], (N, 1))
    return np.full((N, 4), 700.0), y, np.full(N, 0.01)


def _median_us(est, N: int, steps: int, repeats: int) -> float:
    Tb, y, d = _inputs(N)
    est.reset(vx0=20.0)
    est.step(Tb, y, d)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            est.step(Tb, y, d)
        times.append((time.perf_counter() - t0) / (steps * N) * 1e6)
    return float(np.median(times))


def run(repeats: int = 7, variant: str = "observable") -> list[dict]:
    """Time every estimator; one dict per row (estimator, N, dtype, µs per vehicle-step, flops, target)."""
    counted = {"SquareRootEKF": flops.count_srekf_step(variant)["total"], "FilterpyEKF": flops.filterpy_ekf_flops(
        p=SquareRootEKF(variant=variant).n_meas), "FilterpyUKF": flops.filterpy_ukf_flops(
        p=SquareRootEKF(variant=variant).n_meas), "ReferenceVelocity": None}  # fmt: skip
    cases = [(SquareRootEKF, 1, np.float64, 2000), (SquareRootEKF, 1, np.float32, 2000),
             (SquareRootEKF, 1024, np.float64, 20), (SquareRootEKF, 1024, np.float32, 20),
             (FilterpyEKF, 1, None, 100), (FilterpyUKF, 1, None, 20), (ReferenceVelocity, 1, None, 2000),
             (ReferenceVelocity, 1024, None, 200)]  # fmt: skip
    rows = []
    for cls, N, dtype, steps in cases:
        kwargs = {"variant": variant, "num_vehicles": N}
        if dtype is not None:
            kwargs["dtype"] = dtype
        est = cls(**kwargs)
        rows.append({"estimator": cls.__name__, "N": N, "dtype": np.dtype(dtype or np.float64).name,
                     "us_per_vehicle_step": _median_us(est, N, steps, repeats), "flops": counted[cls.__name__],
                     "target_us": TARGETS.get((cls.__name__, N))})  # fmt: skip
    return rows


def markdown(rows: list[dict]) -> str:
    """The timing table as Markdown."""
    lines = ["| estimator | N | dtype | µs / vehicle-step (median) | target µs | counted flops / step |",
             "|---|---:|---|---:|---:|---:|"]  # fmt: skip
    for r in rows:
        target = "" if r["target_us"] is None else f"≤ {r['target_us']:g}"
        fl = "" if r["flops"] is None else f"{r['flops']:,}"
        lines.append(f"| {r['estimator']} | {r['N']} | {r['dtype']} | {r['us_per_vehicle_step']:.2f} | {target} | {fl} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(run()))
    print()
    print(flops.markdown(flops.table()))
