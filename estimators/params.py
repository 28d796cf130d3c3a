"""Estimator parameters: the paper's vehicle data (Table 1) and the filter tuning.

All values are SI. The estimator is a model of its own and does not read the truth plant's
parameter set; keeping the two apart is what lets the plant be varied against a fixed
estimator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

#: (field, lower, upper): every field must be finite and lie in (lower, upper].
_RANGES: tuple[tuple[str, float, float], ...] = (
    ("m", 0.0, 1e5),
    ("Iz", 0.0, 1e6),
    ("Iw", 0.0, 1e3),
    ("Rw", 0.0, 5.0),
    ("Lf", 0.0, 10.0),
    ("Lr", 0.0, 10.0),
    ("Tf", 0.0, 5.0),
    ("Tr", 0.0, 5.0),
    ("g", 0.0, 100.0),
    ("tau_force", 0.0, 100.0),
    ("mu_max", 0.0, 3.0),
    ("force_std_fraction", 0.0, 1.0),
    ("sigma_ax", 0.0, 100.0),
    ("sigma_ay", 0.0, 100.0),
    ("sigma_r", 0.0, 10.0),
    ("sigma_omega", 0.0, 100.0),
    ("accel_noise", 0.0, 100.0),
    ("yaw_accel_noise", 0.0, 100.0),
    ("wheel_accel_noise", 0.0, 1e4),
    ("slip_v_min", 0.0, 10.0),
    ("slip_stiffness", 0.0, 1e3),
    ("cornering_stiffness", 0.0, 1e3),
    ("link_speed_std", 0.0, 100.0),
    ("link_slip_std", 0.0, 10.0),
    ("link_slip_gain", 0.0, 1e3),
    ("link_slip_range", 0.0, 1.0),
    ("link_force_gain", 0.0, 1e3),
    ("link_sat_gain", 0.0, 1e3),
    ("link_sat_ratio", 0.0, 1e3),
    ("link_lat_std", 0.0, 10.0),
    ("link_lat_gain", 0.0, 1e3),
    ("link_lat_slip_gain", 0.0, 1e3),
)
#: Fields added since: packed after the derived values (:data:`PACKED`), so that the index of every
#: earlier entry, which compiled kernels cached on disk hold as a constant, stays what it was.
_ADDED_RANGES: tuple[tuple[str, float, float], ...] = (
    ("link_lat_fade_speed", 0.0, 100.0),
    ("gate_sigma", 0.0, 1e3),
    ("stale_sigma", 0.0, 1e3),
    ("wheel_proxy_std", 0.0, 100.0),
    ("wheel_proxy_slope", 0.0, 1.0),
    ("wheel_proxy_margin", 0.0, 1e4),
    ("fault_samples", 0.0, 1e4),
    ("readmit_samples", 0.0, 1e4),
    ("accel_max", 0.0, 1e3),
    ("yaw_rate_max", 0.0, 100.0),
    ("omega_max", 0.0, 1e4),
    ("steer_max", 0.0, 3.2),
    ("brake_max", 0.0, 1e6),
    ("brake_jump", 0.0, 1e6),
    ("steer_jump", 0.0, 10.0),
)


@dataclass(frozen=True)
class EstimatorParams:
    """Vehicle data and tuning of the 7-DOF estimator model (SI units).

    Vehicle (paper, Table 1): ``m`` [kg], ``Iz`` [kg m^2], ``Iw`` per wheel [kg m^2],
    ``Rw`` rolling radius [m], ``Lf``/``Lr`` CG to front/rear axle [m], ``Tf``/``Tr`` half
    tracks [m], ``g`` [m/s^2].

    Friction forces (paper §5): first-order Gauss–Markov with time constant ``tau_force``
    [s]. The stationary standard deviation of each wheel's ``Fx`` is
    ``force_std_fraction * mu_max * Fz_static(wheel)`` and of each axle's lateral force
    ``force_std_fraction * mu_max * Fz_static(axle)``: bounded by the largest force the road
    can carry at static load.

    Measurement noise std: ``sigma_ax``, ``sigma_ay`` [m/s^2], ``sigma_r`` [rad/s],
    ``sigma_omega`` [rad/s]. The defaults of ``sigma_ay``, ``sigma_r`` and ``sigma_omega`` are
    about twice the sensor noise of SPEC §4, to cover sensor bias and the error of the 7-DOF
    model against the real car. ``sigma_ax`` is closer to the sensor's 0.05: under full braking
    no wheel anchors the speed, which is then dead-reckoned from the estimated forces over the
    mass, so the force sum must reproduce the measured deceleration. The wheel dynamics give the
    forces without the mass: with a payload (up to 300 kg, 23 % of ``m``, in the ``random``
    scenario) they are too large for the nominal mass. At 0.1 the speed estimate fell 0.8 m/s
    per second faster than the car (a 274 kg payload on high friction), enough for an
    estimator-fed slip controller to lock the wheels at the end of the stop; at 0.05 the
    rule-based ABS, which times its phases on the estimated wheel speeds, lost 3.7 % of
    efficiency on snow against its truth-fed run. 0.06 keeps both within their limits
    (``abs-env compare --preset full``).

    Model-error process noise, white in continuous time (per-step std = value * sqrt(dt)):
    ``accel_noise`` on vx, vy [m/s^2/sqrt(Hz)], ``yaw_accel_noise`` on r
    [rad/s^2/sqrt(Hz)], ``wheel_accel_noise`` on the wheel spins [rad/s^2/sqrt(Hz)].

    ``slip_v_min`` [m/s]: regularisation speed of the slip denominator (see
    :mod:`estimators.kinematics`).

    Velocity link of the ``observable`` variant (see :mod:`estimators.model`):
    ``slip_stiffness`` longitudinal slip stiffness per unit wheel load [1],
    ``cornering_stiffness`` axle cornering stiffness per unit axle load [1/rad],
    ``link_speed_std`` [m/s] and ``link_slip_std`` [1] the std of the longitudinal link in
    the linear tire range, ``link_slip_gain`` [1] its growth with the estimated braking slip beyond
    ``link_slip_range`` [1], ``link_force_gain`` [1] its growth with the squared force
    utilisation ``|Fx| / (mu_max Fz)``, ``link_sat_gain`` [1] its growth per unit of a braked
    wheel's slip beyond ``link_sat_ratio`` [1] times the slip that its estimated force implies
    under the linear tire (``|Fx| / (slip_stiffness Fz)``) plus three
    wheel-speed noise stds (a saturated tire on low friction; the default switches the link off
    there), ``link_lat_std`` [1] the std of the lateral link as a
    fraction of axle load, ``link_lat_gain`` [1] its growth with the squared lateral
    force utilisation and ``link_lat_slip_gain`` [1] its growth, in axle loads, per unit of
    the axle's larger slip beyond ``link_slip_range`` (default as ``link_slip_gain``: on a
    locked axle the lateral link is about five axle loads wide, i.e. off).
    ``link_lat_fade_speed`` [m/s]: below it the slip-angle terms of the lateral link fade out
    linearly with the speed estimate (at rest the link says Fy = 0: a steered car at standstill
    has no slip angle, whatever δ; :mod:`estimators.model`).

    Sensor screening of the default (``observable``) :class:`estimators.SquareRootEKF`
    (:mod:`estimators.guard`): ``gate_sigma`` [1] the gate on a fresh sample's residual against
    the prediction, in innovation stds; ``stale_sigma`` [1] the same for a sample that repeats the
    channel's previous one exactly (a held or frozen value, never used); ``fault_samples`` and
    ``readmit_samples`` [samples] the persistence that declares a channel faulty and re-admits
    it; ``wheel_proxy_std`` [rad/s] the std of the stand-in for a faulty wheel speed (the speed of the
    other wheel on its axle at the same slip velocity, slower by ``wheel_proxy_slope`` [rad/s per N m]
    times the wheel's brake torque in excess of its partner's less ``wheel_proxy_margin`` [N m], so that
    a slip controller settles that wheel's torque that much below its partner's); plausible ranges ``|ax|, |ay| <= accel_max`` [m/s^2], ``|r| <= yaw_rate_max`` [rad/s],
    ``-3 sigma_omega <= ω <= omega_max`` [rad/s], ``|δ| <= steer_max`` [rad],
    ``-brake_jump <= Tb <= brake_max`` [N m]; an input that moves by more than ``brake_jump``
    [N m] (brake) or ``steer_jump`` [rad] (steering) in one sample is a spike (the actuators are
    rate-limited far below that).
    """

    m: float = 1301.0
    Iz: float = 1627.0
    Iw: float = 4.07
    Rw: float = 0.33
    Lf: float = 1.0
    Lr: float = 1.45
    Tf: float = 0.78
    Tr: float = 0.77
    g: float = 9.81
    tau_force: float = 0.5
    mu_max: float = 1.2
    force_std_fraction: float = 1.0
    sigma_ax: float = 0.06
    sigma_ay: float = 0.1
    sigma_r: float = 0.01
    sigma_omega: float = 0.1
    accel_noise: float = 0.05
    yaw_accel_noise: float = 0.01
    wheel_accel_noise: float = 0.5
    slip_v_min: float = 0.5
    slip_stiffness: float = 20.0
    cornering_stiffness: float = 10.0
    link_speed_std: float = 0.05
    link_slip_std: float = 0.01
    link_slip_gain: float = 5.0
    link_slip_range: float = 0.03
    link_force_gain: float = 0.1
    link_sat_gain: float = 200.0
    link_sat_ratio: float = 10.0
    link_lat_std: float = 1.0
    link_lat_gain: float = 0.5
    link_lat_slip_gain: float = 5.0
    link_lat_fade_speed: float = 3.0
    gate_sigma: float = 10.0
    stale_sigma: float = 1.0
    wheel_proxy_std: float = 0.5
    wheel_proxy_slope: float = 0.005
    wheel_proxy_margin: float = 200.0
    fault_samples: float = 10.0
    readmit_samples: float = 10.0
    accel_max: float = 30.0
    yaw_rate_max: float = 3.0
    omega_max: float = 400.0
    steer_max: float = 1.0
    brake_max: float = 1e4
    brake_jump: float = 1000.0
    steer_jump: float = 0.2

    def __post_init__(self) -> None:
        for name, lo, hi in _RANGES + _ADDED_RANGES:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not lo < value <= hi:
                raise ValueError(f"EstimatorParams.{name} must be a finite number in ({lo}, {hi}], got {value!r}")

    @property
    def wheel_loads(self) -> np.ndarray:
        """Static vertical load per wheel (fl, fr, rl, rr) [N]."""
        wheelbase = self.Lf + self.Lr
        front = self.m * self.g * self.Lr / (2.0 * wheelbase)
        rear = self.m * self.g * self.Lf / (2.0 * wheelbase)
        return np.array([front, front, rear, rear])

    def packed(self, dt: float) -> np.ndarray:
        """Parameters as a float64 array for the compiled kernels (layout: :data:`PACKED`)."""
        loads = self.wheel_loads
        phi = math.exp(-dt / self.tau_force)
        values = {f.name: float(getattr(self, f.name)) for f in fields(self)}
        values.update(dt=dt, phi=phi, Fz_fl=loads[0], Fz_rl=loads[2])
        return np.array([values[k] for k in PACKED])


#: Order of :meth:`EstimatorParams.packed`; the kernels index it through :data:`IDX`.
PACKED: tuple[str, ...] = (tuple(r[0] for r in _RANGES) + ("dt", "phi", "Fz_fl", "Fz_rl")
                           + tuple(r[0] for r in _ADDED_RANGES))
IDX: dict[str, int] = {k: i for i, k in enumerate(PACKED)}
