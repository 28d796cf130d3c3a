"""The estimator's robustness table: ``python -m estimators.robustness [--seeds 3] [--estimator srekf]``.

The estimator-fed ``pi_slip`` controller brakes to a stop in the environment, once per seed, on the
nominal straight stops and on ``straight_wet`` with the sensor faults of issue 23: ``omega_fl`` stuck
from 1 s, spikes of 1000 noise σ on 1 % of the samples, 10 % dropout (the last value held) and one
step of latency. Each row gives the mean over the seeds of the vx and Fx RMSE, the worst lock time
(any wheel λ > 0.9 above 3 m/s), how many runs stopped, the NIS ratio, the rejected samples per run
and, for the stuck sensor, the worst delay from the fault to ``info["estimate"]["sensor_ok"]``
turning False. A second table (:data:`PEAK_CASES`): the peak-friction error ``SETTLE`` s after braking
starts or after a friction jump, per wheel against the surface's friction ``info["true"]["mu"]``, and
the mass error with a payload (``estimators.peak_friction``).

A driver of the whole stack (it imports ``abs_env`` and ``agents`` when run, never on import of the
``estimators`` package, which depends on neither).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

STUCK_TIME = 1.0  # s
GRADE = math.atan(0.1)  # rad: a 10 % grade
#: (row name, scenario, sensor_faults); a scenario is a name or (name, {field: value}) of changes to
#: it; ``spike_size`` above the sensors' 100 σ cap is set after validation.
CASES = (
    ("straight_dry", "straight_dry", None),
    ("straight_wet", "straight_wet", None),
    ("straight_snow", "straight_snow", None),
    ("straight_ice", "straight_ice", None),
    ("wet, omega_fl stuck from 1 s", "straight_wet", {"stuck": ("omega_fl",), "stuck_time": STUCK_TIME}),
    ("wet, 1 % spikes of 1000 σ", "straight_wet", {"spike": 0.01, "spike_size": 1000.0}),
    ("wet, 10 % dropout", "straight_wet", {"dropout": 0.1}),
    ("wet, one step of latency", "straight_wet", {"latency": 1}),
    ("wet, 10 % downhill", ("straight_wet", {"grade": -GRADE}), None),
    ("wet, 10 % uphill", ("straight_wet", {"grade": GRADE}), None),
)


def _scenario(name: str, **changes):
    """The named scenario, or a copy with ``changes`` to its fields (a payload, a grade)."""
    import dataclasses

    from abs_env.scenarios import REGISTRY

    return dataclasses.replace(REGISTRY[name], **changes) if changes else name


def _make_env(scenario, faults: dict | None, estimator: str):
    """The environment of a scenario name or (name, changes), its sensor faults in place (a spike
    size beyond the sensors' cap included)."""
    import gymnasium as gym

    import abs_env
    from abs_env.sensors import MAX_SPIKE_SIZE

    if not isinstance(scenario, str):
        scenario = _scenario(scenario[0], **scenario[1])
    faults = dict(faults or {})
    size = faults.get("spike_size", 20.0)
    if size > MAX_SPIKE_SIZE:
        faults["spike_size"] = MAX_SPIKE_SIZE
    env = gym.make(abs_env.ENV_ID, scenario=scenario, estimator=estimator, sensor_faults=faults)
    if size > MAX_SPIKE_SIZE:  # the sensors read the (frozen) field at every sample
        object.__setattr__(env.unwrapped.core.sensors.faults, "spike_size", float(size))
    return env


def run_episode(scenario, faults: dict | None, seed: int, estimator: str = "srekf") -> dict:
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


#: (row name, scenario, payload [kg]) of the peak-friction and mass table.
PEAK_CASES = (
    ("straight_dry", "straight_dry", 0.0),
    ("straight_wet", "straight_wet", 0.0),
    ("straight_snow", "straight_snow", 0.0),
    ("straight_ice", "straight_ice", 0.0),
    ("mu_jump_high_low", "mu_jump_high_low", 0.0),
    ("mu_jump_low_high", "mu_jump_low_high", 0.0),
    ("straight_dry, 300 kg payload", "straight_dry", 300.0),
    ("straight_snow, 300 kg payload", "straight_snow", 300.0),
)
SETTLE = 1.0  # s after the onset of braking (t = 0) or after the wheel's friction jump
WORST_SPEED = 5.0  # m/s: the "worst later" column looks at the stop down to this speed


def peak_episode(scenario: str, payload: float, seed: int, estimator: str = "srekf") -> dict:
    """One estimator-fed ``pi_slip`` stop: per wheel the peak-friction error ``μ̂ − μ`` (``μ`` the
    surface's, ``info["true"]["mu"]``) ``SETTLE`` s after braking starts or after the wheel's last
    friction change, the worst ``|μ̂ − μ|`` after that (above ``WORST_SPEED``), the target (0.1 where
    ``μ`` > 0.5, else 0.05), the relative mass error at ``SETTLE`` s, and the episode metrics."""
    import gymnasium as gym

    import abs_env
    from agents.controllers import make_controller

    scen = _scenario(scenario, payload=payload) if payload else scenario
    env = gym.make(abs_env.ENV_ID, scenario=scen, estimator=estimator)
    agent = make_controller("pi_slip")
    obs, info = env.reset(seed=seed)
    mass_true = env.unwrapped.core.base_params.mass + payload
    rows = []
    while True:
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        e, tr = info["estimate"], info["true"]
        rows.append((float(tr["t"]), float(tr["vx"]), *tr["mu"], *e["mu_peak"], float(e["mass"])))
        if terminated or truncated:
            break
    env.close()
    a = np.array(rows)
    t, vx, mu, est, mass = a[:, 0], a[:, 1], a[:, 2:6], a[:, 6:10], a[:, 10]
    err, worst, target = np.full(4, np.nan), np.full(4, np.nan), np.full(4, np.nan)
    for i in range(4):
        change = np.flatnonzero(np.abs(np.diff(mu[:, i])) > 1e-9)
        t0 = t[change[-1] + 1] if len(change) else 0.0
        k = min(int(np.searchsorted(t, t0 + SETTLE - 1e-9)), len(t) - 1)
        err[i], target[i] = est[k, i] - mu[k, i], 0.1 if mu[k, i] > 0.5 else 0.05
        later = (t >= t[k]) & (vx > WORST_SPEED)
        worst[i] = np.abs(est[later, i] - mu[later, i]).max() if later.any() else np.nan
    k = min(int(np.searchsorted(t, SETTLE - 1e-9)), len(t) - 1)
    return {"mu_err": err, "mu_worst": worst, "mu_target": target, "mass_err": mass[k] / mass_true - 1.0,
            "vx_rmse": float(info["episode_metrics"]["vx_rmse"])}


def peak_table(seeds: int = 3, estimator: str = "srekf", first: int = 0) -> list[dict]:
    """One row per case of :data:`PEAK_CASES`, over seeds ``first .. first + seeds - 1``: the worst wheel and seed."""
    rows = []
    for name, scenario, payload in PEAK_CASES:
        runs = [peak_episode(scenario, payload, s, estimator) for s in range(first, first + seeds)]
        err = np.array([r["mu_err"] for r in runs])
        rows.append({"case": name, "mu_err": float(np.abs(err).max()), "mu_bias": float(err.mean()),
                     "mu_worst": float(np.nanmax([r["mu_worst"] for r in runs])),
                     "mu_target": float(np.min([r["mu_target"] for r in runs])),
                     "mass_err": float(np.max(np.abs([r["mass_err"] for r in runs]))),
                     "vx_rmse": float(np.mean([r["vx_rmse"] for r in runs])), "runs": seeds})
    return rows


def peak_markdown(rows: list[dict]) -> str:
    """The peak-friction and mass table as Markdown."""
    head = (f"| case | μ̂ error {SETTLE:.0f} s after onset / jump, worst wheel [1] | mean error [1] | target [1] "
            f"| worst later, above {WORST_SPEED:.0f} m/s [1] | mass error at {SETTLE:.0f} s [%] | vx RMSE [m/s] |\n"
            "|---|---:|---:|---:|---:|---:|---:|")
    lines = [head] + [
        f"| {r['case']} | {r['mu_err']:.3f} | {r['mu_bias']:+.3f} | {r['mu_target']:.2f} | {r['mu_worst']:.3f} "
        f"| {100 * r['mass_err']:.1f} | {r['vx_rmse']:.3f} |"
        for r in rows
    ]
    return "\n".join(lines)


def table(seeds: int = 3, estimator: str = "srekf", first: int = 0) -> list[dict]:
    """One row per case of :data:`CASES`, over seeds ``first .. first + seeds - 1``."""
    rows = []
    for name, scenario, faults in CASES:
        runs = [run_episode(scenario, faults, s, estimator) for s in range(first, first + seeds)]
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
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    parser.add_argument("--estimator", default="srekf", help="estimator of the environment (default srekf)")
    parser.add_argument("--only", choices=("faults", "peak"), help="print one of the two tables (default both)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be a positive integer, got {args.seeds}")
    if args.first_seed < 0:
        parser.error(f"--first-seed must be an integer >= 0, got {args.first_seed}")
    if args.only != "peak":
        print(markdown(table(args.seeds, args.estimator, args.first_seed)))
    if args.only != "faults":
        if args.only is None:
            print()
        print(peak_markdown(peak_table(args.seeds, args.estimator, args.first_seed)))


if __name__ == "__main__":
    main()
