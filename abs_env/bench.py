"""Performance benchmarks: ``python -m abs_env.bench plant|estimator|env|rl|threads`` (or ``abs-env bench ...``).

Timings are medians over repeated runs on a warm (compiled) kernel; the machine is shared,
so compare numbers from one run only. Every run ends with the machine's speed before and after
it (:func:`python_loop_s`).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import time
from typing import Iterator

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


FIRST_STEP = (
    "import time; t0 = time.perf_counter(); import numpy as np, gymnasium as gym, abs_env; "
    "env = gym.make('abs_env/ABS-v0'); env.reset(seed=0); env.step(np.zeros(4, dtype=np.float32)); "
    "print(time.perf_counter() - t0)"
)


def _env_rate(env, steps: int, repeats: int, vector: bool) -> float:
    """Median steps (or env-steps) per second of random actions, resetting finished episodes."""
    space = env.action_space
    space.seed(0)
    actions = [space.sample() for _ in range(64)]
    env.reset(seed=0)
    n = env.num_envs if vector else 1
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(steps):
            out = env.step(actions[k % 64])
            if not vector and (out[2] or out[3]):
                env.reset()
        rates.append(steps * n / (time.perf_counter() - t0))
    return float(np.median(rates))


def bench_env(repeats: int = 5, vector_envs: int = 1024, sync_envs: int = 16) -> list[dict]:
    """Throughput of gym.make, the native vector env and SyncVectorEnv, and first-step latency."""
    import tempfile

    import gymnasium as gym

    import abs_env

    rows = []
    single = gym.make(abs_env.ENV_ID)
    _env_rate(single, 50, 1, vector=False)  # compile
    rows.append({"what": "gym.make env, full step with SR-EKF", "value": _env_rate(single, 2000, repeats, False), "unit": "steps/s"})
    native = gym.make_vec(abs_env.ENV_ID, num_envs=vector_envs)
    _env_rate(native, 5, 1, vector=True)
    native_rate = _env_rate(native, 40, repeats, vector=True)
    rows.append({"what": f"native vector env, N = {vector_envs}", "value": native_rate, "unit": "env-steps/s"})
    sync = gym.make_vec(abs_env.ENV_ID, num_envs=sync_envs, vectorization_mode="sync")
    sync_rate = _env_rate(sync, 200, repeats, vector=True)
    rows.append({"what": f"SyncVectorEnv over gym.make envs, N = {sync_envs}", "value": sync_rate, "unit": "env-steps/s"})
    rows.append({"what": "native / SyncVectorEnv", "value": native_rate / sync_rate, "unit": "x"})
    for label, env in (("warm", {}), ("cold", {"NUMBA_CACHE_DIR": tempfile.mkdtemp()})):
        out = subprocess.run([sys.executable, "-c", FIRST_STEP], capture_output=True, text=True, check=True,
                             env={**os.environ, **env})
        rows.append({"what": f"first step in a fresh process, JIT cache {label}", "value": float(out.stdout.split()[-1]), "unit": "s"})
    return rows


def format_env(rows: list[dict]) -> str:
    lines = [f"Environment (numba {numba.__version__}, {numba.get_num_threads()} threads; medians)", "",
             "| what | value | unit |", "|---|---:|---|"]
    lines += [f"| {r['what']} | {r['value']:.4g} | {r['unit']} |" for r in rows]
    return "\n".join(lines)


BUSY_LOOP = "import time\nend = time.monotonic() + {limit}\nwhile time.monotonic() < end:\n    pass"


@contextlib.contextmanager
def busy_processes(count: int, limit_s: float = 600.0) -> Iterator[list[subprocess.Popen]]:
    """``count`` child processes that each spin a CPU core until the block ends; each also stops
    by itself after ``limit_s`` seconds, should this process die without stopping it."""
    procs: list[subprocess.Popen] = []
    try:
        for _ in range(count):
            procs.append(subprocess.Popen([sys.executable, "-c", BUSY_LOOP.format(limit=float(limit_s))]))
        yield procs
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait()


def bench_threads(steps: int = 2000, repeats: int = 7, busy: int = 2) -> list[dict]:
    """A ``gym.make`` env's steps/s with numba's default thread count and with one thread,
    alternating, while ``busy`` busy-loop processes load the machine (target: ratio >= 0.8)."""
    import gymnasium as gym

    import abs_env

    default = numba.config.NUMBA_NUM_THREADS
    env = gym.make(abs_env.ENV_ID)
    _env_rate(env, 50, 1, vector=False)  # compile
    rates: dict[int, list[float]] = {default: [], 1: []}
    previous = numba.get_num_threads()
    try:
        with busy_processes(busy):
            for _ in range(repeats):
                for threads in rates:
                    numba.set_num_threads(threads)
                    rates[threads].append(_env_rate(env, steps, 1, vector=False))
    finally:
        numba.set_num_threads(previous)
        env.close()
    fast, one = (float(np.median(rates[t])) for t in (default, 1))
    return [{"what": f"gym.make env, {default} numba threads (the default)", "value": fast, "unit": "steps/s"},
            {"what": "gym.make env, 1 numba thread", "value": one, "unit": "steps/s"},
            {"what": "default threads / 1 thread (target >= 0.8)", "value": fast / one, "unit": "x"},
            {"what": "busy-loop processes beside it", "value": busy, "unit": "processes"}]


def format_threads(rows: list[dict]) -> str:
    lines = [f"Threads under load ({os.cpu_count()} cores; medians, the two settings alternating)", "",
             "| what | value | unit |", "|---|---:|---|"]
    lines += [f"| {r['what']} | {r['value']:.4g} | {r['unit']} |" for r in rows]
    return "\n".join(lines)


TARGETS = ("plant", "estimator", "env", "rl", "threads")


def python_loop_s(count: int = 10**7) -> float:
    """Seconds that a CPython loop of ``count`` integer additions takes: how fast the machine
    runs at the moment, to read the tables against (a shared machine's speed changes)."""
    t0 = time.perf_counter()
    total = 0
    for i in range(count):
        total += i
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="abs-env bench", description="Performance benchmarks (medians).")
    parser.add_argument("target", choices=TARGETS, nargs="?", default="plant")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--split", action="store_true",
                        help="estimator: also time the parts of a one-vehicle step (fastest of 25 blocks)")
    parser.add_argument("--busy", type=int, default=2, help="threads: busy-loop processes beside the env")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.busy < 0:
        parser.error("--busy must be >= 0")
    before = python_loop_s()
    if args.target == "plant":
        print(format_plant(bench_plant(repeats=args.repeats)))
    elif args.target == "estimator":
        from estimators import bench as estimator_bench
        from estimators import flops

        print(estimator_bench.markdown(estimator_bench.run(repeats=args.repeats)))
        if args.split:
            print()
            print(estimator_bench.split_markdown(estimator_bench.split()))
        print(f"\nCounted flops per step (the paper's literal form: {flops.PAPER_FLOPS:,}; the structured form's "
              f"target: {flops.STRUCTURED_TARGET:,}):\n")
        print(flops.markdown(flops.table()))
    elif args.target == "env":
        print(format_env(bench_env(repeats=args.repeats)))
    elif args.target == "threads":
        print(format_threads(bench_threads(repeats=args.repeats, busy=args.busy)))
    elif args.target == "rl":
        from agents.bench_rl import bench_rl, format_rl

        print(format_rl(bench_rl()))
    print(f"\nMachine speed: a CPython loop of 10^7 integer additions took {before:.2f} s before the benchmark "
          f"and {python_loop_s():.2f} s after.")


if __name__ == "__main__":
    main()
