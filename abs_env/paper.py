"""The source paper's manoeuvre (SPEC §7, scenario ``paper``): the plant open loop, and the
estimators against the plant's truth (RMSE table, Fig. 3-style plot, flop counts).

80 km/h; driver brake torque 700 N m on all wheels from t = 0; road-wheel steer 0.05 rad
left at t = 1.5 s; brake released at t = 2.0 s; road from dry to wet asphalt at t = 1.0 s
(the paper does not say when or between which surfaces: our documented choice); 3 s.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import numpy as np

from abs_env.road import FrictionMap
from abs_env.vehicle import Vehicle, VehicleParams, simulate

SPEED = 80 / 3.6  # m/s
BRAKE_TORQUE = 700.0  # N m per wheel
STEER = 0.05  # rad, left
STEER_TIME, RELEASE_TIME, MU_CHANGE_TIME, DURATION = 1.5, 2.0, 1.0, 3.0  # s
ROAD = FrictionMap.time_change("dry_asphalt", "wet_asphalt", MU_CHANGE_TIME)


def brake_demand(t: float) -> float:
    """Driver brake torque per wheel (N m) at time t (s)."""
    return BRAKE_TORQUE if t < RELEASE_TIME else 0.0


def steer_demand(t: float) -> float:
    """Road-wheel steering angle (rad) at time t (s)."""
    return STEER if t >= STEER_TIME else 0.0


def run_open_loop(tire: str = "sti", params: VehicleParams | None = None) -> dict[str, np.ndarray]:
    """Simulate the manoeuvre on one vehicle; time series of the plant's truth, shape (steps + 1, ...)."""
    car = Vehicle(params, tire=tire)
    car.reset(speed=SPEED, road=ROAD)
    tr = simulate(
        car,
        DURATION,
        brake=lambda t, truth: np.full((1, 4), brake_demand(t)),
        steer=lambda t, truth: np.array([steer_demand(t)]),
    )
    return {k: v[:, 0] for k, v in tr.items()}


def key_numbers(tr: dict[str, np.ndarray]) -> dict[str, float]:
    """Headline numbers of a run."""
    return {
        "speed at 2.0 s [km/h]": float(np.interp(RELEASE_TIME, tr["t"], tr["vx"]) * 3.6),
        "final speed [km/h]": float(tr["vx"][-1] * 3.6),
        "distance [m]": float(tr["distance"][-1]),
        "peak deceleration [m/s²]": float(-tr["ax"].min()),
        "peak slip [-]": float(tr["slip"].max()),
        "peak front Fz [N]": float(tr["Fz"][:, :2].max()),
        "peak |yaw rate| [rad/s]": float(np.abs(tr["r"]).max()),
        "peak |lateral acceleration| [m/s²]": float(np.abs(tr["ay"]).max()),
    }


