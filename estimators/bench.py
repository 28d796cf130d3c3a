"""Estimator timings (SPEC §11): ``python -m estimators.bench``.

Every figure is the median over ``repeats`` rounds, in µs per vehicle-step, with the fastest
round (how far the machine's speed spread the rounds) and the counted flops of
:mod:`estimators.flops` beside it; the targets are about the median. A round times one block of
back-to-back steps of every case in turn (after a warm-up step each, which includes
compilation), so that all rows' medians span the same stretch of time: a shared machine's speed
changes from second to second, and rows timed one after the other would each see a different
part of it. A step either
returns its results in new arrays in a new dict (``results`` "new dict") or writes them into
the dict of the step before (``out=``, "into out"). The targets are ratios to the filterpy EKF
step of one vehicle timed in the same rounds (:data:`RATIO_TARGETS`, :func:`ratios`): a ratio
moves much less than a time with a shared machine's speed.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from . import flops, outputs
from .baselines import FilterpyEKF, FilterpyUKF, ReferenceVelocity
from .srekf import SquareRootEKF

#: Targets: how many times faster than the filterpy EKF step of one vehicle a float64
#: ``SquareRootEKF`` vehicle-step is, with a new dict, for one vehicle and at N = 1024.
RATIO_TARGETS = {1: 15.0, 1024: 100.0}


def _inputs(N: int):
    y = np.tile([-6.0, 0.5, 0.02, 57.0, 57.5, 56.5, 57.0], (N, 1))
    return np.full((N, 4), 700.0), y, np.full(N, 0.01)


def _block_timer(est, N: int, steps: int, into_out: bool):
    """After a warm-up step: a function that times ``steps`` back-to-back steps of ``est`` (after
    one more, untimed), in µs per vehicle-step."""
    Tb, y, d = _inputs(N)
    est.reset(vx0=20.0)
    first = est.step(Tb, y, d)
    out = first if into_out else None

    def block() -> float:
        e, a, b, c, o = est, Tb, y, d, out  # locals, as in a user's loop
        e.step(a, b, c, o)  # untimed: brings this case's arrays back into the caches after the other cases
        t0 = time.perf_counter()
        for _ in range(steps):
            e.step(a, b, c, o)
        return (time.perf_counter() - t0) / (steps * N) * 1e6

    return block


def run(repeats: int = 7, variant: str = "observable") -> list[dict]:
    """Time every estimator; one dict per row (estimator, N, dtype, results, µs per vehicle-step: the
    median and the fastest round, flops, ratio target or None)."""
    counted = {"SquareRootEKF": flops.count_srekf_step(variant)["total"], "FilterpyEKF": flops.filterpy_ekf_flops(
        p=SquareRootEKF(variant=variant).n_meas), "FilterpyUKF": flops.filterpy_ukf_flops(
        p=SquareRootEKF(variant=variant).n_meas), "ReferenceVelocity": None}  # fmt: skip
    cases = [(SquareRootEKF, 1, np.float64, 2000, False), (SquareRootEKF, 1, np.float64, 2000, True),
             (SquareRootEKF, 1, np.float32, 2000, False), (SquareRootEKF, 1, np.float32, 2000, True),
             (SquareRootEKF, 1024, np.float64, 20, False), (SquareRootEKF, 1024, np.float32, 20, False),
             (FilterpyEKF, 1, None, 100, False), (FilterpyUKF, 1, None, 20, False),
             (ReferenceVelocity, 1, None, 2000, False), (ReferenceVelocity, 1024, None, 200, False)]  # fmt: skip
    rows, blocks = [], []
    for cls, N, dtype, steps, into_out in cases:
        kwargs = {"variant": variant, "num_vehicles": N}
        if dtype is not None:
            kwargs["dtype"] = dtype
        blocks.append(_block_timer(cls(**kwargs), N, steps, into_out))
        rows.append({"estimator": cls.__name__, "N": N, "dtype": np.dtype(dtype or np.float64).name,
                     "results": "into out" if into_out else "new dict", "flops": counted[cls.__name__],
                     "target_ratio": _ratio_target(cls.__name__, N, dtype, into_out)})  # fmt: skip
    times = [[] for _ in cases]
    for _ in range(repeats):
        for t, block in zip(times, blocks):
            t.append(block())
    for row, t in zip(rows, times):
        row["us_per_vehicle_step"] = float(np.median(t))
        row["fastest_us"] = float(np.min(t))
    return rows


def _ratio_target(name: str, N: int, dtype, into_out: bool) -> float | None:
    """The ratio target of a row of :func:`run` (:data:`RATIO_TARGETS`), None for the others."""
    if name != "SquareRootEKF" or dtype != np.float64 or into_out:
        return None
    return RATIO_TARGETS.get(N)


def _filterpy_us(rows: list[dict]) -> float | None:
    """The filterpy EKF row's median µs per step, None without that row."""
    return next((r["us_per_vehicle_step"] for r in rows if r["estimator"] == "FilterpyEKF"), None)


