"""Print the tire/surface characteristics table: ``python -m abs_env.tires [--fz N] [--plot PNG]``.

``--plot`` also draws every tire model's curves at that load: the friction used, Fx/Fz, against
braking slip and Fy/Fz against slip angle (free rolling), one line per surface, peaks marked.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from . import PAPER_FRONT_WHEEL_LOAD, TIRE_MODELS, get_tire, surface_table


def format_table(fz: float) -> str:
    """Markdown table of ``surface_table(fz)``."""
    lines = [
        f"Tire characteristics at Fz = {fz:.1f} N (road mu = the surface's Burckhardt peak)",
        "",
        "| tire | surface | road mu | peak mu | peak slip | locked mu | C_kappa/Fz | C_alpha/Fz [1/rad] |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in surface_table(fz):
        lines.append(
            f"| {r['tire']} | {r['surface']} | {r['mu_road']:.3f} | {r['peak_mu']:.3f} | {r['peak_slip']:.3f} "
            f"| {r['slide_mu']:.3f} | {r['c_kappa_per_fz']:.2f} | {r['c_alpha_per_fz']:.2f} |"
        )
    return "\n".join(lines)


def plot_curves(fz: float, path: Path) -> None:
    """The curves of every tire model at load ``fz`` (N) as a PNG at ``path``: row 1 Fx/Fz against
    braking slip, row 2 Fy/Fz against slip angle, one line per surface (its peak marked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from abs_env.road import SURFACES
    from abs_env.tires.surfaces import SURFACE_NAMES

    slip = np.linspace(0.0, 1.0, 501)
    angle = np.radians(np.linspace(0.0, 30.0, 301))
    fig, axes = plt.subplots(2, len(TIRE_MODELS), figsize=(4 * len(TIRE_MODELS), 7), sharey="row")
    colours = plt.get_cmap("tab10").colors
    for col, name in enumerate(TIRE_MODELS):
        tire = get_tire(name)
        for row, surface in enumerate(SURFACE_NAMES):
            mu = SURFACES[surface]
            fx, _ = tire.forces(-slip, 0.0, fz, mu, row)
            _, fy = tire.forces(0.0, np.tan(angle), fz, mu, row)
            for ax, x, f in ((axes[0, col], slip, -fx / fz), (axes[1, col], np.degrees(angle), fy / fz)):
                ax.plot(x, f, color=colours[row], label=surface)
                k = int(np.argmax(f))
                ax.plot(x[k], f[k], "o", color=colours[row], markersize=4)
        axes[0, col].set_title(name)
        axes[0, col].set_xlabel("braking slip [-]")
        axes[1, col].set_xlabel("slip angle [deg], free rolling")
    axes[0, 0].set_ylabel("Fx / Fz")
    axes[1, 0].set_ylabel("Fy / Fz")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", title="surface")
    fig.suptitle(f"Tire curves at Fz = {fz:.0f} N, road mu = the surface's Burckhardt peak (dots: each curve's peak)")
    fig.tight_layout(rect=(0, 0, 0.88, 0.96))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point: print ``format_table`` for ``--fz`` (default: paper car front wheel)
    and, with ``--plot``, draw the curves."""
    parser = argparse.ArgumentParser(prog="python -m abs_env.tires", description=__doc__)
    parser.add_argument("--fz", type=float, default=PAPER_FRONT_WHEEL_LOAD, help="wheel load in N")
    parser.add_argument("--plot", type=Path, help="also write the curves of every tire model as this PNG")
    args = parser.parse_args(argv)
    if args.plot is not None and not args.plot.parent.is_dir():
        parser.error(f"--plot: folder {str(args.plot.parent)!r} does not exist")
    print(format_table(args.fz))
    if args.plot is not None:
        plot_curves(args.fz, args.plot)
        print(f"\nCurves written to {args.plot}")


if __name__ == "__main__":
    main()
