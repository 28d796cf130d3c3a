"""The source paper's manoeuvre on the truth plant, open loop (SPEC §7, scenario ``paper``).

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


def run_report(out_dir: Path | None = None, tire: str = "sti") -> Path:
    """Run the manoeuvre, print its key numbers, write plot + summary under `out_dir`; return the folder."""
    out_dir = out_dir or Path("runs") / f"paper-{_dt.datetime.now():%Y%m%d-%H%M%S}"
    tr = run_open_loop(tire)
    numbers = key_numbers(tr)
    out_dir.mkdir(parents=True, exist_ok=True)
    plot(tr, out_dir / "paper_plant.png")
    lines = [f"# Paper manoeuvre, open loop, tire {tire}", "", "| quantity | value |", "|---|---:|"]
    lines += [f"| {k} | {v:.3f} |" for k, v in numbers.items()]
    (out_dir / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return out_dir