def plot(tr: dict[str, np.ndarray], path: Path) -> Path:
    """Speed, wheel speeds, slip and tire forces against time, written to `path` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = tr["t"]
    wheels = ("fl", "fr", "rl", "rr")
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    ax[0, 0].plot(t, tr["vx"] * 3.6, label="vx")
    ax[0, 0].plot(t, tr["vy"] * 3.6, label="vy")
    ax[0, 0].set_ylabel("speed [km/h]")
    for i, w in enumerate(wheels):
        ax[0, 1].plot(t, tr["omega"][:, i] * 0.33 * 3.6, label=f"R ω {w}")
        ax[1, 0].plot(t, tr["slip"][:, i], label=w)
        ax[1, 1].plot(t, tr["Fx"][:, i], label=w)
        ax[2, 0].plot(t, tr["Fy"][:, i], label=w)
        ax[2, 1].plot(t, tr["Fz"][:, i], label=w)
    ax[0, 1].plot(t, tr["vx"] * 3.6, "k--", lw=0.8, label="vx")
    labels = ("wheel speed R ω [km/h]", "slip λ [-]", "Fx (> 0 retarding) [N]", "Fy (> 0 left) [N]", "Fz [N]")
    for a, lab in zip((ax[0, 1], ax[1, 0], ax[1, 1], ax[2, 0], ax[2, 1]), labels):
        a.set_ylabel(lab)
    for a in ax.flat:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=2)
        for ev in (MU_CHANGE_TIME, STEER_TIME, RELEASE_TIME):
            a.axvline(ev, color="grey", lw=0.6, ls=":")
    for a in ax[2]:
        a.set_xlabel("t [s]")
    fig.suptitle("Paper manoeuvre on the 16-DOF plant (open loop): 80 km/h, 700 N·m, dry→wet at 1 s, steer at 1.5 s, release at 2 s")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def estimator_run(estimator: str, seed: int, tire: str = "sti") -> dict[str, np.ndarray]:
    """The ``paper`` scenario in the environment (default sensors): truth and estimate time series."""
    import gymnasium as gym

    import abs_env

    env = gym.make(abs_env.ENV_ID, scenario="paper", estimator=estimator, tire=tire)
    env.reset(seed=seed)
    rows: dict[str, list] = {k: [] for k in ("t", "vx", "vy", "r", "omega", "Fx", "Fyf", "Fyr",
                                             "vx_est", "vy_est", "r_est", "omega_est", "Fx_est", "Fyf_est", "Fyr_est")}
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        t, e = info["true"], info["estimate"]
        for k in ("t", "vx", "vy", "r", "omega", "Fx"):
            rows[k].append(t[k])
        rows["Fyf"].append(t["Fy"][:2].sum())
        rows["Fyr"].append(t["Fy"][2:].sum())
        for k in ("vx", "vy", "r", "omega", "Fx", "Fyf", "Fyr"):
            rows[f"{k}_est"].append(e[k])
        if terminated or truncated:
            return {k: np.array(v) for k, v in rows.items()}


def accuracy(run: dict[str, np.ndarray]) -> dict[str, float]:
    """RMSE of vx (m/s), and of each force as a percentage of its peak true magnitude."""
    rms = lambda a, b: np.sqrt(np.mean((a - b) ** 2, axis=0))  # noqa: E731
    out = {"vx RMSE [m/s]": float(rms(run["vx"], run["vx_est"]))}
    fx = rms(run["Fx"], run["Fx_est"]) / np.abs(run["Fx"]).max(axis=0) * 100
    for w, v in zip(("fl", "fr", "rl", "rr"), fx):
        out[f"Fx {w} [% of peak]"] = float(v)
    for k in ("Fyf", "Fyr"):
        out[f"{k} [% of peak]"] = float(rms(run[k], run[f"{k}_est"]) / np.abs(run[k]).max() * 100)
    return out


def accuracy_table(seeds: int = 3, tire: str = "sti") -> dict[str, dict[str, float]]:
    """Mean accuracy over `seeds` noise realisations for every estimator."""
    from abs_env.estimation import ESTIMATORS

    table = {}
    for name in ESTIMATORS:
        rows = [accuracy(estimator_run(name, seed, tire)) for seed in range(seeds)]
        table[name] = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    return table


def plot_estimates(run: dict[str, np.ndarray], path: Path, title: str) -> Path:
    """Fig. 3 style: true (solid) against estimated (dashed) vx, vy, r, wheel speeds, Fx and axle Fy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = run["t"]
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    panels = ((ax[0, 0], "vx", "vx [m/s]"), (ax[0, 1], "vy", "vy [m/s]"), (ax[1, 0], "r", "yaw rate [rad/s]"))
    for a, key, label in panels:
        a.plot(t, run[key], "k", label="true")
        a.plot(t, run[f"{key}_est"], "C1--", label="estimated")
        a.set_ylabel(label)
    for i, w in enumerate(("fl", "fr", "rl", "rr")):
        ax[1, 1].plot(t, run["omega"][:, i], color=f"C{i}", label=w)
        ax[1, 1].plot(t, run["omega_est"][:, i], color=f"C{i}", ls="--", lw=0.8)
        ax[2, 0].plot(t, run["Fx"][:, i], color=f"C{i}", label=w)
        ax[2, 0].plot(t, run["Fx_est"][:, i], color=f"C{i}", ls="--", lw=0.8)
    for j, key in enumerate(("Fyf", "Fyr")):
        ax[2, 1].plot(t, run[key], color=f"C{j}", label=key)
        ax[2, 1].plot(t, run[f"{key}_est"], color=f"C{j}", ls="--", lw=0.8)
    ax[1, 1].set_ylabel("wheel speed [rad/s]")
    ax[2, 0].set_ylabel("Fx (> 0 retarding) [N]")
    ax[2, 1].set_ylabel("axle Fy (> 0 left) [N]")
    for a in ax.flat:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    for a in ax[2]:
        a.set_xlabel("t [s] (solid true, dashed estimated)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _abs_like_torque(t: float) -> np.ndarray:
    """Scripted ABS-like brake torque for snow: 0.15 s build at the peak torque, 0.1 s dump to 35 %."""
    level = 1.0 if (t % 0.25) < 0.15 else 0.35
    return np.array([260.0, 260.0, 150.0, 150.0]) * level


def long_stop_scenario():
    """A ~17 s stop from 90 km/h on snow under the scripted ABS-like torque (a ``Scenario``)."""
    from abs_env.scenarios import Scenario

    return Scenario("abs_like_stop", "90 km/h on snow, scripted ABS-like brake torque", 25.0, "snow",
                    duration=25.0, brake=_abs_like_torque, passthrough=True)


def long_stop_errors(estimator: str, seed: int = 0) -> dict[str, float]:
    """The vx error of `estimator` over :func:`long_stop_scenario`.

    No wheel rolls freely for long, so vx must come from the model and the velocity link:
    this separates the observable variant (bounded error) from the paper's (dead reckoning).
    """
    import gymnasium as gym

    import abs_env

    env = gym.make(abs_env.ENV_ID, scenario=long_stop_scenario(), estimator=estimator)
    env.reset(seed=seed)
    errors = []
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        errors.append(float(info["estimate"]["vx"] - info["true"]["vx"]))
        if terminated or truncated:
            break
    e = np.array(errors)
    return {"duration [s]": len(e) * 0.01, "max abs vx error [m/s]": float(np.abs(e).max()), "final vx error [m/s]": float(e[-1])}


def observability_rows() -> list[list[str]]:
    """Rows of the observability table: each variant straight and in a turn
    (:func:`estimators.trajectory_observability`)."""
    from estimators import trajectory_observability

    rows = []
    for variant in ("observable", "paper"):
        for steer, r0 in ((0.0, 0.0), (0.05, 0.15)):
            o = trajectory_observability(variant, steer, r0)
            rows.append([variant, f"{steer:g}", f"{r0:g}", str(o["rank"]), ", ".join(o["unmeasured"]) or "none"])
    return rows


def _markdown(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def run_report(out_dir: Path | None = None, tire: str = "sti", seeds: int = 3) -> Path:
    """Run the manoeuvre, print the key numbers and tables, write plots + summary under `out_dir`."""
    from estimators import bench as estimator_bench
    from estimators import flops

    out_dir = out_dir or Path("runs") / f"paper-{_dt.datetime.now():%Y%m%d-%H%M%S}"
    out_dir.mkdir(parents=True, exist_ok=True)
    tr = run_open_loop(tire)
    plot(tr, out_dir / "paper_plant.png")
    lines = [f"# Paper manoeuvre (tire {tire})", "", "## The plant, open loop", ""]
    lines += _markdown(["quantity", "value"], [[k, f"{v:.3f}"] for k, v in key_numbers(tr).items()])
    table = accuracy_table(seeds, tire)
    cols = list(next(iter(table.values())))
    lines += ["", f"## Estimator accuracy against the plant's truth (mean of {seeds} noise seeds)", ""]
    lines += _markdown(["estimator", *cols], [[name, *(f"{row[c]:.3g}" for c in cols)] for name, row in table.items()])
    lines += ["", "## Observability: rank of the estimator's model along its estimates (30 steps, 20 m/s, braking)", ""]
    lines += _markdown(["variant", "steer [rad]", "initial yaw rate [rad/s]", "rank (of 13)", "states no measurement sees"],
                       observability_rows())  # fmt: skip
    stops = {name: long_stop_errors(name) for name in ("srekf", "srekf_paper")}
    cols = list(stops["srekf"])
    lines += ["", "## Velocity observability: long stop on snow with ABS-like torque", ""]
    lines += _markdown(["estimator", *cols], [[name, *(f"{row[c]:.3g}" for c in cols)] for name, row in stops.items()])
    counted = flops.table()
    lines += ["", "## Counted flops per estimator step (paper: 38,569; Ray's EKF: 134,000)", "", flops.markdown(counted)]
    lines += ["", "## Estimator timing (medians of 3 blocks; `abs-env bench estimator` for 7)", "",
              estimator_bench.markdown(estimator_bench.run(repeats=3))]
    plot_estimates(estimator_run("srekf", 0, tire), out_dir / "paper_estimates.png",
                   "Paper manoeuvre: square-root EKF (observable variant) against the 16-DOF plant, seed 0")
    (out_dir / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return out_dir
