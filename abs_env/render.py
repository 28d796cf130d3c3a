"""Rendering of one environment: top view with the wheels coloured by slip, and time traces
of speed, slip and longitudinal force, true beside estimated (SPEC §6)."""

from __future__ import annotations

import numpy as np

WIDTH, HEIGHT, DPI = 960, 540, 96
SLIP_RANGE = (0.0, 0.5)  # colour scale of the wheel slip, green (rolling) to red (locked)


class Renderer:
    """Draws env 0 of a core; call :meth:`record` every step and :meth:`draw` to get a frame."""

    def __init__(self, core, human: bool = False) -> None:
        import matplotlib

        if not human:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        self._plt = plt
        self.core = core
        self.human = human
        self.fig = plt.figure(figsize=(WIDTH / DPI, HEIGHT / DPI), dpi=DPI)
        grid = self.fig.add_gridspec(3, 2, width_ratios=(1, 1.4))
        self.ax_top = self.fig.add_subplot(grid[:, 0])
        self.ax_speed = self.fig.add_subplot(grid[0, 1])
        self.ax_slip = self.fig.add_subplot(grid[1, 1], sharex=self.ax_speed)
        self.ax_force = self.fig.add_subplot(grid[2, 1], sharex=self.ax_speed)
        self.history: dict[str, list] = {}
        self.clear()

    def clear(self) -> None:
        self.history = {k: [] for k in ("t", "vx", "vx_est", "slip", "slip_est", "Fx", "Fx_est", "x", "y")}

    def record(self) -> None:
        tr, est = self.core.truth, self.core.est
        h = self.history
        for key, value in (("t", tr["t"][0]), ("vx", tr["vx"][0]), ("vx_est", est["vx"][0]), ("slip", tr["slip"][0]),
                           ("slip_est", est["slip"][0]), ("Fx", tr["Fx"][0]), ("Fx_est", est["Fx"][0]),
                           ("x", tr["x"][0]), ("y", tr["y"][0])):
            h[key].append(np.array(value, dtype=float))

    def draw(self) -> np.ndarray | None:
        """The current frame as an (HEIGHT, WIDTH, 3) uint8 array (None in human mode, which shows a window)."""
        if not self.history["t"]:
            self.record()
        self._draw_top()
        self._draw_traces()
        self.fig.tight_layout()
        self.fig.canvas.draw()
        if self.human:
            self._plt.pause(0.001)
            return None
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def _draw_top(self) -> None:
        from matplotlib import cm
        from matplotlib.patches import Polygon

        ax = self.ax_top
        ax.clear()
        p = self.core.car.vehicle_params[0]
        tr = self.core.truth
        x, y, psi = tr["x"][0], tr["y"][0], tr["psi"][0]
        c, s = np.cos(psi), np.sin(psi)

        def world(px, py):
            return np.stack([x + px * c - py * s, y + px * s + py * c], axis=-1)

        length, width = p.lf + p.lr + 1.6, 2 * p.half_track_front + 0.2
        body = world(np.array([1, 1, -1, -1]) * length / 2 + (p.lf - p.lr) / 2, np.array([1, -1, -1, 1]) * width / 2)
        ax.add_patch(Polygon(body, closed=True, fc="0.85", ec="0.3"))
        slip = np.clip((tr["slip"][0] - SLIP_RANGE[0]) / (SLIP_RANGE[1] - SLIP_RANGE[0]), 0, 1)
        steer = tr["steer"][0]
        for i, (cx, cy) in enumerate(zip(p.corner_x, p.corner_y)):
            d = steer[i] if i < 2 else 0.0
            wl, ww = p.wheel_radius, 0.1
            local = np.array([[wl, ww], [wl, -ww], [-wl, -ww], [-wl, ww]])
            rot = np.array([[np.cos(d), -np.sin(d)], [np.sin(d), np.cos(d)]])
            pts = local @ rot.T + [cx, cy]
            ax.add_patch(Polygon(world(pts[:, 0], pts[:, 1]), closed=True, fc=cm.RdYlGn_r(slip[i]), ec="k"))
        h = self.history
        ax.plot(h["x"], h["y"], color="C0", lw=1)
        ax.set_xlim(x - 6, x + 6)
        ax.set_ylim(y - 6, y + 6)
        ax.set_aspect("equal")
        ax.set_title(f"t = {tr['t'][0]:.2f} s   v = {tr['vx'][0] * 3.6:.1f} km/h", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")

    def _draw_traces(self) -> None:
        h = {k: np.array(v) for k, v in self.history.items()}
        t = h["t"]
        for ax in (self.ax_speed, self.ax_slip, self.ax_force):
            ax.clear()
            ax.grid(alpha=0.3)
        self.ax_speed.plot(t, h["vx"] * 3.6, "k", label="true")
        self.ax_speed.plot(t, h["vx_est"] * 3.6, "C1--", label="estimated")
        self.ax_speed.set_ylabel("vx [km/h]")
        self.ax_speed.legend(fontsize=7)
        for i, w in enumerate(("fl", "fr", "rl", "rr")):
            self.ax_slip.plot(t, h["slip"][:, i], color=f"C{i}", label=w)
            self.ax_slip.plot(t, h["slip_est"][:, i], color=f"C{i}", ls="--", lw=0.8)
            self.ax_force.plot(t, h["Fx"][:, i], color=f"C{i}")
            self.ax_force.plot(t, h["Fx_est"][:, i], color=f"C{i}", ls="--", lw=0.8)
        self.ax_slip.set_ylabel("slip [-]")
        self.ax_slip.legend(fontsize=7, ncol=4)
        self.ax_force.set_ylabel("Fx [N]")
        self.ax_force.set_xlabel("t [s] (solid true, dashed estimated)")

    def close(self) -> None:
        self._plt.close(self.fig)
