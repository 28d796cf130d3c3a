"""The estimator's robustness table: ``python -m estimators.robustness [--seeds 3] [--estimator srekf]``.

The estimator-fed ``pi_slip`` controller brakes to a stop in the environment, once per seed, on the
nominal straight stops and on ``straight_wet`` with the sensor faults of issue 23: ``omega_fl`` stuck
from 1 s, spikes of 1000 noise σ on 1 % of the samples, 10 % dropout (the last value held) and one
step of latency. Each row gives the mean over the seeds of the vx and Fx RMSE, the worst lock time
(any wheel λ > 0.9 above 3 m/s), how many runs stopped, the NIS ratio, the rejected samples per run
and, for the stuck sensor, the worst delay from the fault to ``info["estimate"]["sensor_ok"]``
turning False.

A driver of the whole stack (it imports ``abs_env`` and ``agents`` when run, never on import of the
``estimators`` package, which depends on neither).
"""

from __future__ import annotations

import argparse

import numpy as np

STUCK_TIME = 1.0  # s
#: (row name, scenario, sensor_faults); ``spike_size`` above the sensors' 100 σ cap is set after validation.
CASES = (
    ("straight_dry", "straight_dry", None),
    ("straight_wet", "straight_wet", None),
    ("straight_snow", "straight_snow", None),
    ("straight_ice", "straight_ice", None),
    ("wet, omega_fl stuck from 1 s", "straight_wet", {"stuck": ("omega_fl",), "stuck_time": STUCK_TIME}),
    ("wet, 1 % spikes of 1000 σ", "straight_wet", {"spike": 0.01, "spike_size": 1000.0}),
    ("wet, 10 % dropout", "straight_wet", {"dropout": 0.1}),
    ("wet, one step of latency", "straight_wet", {"latency": 1}),
)


def _make_env(scenario: str, faults: dict | None, estimator: str):
    """The environment, its sensor faults in place (a spike size beyond the sensors' cap included)."""
    import gymnasium as gym

    import abs_env
    from abs_env.sensors import MAX_SPIKE_SIZE

    faults = dict(faults or {})
    size = faults.get("spike_size", 20.0)
    if size > MAX_SPIKE_SIZE:
        faults["spike_size"] = MAX_SPIKE_SIZE
    env = gym.make(abs_env.ENV_ID, scenario=scenario, estimator=estimator, sensor_faults=faults)
    if size > MAX_SPIKE_SIZE:  # the sensors read the (frozen) field at every sample
        object.__setattr__(env.unwrapped.core.sensors.faults, "spike_size", float(size))
    return env


def run_episode(scenario: str, faults: dict | None, seed: int, estimator: str = "srekf") -> dict:
    """One estimator-fed ``pi_slip`` stop: its episode metrics, the rejected samples and the delay [s]
    from ``STUCK_TIME`` to the first step that reports ``omega_fl`` faulty (inf if never, NaN without a fault)."""
    from agents.controllers import make_controller

    env = _make_env(scenario, faults, estimator)
    agent = make_controller("pi_slip")
    obs, info = env.reset(seed=seed)
    flagged = np.inf
    while True:
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        ok = info["estimate"].get("sensor_ok")
        t = float(info["true"]["t"])
        if ok is not None and not ok[3] and t >= STUCK_TIME and np.isinf(flagged):
            flagged = t - STUCK_TIME
        if terminated or truncated:
            break
    env.close()
    m = dict(info["episode_metrics"])
    m["rejected"] = float(info["estimate"].get("rejected", np.nan))
    m["flag_delay"] = flagged if faults and "stuck" in faults else np.nan
    return m


def table(seeds: int = 3, estimator: str = "srekf") -> list[dict]:
    """One row per case of :data:`CASES`, over seeds ``0 .. seeds - 1``."""
    rows = []
    for name, scenario, faults in CASES:
        runs = [run_episode(scenario, faults, s, estimator) for s in range(seeds)]
        get = lambda k: np.array([r.get(k, np.nan) for r in runs], dtype=float)  # noqa: E731
        rows.append({"case": name, "vx_rmse": get("vx_rmse").mean(), "Fx_rmse": get("Fx_rmse").mean(),
                     "lock_time": get("lock_time").max(), "stopped": int(get("stopped").sum()), "runs": seeds,
                     "nis_ratio": get("nis_ratio").mean(), "rejected": get("rejected").mean(),
                     "flag_delay": get("flag_delay").max()})  # fmt: skip
    return rows


def markdown(rows: list[dict]) -> str:
    """The table as Markdown."""
    head = ("| case | vx RMSE [m/s] | Fx RMSE [N] | worst lock [s] | stopped | NIS ratio | rejected / run "
            "| stuck flagged after [s] |\n|---|---:|---:|---:|---:|---:|---:|---:|")
    fmt = lambda v, f: "" if np.isnan(v) else ("never" if np.isinf(v) else format(v, f))  # noqa: E731
    lines = [head] + [
        f"| {r['case']} | {r['vx_rmse']:.3f} | {r['Fx_rmse']:.0f} | {r['lock_time']:.2f} | {r['stopped']}/{r['runs']} "
        f"| {fmt(r['nis_ratio'], '.2f')} | {fmt(r['rejected'], '.0f')} | {fmt(r['flag_delay'], '.2f')} |"
        for r in rows
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m estimators.robustness", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds per case (default 3)")
    parser.add_argument("--estimator", default="srekf", help="estimator of the environment (default srekf)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be a positive integer, got {args.seeds}")
    print(markdown(table(args.seeds, args.estimator)))


if __name__ == "__main__":
    main()
