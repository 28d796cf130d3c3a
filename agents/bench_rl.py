"""``abs-env bench rl``: Stable-Baselines3 training throughput on the native vector env.

For each algorithm, the shipped hyperparameters (``agents/hyperparams/<algo>.yml``) train for
a fixed number of steps after a warm-up; a ``VecEnvWrapper`` times every ``reset`` and
``step`` of the environment (the batched core and VecMonitor), so the rest is the
algorithm: policy inference, VecNormalize, buffers and gradient updates. One torch and one numba thread.
"""

from __future__ import annotations

import time

from stable_baselines3.common.vec_env import VecEnvWrapper


class TimedVecEnv(VecEnvWrapper):
    """Accumulates the wall time (s) spent inside the wrapped VecEnv's reset and step."""

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self.seconds = 0.0

    def reset(self):
        t0 = time.perf_counter()
        obs = self.venv.reset()
        self.seconds += time.perf_counter() - t0
        return obs

    def step_wait(self):
        t0 = time.perf_counter()
        out = self.venv.step_wait()
        self.seconds += time.perf_counter() - t0
        return out


def bench_rl(algos: tuple[str, ...] = ("ppo", "sac"), steps: dict[str, int] | None = None) -> list[dict]:
    """Training frames per second and the share of wall time in the environment, per algorithm.

    steps: environment steps timed per algorithm (after a warm-up of an eighth of them).
    """
    from agents.rollout import threads_limited

    steps = {"ppo": 65536, "sac": 4096, **(steps or {})}
    with threads_limited(1):
        return [_bench_one(algo, steps[algo]) for algo in algos]


def _bench_one(algo: str, steps: int) -> dict:
    """One algorithm's row of :func:`bench_rl`."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.rl import _algo_class
    from agents.train import ENV_IDS, _normalize_kwargs, algorithm_kwargs, load_hyperparams, training_env

    hp = load_hyperparams(algo, env_id=ENV_IDS[0])  # the default environment of abs-env train, and its section
    n = int(hp.get("n_envs", 1))
    venv, samples = training_env(hp, ENV_IDS[0], n, 0, **hp.get("env_kwargs", {}))
    timed = TimedVecEnv(venv)
    norm = _normalize_kwargs(hp)
    venv = VecNormalize(timed, **norm) if norm is not None else timed
    kwargs = algorithm_kwargs(hp)
    if "learning_starts" in kwargs:
        kwargs["learning_starts"] = 0  # time the gradient updates from the first step
    model = _algo_class(algo)(env=venv, seed=0, device="cpu", verbose=0, **kwargs)
    model.learn(max(1, steps // 8))  # warm-up: compiled kernels, torch
    start = model.num_timesteps
    timed.seconds = 0.0
    t0 = time.perf_counter()
    model.learn(samples * steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    venv.close()
    done = (model.num_timesteps - start) // samples
    return {"algo": algo, "num_envs": n, "steps": done, "wall": wall, "fps": done / wall, "env_share": timed.seconds / wall,
            "wheel_shared": bool(hp.get("wheel_shared", False))}


def format_rl(rows: list[dict]) -> str:
    """Markdown table of :func:`bench_rl`."""
    lines = ["SB3 training on the native vector env (random scenario, shipped hyperparameters, 1 torch / 1 numba thread; "
             "frames are vehicle steps, four samples each for a wheel-shared policy)",
             "", "| algorithm | vehicles | wheel-shared | steps timed | frames / s | time in the environment |",
             "|---|---:|---|---:|---:|---:|"]
    lines += [f"| {r['algo'].upper()} | {r['num_envs']} | {'yes' if r['wheel_shared'] else 'no'} | {r['steps']} | "
              f"{r['fps']:.0f} | {100 * r['env_share']:.0f} % |" for r in rows]
    return "\n".join(lines)
