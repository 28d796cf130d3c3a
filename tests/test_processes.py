"""Threads and processes: one vehicle starts no numba threading layer, so that vector envs in
subprocesses (Gymnasium's AsyncVectorEnv, SB3's SubprocVecEnv) work with fork and spawn.

Each case runs in a fresh interpreter: the test process may have started the threading layer
already (a large batch in another test)."""

from __future__ import annotations

import subprocess
import sys

import pytest

#: Build and step one env, check that no threading layer was started, then run the case.
SCRIPT = """
import sys
import gymnasium as gym
import numba
import numpy as np
import abs_env


def layer():
    try:
        return numba.threading_layer()
    except ValueError:  # numba: no threading layer has been initialised
        return None


case = sys.argv[1]
single = gym.make(abs_env.ENV_ID)
single.reset(seed=0)
single.step(np.zeros(4, np.float32))
small = gym.make_vec(abs_env.ENV_ID, num_envs=16)  # below PARALLEL_MIN_BATCH: on this thread too
small.reset(seed=0)
small.step(np.zeros((16, 4), np.float32))
assert layer() is None, f"one vehicle started the threading layer {layer()}"
if case == "large":
    big = gym.make_vec(abs_env.ENV_ID, num_envs=128)
    big.reset(seed=0)
    big.step(np.zeros((128, 4), np.float32))
    assert layer() is not None, "a batch of 128 ran without threads"
elif case.startswith("async"):
    kwargs = {"vector_kwargs": {"context": "spawn"}} if case == "async-spawn" else {}
    env = gym.make_vec(abs_env.ENV_ID, num_envs=4, vectorization_mode="async", **kwargs)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(np.zeros((4, 4), np.float32))
    assert obs.shape == (4, 30) and np.isfinite(reward).all()
    env.close()
else:  # SB3; "module:id" makes a spawned worker import abs_env, which registers the id
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    env = make_vec_env("abs_env:" + abs_env.ENV_ID, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                       vec_env_kwargs={"start_method": case})
    env.reset()
    for _ in range(3):
        obs, reward, done, info = env.step(np.zeros((2, 4), np.float32))
    assert obs.shape == (2, 30) and np.isfinite(reward).all()
    env.close()
print("ok")
"""


def _run(case: str) -> None:
    out = subprocess.run([sys.executable, "-c", SCRIPT, case], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]


def test_one_vehicle_starts_no_threading_layer_and_a_large_batch_does():
    _run("large")


def test_async_vector_env_forks_after_a_single_env_was_stepped():
    _run("async-fork")


def test_sb3_subproc_vec_env_forks_after_a_single_env_was_stepped():
    _run("fork")


@pytest.mark.slow
@pytest.mark.parametrize("case", ["async-spawn", "spawn"])
def test_vector_envs_in_spawned_processes(case):
    _run(case)


def test_threads_bench_prints_both_rates_and_stops_its_busy_processes(monkeypatch, capsys):
    from abs_env import bench

    rows = bench.bench_threads(steps=20, repeats=1, busy=1)
    assert [r["unit"] for r in rows] == ["steps/s", "steps/s", "x", "processes"]
    assert rows[0]["value"] > 0 and rows[1]["value"] > 0 and rows[2]["value"] == rows[0]["value"] / rows[1]["value"]
    monkeypatch.setattr(bench, "bench_threads", lambda repeats, busy: rows)
    bench.main(["threads", "--repeats", "1"])
    assert "default threads / 1 thread (target >= 0.8)" in capsys.readouterr().out


def test_busy_processes_stop_on_error_and_by_themselves():
    from abs_env.bench import busy_processes

    with pytest.raises(RuntimeError):
        with busy_processes(2) as procs:
            assert all(p.poll() is None for p in procs)
            raise RuntimeError("the benchmark failed")
    assert all(p.poll() is not None for p in procs)
    with busy_processes(1, limit_s=0.2) as procs:
        assert procs[0].wait(timeout=30) == 0  # its own time limit ended it
