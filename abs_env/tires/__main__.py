"""Print the tire/surface characteristics table: ``python -m abs_env.tires [--fz N]``."""

from __future__ import annotations

import argparse

from . import PAPER_FRONT_WHEEL_LOAD, surface_table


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


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point: print ``format_table`` for ``--fz`` (default: paper car front wheel)."""
    parser = argparse.ArgumentParser(prog="python -m abs_env.tires", description=__doc__)
    parser.add_argument("--fz", type=float, default=PAPER_FRONT_WHEEL_LOAD, help="wheel load in N")
    args = parser.parse_args(argv)
    print(format_table(args.fz))


if __name__ == "__main__":
    main()
