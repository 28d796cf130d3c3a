"""The estimator stage of the observation pipeline: names, construction, partial resets.

Every estimator of the ``estimators`` package runs batched over the N environments with the
paper car's data; the environment feeds it the measured brake torques, the measurements
y = [ax, ay, r, ω×4] and the measured steering angle once per control step.
"""

from __future__ import annotations

import numpy as np

import estimators
from estimators import slip
from estimators.peak_friction import PeakFriction

#: Keys of the peak-friction and mass estimate (``estimators.peak_friction``): (N, 4) and (N,) arrays.
PEAK_KEYS = ("mu_peak", "mu_peak_std", "slip_peak")
MASS_KEYS = ("mass", "mass_std")

ESTIMATORS = {
    "srekf": (estimators.SquareRootEKF, "observable"),
    "srekf_paper": (estimators.SquareRootEKF, "paper"),
    "ekf": (estimators.FilterpyEKF, "observable"),
    "ukf": (estimators.FilterpyUKF, "observable"),
    "wheel_speed": (estimators.ReferenceVelocity, "observable"),
}
"""srekf: the paper's square-root EKF with the velocity link (default); srekf_paper: exactly the
paper's measurements; ekf / ukf: filterpy baselines with the same model and tuning;
wheel_speed: the industrial wheel-speed reference velocity (no covariance)."""


class EstimatorStage:
    """A batched estimator with the latest estimate of every environment, resettable per environment."""

    def __init__(self, name: str, num_envs: int, dt: float) -> None:
        cls, variant = ESTIMATORS[name]
        self.name = name
        self.estimator = cls(variant=variant, dt=dt, num_vehicles=num_envs)
        self.has_covariance = name != "wheel_speed"
        self.num_envs = num_envs
        zeros, ones = np.zeros(num_envs), np.ones(num_envs)
        self.current = {"vx": zeros.copy(), "vy": zeros.copy(), "r": zeros.copy(), "omega": np.zeros((num_envs, 4)),
                        "Fx": np.zeros((num_envs, 4)), "Fyf": zeros.copy(), "Fyr": zeros.copy(),
                        "slip": np.zeros((num_envs, 4)), "nis": zeros.copy(),
                        "sensor_ok": np.ones((num_envs, 12), dtype=bool), "rejected": np.zeros(num_envs, np.int64),
                        "std": {k: ones.copy() for k in ("vx", "vy", "r", "Fyf", "Fyr")}}
        self.current["std"].update(omega=np.ones((num_envs, 4)), Fx=np.ones((num_envs, 4)), slip=np.ones((num_envs, 4)))
        #: Measurement rows used by the updates since each environment's reset (the NIS's expectation, summed).
        self.channels_used = np.zeros(num_envs)
        #: Peak friction and mass from the screened samples: the default ``srekf`` only (the others report NaN).
        self.peak = PeakFriction(num_envs, dt, self.estimator.params) if name == "srekf" else None
        self._used = np.ones((num_envs, 7), dtype=bool)
        for key in PEAK_KEYS:
            self.current[key] = np.full((num_envs, 4), np.nan)
        for key in MASS_KEYS:
            self.current[key] = np.full(num_envs, np.nan)
        if self.peak is not None:
            self.peak.prior(np.arange(num_envs), self.current)

    def reset(self, indices: np.ndarray, vx0: np.ndarray, omega0: np.ndarray, r0: np.ndarray | float = 0.0) -> None:
        """Restart the estimates of `indices` from free rolling at vx0 (m/s) with wheel speeds omega0
        (rad/s) and yaw rate r0 (rad/s: the gyro's first sample, so that a car reset on a circle is
        not reported going straight until the first update; vy starts at 0 with its prior std).

        ``current`` becomes a new dict of new arrays: dicts handed out before stay as they were.
        """
        self.estimator.reset(vx0=vx0, r0=r0, omega0=omega0, indices=indices)
        c = {k: v.copy() for k, v in self.current.items() if k != "std"}
        c["std"] = {k: v.copy() for k, v in self.current["std"].items()}
        self.current = c
        c["vx"][indices], c["vy"][indices], c["r"][indices] = vx0, 0.0, r0
        c["omega"][indices] = omega0
        c["Fx"][indices], c["Fyf"][indices], c["Fyr"][indices], c["nis"][indices] = 0.0, 0.0, 0.0, 0.0
        c["sensor_ok"][indices], c["rejected"][indices] = True, 0
        self.channels_used[indices] = 0.0
        if self.peak is not None:
            self.peak.reset(indices)
            self.peak.prior(indices, c)
        p = self.estimator.params
        c["slip"][indices] = slip(vx0, 0.0, r0, omega0, np.zeros(len(indices)), p)
        std = self.estimator.default_std0
        for key, value in (("vx", std[0]), ("vy", std[1]), ("r", std[2]), ("omega", std[3:7]), ("Fx", std[7:11]),
                           ("Fyf", std[11]), ("Fyr", std[12])):
            c["std"][key][indices] = value
        c["std"]["slip"][indices] = std[0] / np.maximum(vx0, p.slip_v_min)[:, None]

    def step(self, brake_torque: np.ndarray, y: np.ndarray, steer: np.ndarray) -> dict:
        """One estimator period for every environment; returns the estimate dict (public signs).

        The dict is new each step (the arrays are not overwritten later); estimators without a
        covariance keep their last reported std (the prior) and NIS 0. ``sensor_ok`` (N, 12) bool:
        the sensor channels (``abs_env.sensors.CHANNELS``) the estimator has not declared faulty;
        ``rejected`` (N,) int: the samples it has left out since the reset (``estimators.guard``).
        ``mu_peak``, ``mu_peak_std``, ``slip_peak`` (N, 4) and ``mass``, ``mass_std`` (N,) [kg]: the
        peak-friction and mass estimate (``estimators.peak_friction``; NaN but for ``srekf``).
        """
        est = self.estimator
        out = est.step(brake_torque, y, steer)
        out["sensor_ok"], out["rejected"] = est.sensor_ok, est.rejected
        if self.peak is not None:
            tb, ys, used = est.screened(self._used)
            out.update(self.peak.step(tb, ys, used, out["slip"], out["std"]["slip"], out["vx"]))
        else:
            out.update({k: self.current[k].copy() for k in PEAK_KEYS + MASS_KEYS})
        self.channels_used += est.channels_used
        if not self.has_covariance:  # copies: the infos of consecutive steps share no array
            out["std"] = {k: v.copy() for k, v in self.current["std"].items()}
            out["nis"] = self.current["nis"].copy()
        out.pop("innovation", None)
        self.current = out
        return out


def make_estimator(name: str, num_envs: int, dt: float) -> EstimatorStage:
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r}; valid: {', '.join(ESTIMATORS)}")
    return EstimatorStage(name, num_envs, dt)
