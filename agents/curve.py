"""Training-curve plot from a run's ``evaluations.csv``: ``python -m agents.curve RUN_DIR [--out PNG]``.

Top: efficiency (ideal / stopping distance, 0 if the car did not stop) per evaluation
scenario and their mean, against environment steps; bottom: the worst lock time (s) per
scenario, with the 0.1 s acceptance line; ``--mark STEPS`` draws a vertical line there.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def read_evaluations(path: Path) -> dict[str, dict[str, list[float]]]:
    """Per scenario: lists of timesteps, efficiency and lock_time from ``evaluations.csv``."""
    if not path.is_file():
        raise ValueError(f"no evaluations.csv at {path}")
    series: dict[str, dict[str, list[float]]] = {}
    with path.open() as f:
        for row in csv.DictReader(f):
            s = series.setdefault(row["scenario"], {"timesteps": [], "efficiency": [], "lock_time": []})
            for key in s:
                s[key].append(float(row[key]))
    return series


def plot_curve(run_dir: str | Path, out: str | Path, mark: float | None = None) -> Path:
    """Write the training-curve PNG of a run folder; returns its path. mark: steps of a
    vertical line (e.g. the checkpoint that was kept)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    series = read_evaluations(Path(run_dir) / "evaluations.csv")
    fig, ax = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for name, s in series.items():
        steps = np.array(s["timesteps"]) / 1e6
        ax[0].plot(steps, s["efficiency"], lw=0.9, label=name)
        ax[1].plot(steps, np.maximum(s["lock_time"], 1e-3), lw=0.9, label=name)
    first = next(iter(series.values()))
    mean = np.mean([s["efficiency"] for s in series.values()], axis=0)
    ax[0].plot(np.array(first["timesteps"]) / 1e6, mean, "k", lw=2.2, label="mean")
    ax[0].set_ylabel("efficiency")
    lowest = min(min(s["efficiency"]) for s in series.values())
    ax[0].set_ylim(min(0.6, lowest - 0.05), 1.1)
    ax[1].axhline(0.1, color="k", ls="--", lw=0.8)
    ax[1].set_yscale("log")
    ax[1].set_ylabel("worst lock time [s]")
    ax[1].set_xlabel("environment steps [millions]")
    for a in ax:
        a.grid(alpha=0.3)
        if mark is not None:
            a.axvline(mark / 1e6, color="0.4", lw=1.2, ls=":")
    ax[0].legend(fontsize=7, ncol=3, loc="lower right")
    fig.suptitle("Deterministic evaluation during training (estimator-fed)")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m agents.curve", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a run folder of abs-env train")
    parser.add_argument("--out", type=Path, default=Path("docs/rl_training_curve.png"))
    parser.add_argument("--mark", type=float, help="environment steps to mark with a vertical line")
    args = parser.parse_args(argv)
    try:
        print(plot_curve(args.run_dir, args.out, args.mark))
    except ValueError as err:
        parser.error(str(err))


if __name__ == "__main__":
    main()
