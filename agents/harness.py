"""Comparison harness: controllers × estimators / observation modes × scenarios × seeds.

Each (controller, estimator, obs_mode, scenario) cell runs all its seeds at once on the native
vector environment, one controller instance per environment, until every seed has finished
its first episode. Results: one row per run with every episode metric (SPEC §8).
"""

from __future__ import annotations

import csv
import datetime as _dt
import itertools
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from abs_env.core import METRIC_KEYS
from abs_env.estimation import ESTIMATORS
from abs_env.road import SURFACE_NAMES, SURFACES
from abs_env.scenarios import REGISTRY
from abs_env.tires import get_tire
from abs_env.vehicle import VehicleParams
from abs_env.vehicle.params import GRAVITY
from agents.controllers import CONTROLLERS, make_controller
from agents.rollout import run_episodes

PRESETS = {
    "quick": {"controllers": ("no_abs", "rule_based", "pi_slip", "sliding_mode", "feedback_linearisation",
                              "extremum_seeking"),
              "estimators": ("srekf",), "obs_modes": ("estimated", "true"),
              "scenarios": ("straight_dry", "straight_wet", "split_mu"), "seeds": 2},
    "full": {"controllers": tuple(CONTROLLERS), "estimators": ("srekf",), "obs_modes": ("estimated", "true"),
             "scenarios": tuple(name for name in REGISTRY if name != "paper"), "seeds": 5},
}
TRACE_SIGNALS = ("t", "vx", "slip")


class _EachEnv:
    """A batch policy from one controller instance per environment (controllers keep state)."""

    def __init__(self, name: str, n: int) -> None:
        self.controllers = [make_controller(name) for _ in range(n)]

    def predict(self, obs: np.ndarray, deterministic: bool = True):
        return np.stack([c.predict(o)[0] for c, o in zip(self.controllers, obs)]), None


def run_cell(controller: str, estimator: str, obs_mode: str, scenario: str, seeds: Sequence[int],
             trace: bool = False) -> tuple[list[dict], dict[str, np.ndarray] | None]:
    """Run one cell; returns the metrics of each seed and (optionally) the traces of the first seed."""
    rows = {k: [] for k in TRACE_SIGNALS} if trace else None

    def record(infos: dict, done: np.ndarray) -> None:
        if not done[0]:
            for k in TRACE_SIGNALS:
                rows[k].append(np.array(infos["true"][k][0]))

    out = run_episodes(_EachEnv(controller, len(seeds)), scenario, seeds, estimator, obs_mode, name=controller,
                       on_step=record if trace else None)
    return out, ({k: np.array(v) for k, v in rows.items()} if rows is not None else None)


def recovery_time(trace: dict[str, np.ndarray], new_surface: str, tire: str = "sti", hold: float = 1.0,
                  window: float = 0.2, fraction: float = 0.95) -> float:
    """Seconds from the moment every wheel is on `new_surface` until the vehicle's deceleration
    (true ax, `window`-s moving mean) reaches `fraction` of that surface's ideal deceleration
    g μ_peak (SPEC §8: tyre model at static load) and stays there for `hold` s (or to the stop).

    trace: per-step arrays "t" (s), "ax" (m/s²), "mu" (N, 4) road μ under each wheel, "vx" (m/s).
    NaN if the wheels never reach the surface or the deceleration never settles.
    """
    if new_surface not in SURFACES:
        raise ValueError(f"unknown surface {new_surface!r}; valid: {', '.join(SURFACES)}")
    loads = VehicleParams.paper_sedan().static_wheel_loads
    peak = float(get_tire(tire).peak(float(loads.mean()), SURFACES[new_surface], SURFACE_NAMES.index(new_surface))[1])
    target = fraction * GRAVITY * peak
    t, decel = np.asarray(trace["t"]), -np.asarray(trace["ax"])
    on = np.flatnonzero(np.all(np.isclose(np.asarray(trace["mu"]), SURFACES[new_surface]), axis=1))
    if on.size == 0:
        return float("nan")
    dt = float(t[1] - t[0])
    n = max(int(round(window / dt)), 1)
    mean = np.convolve(decel, np.ones(n) / n, mode="full")[: len(decel)]  # trailing mean
    moving = np.asarray(trace["vx"]) > 3.0
    ok = (mean >= target) | ~moving
    span = int(round(hold / dt))
    for k in range(on[0], len(t)):
        if ok[k: k + span].all():
            return float(t[k] - t[on[0]])
    return float("nan")