def ratios(rows: list[dict]) -> list[dict]:
    """The target rows of :func:`run` against the filterpy EKF row of the same run: the ratio of the
    medians (filterpy µs / SquareRootEKF µs per vehicle-step), its target and whether it is met."""
    ekf = _filterpy_us(rows)
    out = []
    for r in rows:
        if ekf is not None and r["target_ratio"] is not None:
            ratio = ekf / r["us_per_vehicle_step"]
            out.append({"N": r["N"], "us": r["us_per_vehicle_step"], "filterpy_us": ekf, "ratio": ratio,
                        "target": r["target_ratio"], "met": ratio >= r["target_ratio"]})  # fmt: skip
    return out


@njit(cache=True)
def _no_op(Tb, Y, steer, scalars, vectors, inn, X, S, G, prm, buf, rbuf):
    """Takes the one-vehicle kernel's arguments and does nothing: the cost of the call itself."""
    return 0


def split(repeats: int = 25, steps: int = 2000) -> list[dict]:
    """Where a one-vehicle float64 step goes: its parts timed alone, in the same rounds; each
    figure is the fastest of ``repeats`` blocks of ``steps`` calls, in µs per call."""
    est = SquareRootEKF()
    Tb, y, d = _inputs(1)
    est.reset(vx0=20.0)
    results = outputs.empty(1, est.n_meas)
    previous = est.step(Tb, y, d)
    kernel, state, (shape_s, shape_v, shape_i) = est._step, est._state, est._out_shapes
    parts = {
        "step(), in all": lambda: est.step(Tb, y, d),
        "step(..., out=previous result), in all": lambda: est.step(Tb, y, d, out=previous),
        "the compiled step, results preallocated": lambda: kernel(Tb, y, d, *results, *state),
        f"– of which calling a compiled no-op with the same {3 + len(results) + len(state)} arrays":
            lambda: _no_op(Tb, y, d, *results, *state),
        "the 19 result views in their two dictionaries": lambda: outputs.as_dicts(*results),
        "the three result arrays": lambda: (np.empty(shape_s), np.empty(shape_v), np.empty(shape_i)),
    }
    best = {}
    for name, f in parts.items():
        f()
        best[name] = np.inf
    for _ in range(repeats):
        for name, f in parts.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                f()
            best[name] = min(best[name], (time.perf_counter() - t0) / steps * 1e6)
    return [{"part": name, "us": us} for name, us in best.items()]


def split_markdown(rows: list[dict]) -> str:
    """The table of :func:`split` as Markdown."""
    lines = ["| one vehicle, float64: part | µs (fastest block) |", "|---|---:|"]
    return "\n".join(lines + [f"| {r['part']} | {r['us']:.2f} |" for r in rows])


def markdown(rows: list[dict]) -> str:
    """The timing table as Markdown, each row's speed-up over the filterpy EKF (one vehicle) beside
    it, then the two target ratios (:func:`ratios`) and whether they are met."""
    ekf = _filterpy_us(rows)
    lines = ["| estimator | N | dtype | results | µs / vehicle-step (median) | fastest round | filterpy EKF / this "
             "| target | counted flops / step |", "|---|---:|---|---|---:|---:|---:|---:|---:|"]  # fmt: skip
    for r in rows:
        target = "" if r["target_ratio"] is None else f"≥ {r['target_ratio']:g}×"
        fl = "" if r["flops"] is None else f"{r['flops']:,}"
        speedup = "" if ekf is None else f"{ekf / r['us_per_vehicle_step']:.1f}×"
        lines.append(f"| {r['estimator']} | {r['N']} | {r['dtype']} | {r['results']} | {r['us_per_vehicle_step']:.2f} "
                     f"| {r['fastest_us']:.2f} | {speedup} | {target} | {fl} |")
    lines.append("")
    for q in ratios(rows):
        lines.append(f"SquareRootEKF, N = {q['N']}, float64, new dict: {q['ratio']:.1f}× faster per vehicle-step "
                     f"than the filterpy EKF step ({q['filterpy_us']:.2f} / {q['us']:.2f} µs; target ≥ "
                     f"{q['target']:g}×): {'met' if q['met'] else 'NOT met'}")  # fmt: skip
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(run()))
    print()
    print(flops.markdown(flops.table()))