def compare(controllers: Sequence[str], estimators: Sequence[str], obs_modes: Sequence[str], scenarios: Sequence[str],
            seeds: int, out_dir: Path | None = None, progress: bool = True) -> Path:
    """Run the grid and write results.csv, results.md, efficiency.png and traces.png into out_dir."""
    for name, values, valid in (("controller", controllers, CONTROLLERS), ("estimator", estimators, ESTIMATORS),
                                ("obs_mode", obs_modes, ("estimated", "measured", "true")),
                                ("scenario", scenarios, REGISTRY)):
        bad = [v for v in values if v not in valid]
        if bad or not values:
            raise ValueError(f"{name}s: unknown or empty {bad}; valid: {', '.join(valid)}")
    if not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    out_dir = out_dir or Path("runs") / f"compare-{_dt.datetime.now():%Y%m%d-%H%M%S}"
    out_dir.mkdir(parents=True, exist_ok=True)
    cells = list(itertools.product(controllers, estimators, obs_modes, scenarios))
    rows: list[dict] = []
    traces: dict[str, dict[str, np.ndarray]] = {}
    for controller, estimator, obs_mode, scenario in tqdm(cells, desc="compare", unit="cell", disable=not progress):
        want_trace = estimator == estimators[0] and obs_mode == obs_modes[0] and scenario == scenarios[0]
        cell, trace = run_cell(controller, estimator, obs_mode, scenario, range(seeds), trace=want_trace)
        rows += cell
        if trace is not None:
            traces[controller] = trace
    _write_csv(rows, out_dir / "results.csv")
    (out_dir / "results.md").write_text(markdown(rows))
    _plot_efficiency(rows, out_dir / "efficiency.png")
    _plot_traces(traces, scenarios[0], out_dir / "traces.png")
    return out_dir


def _write_csv(rows: list[dict], path: Path) -> None:
    keys = ["controller", "estimator", "obs_mode", "scenario", "seed", *[k for k in METRIC_KEYS if k in rows[0]]]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def summary(rows: list[dict]) -> dict[tuple, dict[str, float]]:
    """Mean efficiency and worst lock time per (controller, estimator, obs_mode, scenario)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["estimator"], r["obs_mode"], r["scenario"]), []).append(r)
    return {key: {"efficiency": float(np.mean([r["efficiency"] for r in g])),
                  "lock_time": float(np.max([r["lock_time"] for r in g])),
                  "stopping_distance": float(np.mean([r["stopping_distance"] for r in g])), "runs": len(g)}
            for key, g in groups.items()}


def markdown(rows: list[dict]) -> str:
    """Table: one line per controller / estimator / obs mode, mean efficiency (worst lock time) per scenario."""
    s = summary(rows)
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    lines = ["| controller | estimator | obs_mode | " + " | ".join(scenarios) + " |",
             "|---|---|---|" + "---:|" * len(scenarios)]
    for c, e, o in dict.fromkeys((r["controller"], r["estimator"], r["obs_mode"]) for r in rows):
        cells = [f"{s[(c, e, o, sc)]['efficiency']:.3f} ({s[(c, e, o, sc)]['lock_time']:.2f} s)" for sc in scenarios]
        lines.append(f"| {c} | {e} | {o} | " + " | ".join(cells) + " |")
    runs = {v["runs"] for v in s.values()}
    lines += ["", f"Mean efficiency (ideal / stopping distance) over {', '.join(map(str, sorted(runs)))} seeds; "
              "in brackets the worst lock time (any wheel λ > 0.9 above 3 m/s)."]
    return "\n".join(lines) + "\n"


def _plot_efficiency(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = summary(rows)
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    series = list(dict.fromkeys((r["controller"], r["estimator"], r["obs_mode"]) for r in rows))
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(scenarios) + 3), 4.5))
    width = 0.8 / len(series)
    for k, key in enumerate(series):
        values = [s[(*key, sc)]["efficiency"] for sc in scenarios]
        ax.bar(np.arange(len(scenarios)) + k * width, values, width, label=" / ".join(key))
    ax.set_xticks(np.arange(len(scenarios)) + 0.4 - width / 2)
    ax.set_xticklabels(scenarios, rotation=15)
    ax.set_ylabel("efficiency = ideal / stopping distance")
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_ylim(0.0, 1.35)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_traces(traces: dict[str, dict[str, np.ndarray]], scenario: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for name, tr in traces.items():
        ax[0].plot(tr["t"], tr["vx"] * 3.6, label=name)
        ax[1].plot(tr["t"], tr["slip"][:, 0], label=f"{name} (front left)")
    ax[0].set_ylabel("vx [km/h]")
    ax[1].set_ylabel("slip [-]")
    ax[1].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"{scenario}, seed 0: speed and front-left slip per controller")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
