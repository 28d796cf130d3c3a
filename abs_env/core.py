"""The batched core shared by the single environment and the native vector environment.

One control step (SPEC §1): action -> controller command -> min(command, driver demand) ->
brake actuators -> plant (RK4 substeps) -> sensors -> estimator -> observation; reward,
metrics and ``info["true"]`` come from the plant's truth, which the observation never sees
unless ``obs_mode="true"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from abs_env import core_kernels as K
from abs_env.checks import is_real
from abs_env import interface as I
from abs_env import observation as O
from abs_env.estimation import ESTIMATORS, make_estimator
from abs_env import metrics as M
from abs_env.scenarios import FULL, BrakeDemand, RandomScenario, Scenario, SteerProfile, get_scenario, max_duration
from abs_env.sensors import AX, BRAKE, NC, OMEGA, STEER, YAW_RATE, SensorConfig, SensorFaults, Sensors
from abs_env.tires import TIRE_MODELS
from abs_env.vehicle import GRAVITY, Vehicle, VehicleParams
from abs_env.vehicle import layout as L
from abs_env.vehicle.trim import steady_turn
from abs_env.warmup import while_cold

OBS_MODES = ("estimated", "measured", "true")
ACTION_MODES = ("torque", "valve")
V1_ACTION_MODES = ("fraction", "valve")  # ABS-v1: fraction of the driver's demand (abs_env.interface), or valves
LOCK_SLIP = 0.9  # braking slip above which a wheel counts as locked (SPEC §8)
MAX_DRAWS = 100  # redraws of a randomised start before reset gives up
LOCK_SPEED = 3.0  # m/s: locks below this speed are neither penalised nor counted
VALVE_RATES = np.array([-30000.0, 0.0, 15000.0])  # N m/s of command change for dump, hold, build
TRUE_KEYS = ("t", "x", "y", "psi", "vx", "vy", "r", "ax", "ay", "omega", "slip", "slip_angle", "Fx", "Fy", "Fz",
             "brake_torque", "distance", "mu")
METRIC_KEYS = ("stopped", "stopping_distance", "ideal_distance", "efficiency", "slip_rmse", "lock_time",
               "max_yaw_rate_error", "lateral_deviation", "heading_change", "max_sideslip", "unstable", "vx_rmse",
               "vy_rmse", "r_rmse", "slip_est_rmse", "Fx_rmse", "Fyf_rmse", "Fyr_rmse", "duration", "initial_speed",
               "nis_mean", "nis_ratio", "nees_mean")
EST_ERROR_KEYS = ("vx_rmse", "vy_rmse", "r_rmse", "slip_est_rmse", "Fx_rmse", "Fyf_rmse", "Fyr_rmse")
Y_CHANNELS = slice(AX, OMEGA + 4)  # the estimator's y = [ax, ay, r, ω×4] = sensor channels 0-6 (a view)


@dataclass(frozen=True)
class RewardWeights(I.Weights):
    """Reward per control step (SPEC §6), computed from truth:

    -distance * step_distance / ideal_distance - lock * locked_wheels * dt
    - yaw * |r - r_intended| * dt - jerk * |Δ normalised action|²,

    so that with the defaults the return of a stop is about -stopping_distance / ideal_distance.
    Locked wheels count only above 3 m/s; distance counts from brake onset.
    """

    distance: float = 1.0
    lock: float = 0.5  # per wheel-second of lock
    yaw: float = 1.0  # per rad of integrated yaw-rate error
    jerk: float = 0.01  # per squared change of the normalised action


def _per_rule(table: np.ndarray, i: int, values: list[float]) -> np.ndarray:
    """`table` (N, rules) with row i's first len(values) entries set, widened with zeros if needed."""
    if len(values) > table.shape[1]:
        table = np.pad(table, ((0, 0), (0, len(values) - table.shape[1])))
    table[i, : len(values)] = values
    return table


def _choice(name: str, value, valid) -> None:
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(map(str, valid))}")


def _number(name: str, value, lo: float, hi: float) -> float:
    """`value` as a float: any real number (numpy scalars included; no bool, string or complex) in [lo, hi]."""
    if not is_real(value) or not lo <= value <= hi:
        raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")
    return float(value)


class ABSCore:
    """N environments advanced together; keyword arguments as :class:`abs_env.env.ABSEnv`.

    interface: "v0" (``ABS-v0``) or "v1" (``ABS-v1``: the action as a fraction of the driver's
    demand, ``action_scale`` "log" or "linear", the observation features of ``OBS_SIZE_V1``, the
    reward of ``abs_env.interface.RewardWeightsV1``); see ``abs_env.interface`` and docs/env_card.md.

    Failures leave no half-applied state behind unnoticed. :meth:`reset` draws and checks
    everything that can be refused (the scenarios, their steady circles and ideal distances)
    before it writes anything, so a refused reset changes nothing. A step cannot be checked
    ahead in the same way (the estimator, a custom scenario's brake or steer function and the
    reward run on the state the plant has just reached), so if anything raises once
    :meth:`step` (or :meth:`reset`) has begun to write, the core is marked as needing a reset:
    every further step raises a RuntimeError that names ``reset()`` and the original error,
    until a reset of all environments succeeds.
    """

    @while_cold
    def __init__(
        self,
        num_envs: int,
        scenario: Union[str, Scenario, RandomScenario] = "straight_dry",
        tire: str = "sti",
        obs_mode: str = "estimated",
        estimator: str = "srekf",
        action_mode: str | None = None,
        control_dt: float = 0.01,
        physics_dt: float = 0.001,
        noise_scale: float = 1.0,
        sensor_faults: Union[dict, SensorFaults, None] = None,
        reward_weights: Union[dict, RewardWeights, None] = None,
        vehicle_params: VehicleParams | None = None,
        interface: str = "v0",
        action_scale: str | None = None,
    ) -> None:
        self.scenario = get_scenario(scenario)
        _choice("interface", interface, I.INTERFACES)
        self.interface = interface
        self.v1 = v1 = interface == "v1"
        if action_mode is None:
            action_mode = "fraction" if v1 else "torque"
        _choice("tire", tire, TIRE_MODELS)
        _choice("obs_mode", obs_mode, OBS_MODES)
        _choice("estimator", estimator, ESTIMATORS)
        _choice("action_mode", action_mode, V1_ACTION_MODES if v1 else ACTION_MODES)
        if v1:
            self.action_scale = "log" if action_scale is None else action_scale
            _choice("action_scale", self.action_scale, I.ACTION_SCALES)
        elif action_scale is not None:
            raise ValueError("action_scale is an abs_env/ABS-v1 option (ABS-v0 maps its action linearly to [0, T_max])")
        else:
            self.action_scale = None
        physics_dt = _number("physics_dt", physics_dt, 1e-4, 5e-3)
        control_dt = _number("control_dt", control_dt, 0.001, 0.02)
        substeps = round(control_dt / physics_dt)
        if abs(substeps * physics_dt - control_dt) > 1e-9:
            raise ValueError(f"control_dt ({control_dt}) must be a whole multiple of physics_dt ({physics_dt})")
        self.num_envs = n = int(num_envs)
        self.tire_name, self.obs_mode, self.action_mode = tire, obs_mode, action_mode
        self.estimator_name = estimator
        self.control_dt, self.substeps = control_dt, substeps
        self.noise_scale = _number("noise_scale", noise_scale, 0.0, 10.0)
        self.weights = (I.RewardWeightsV1 if v1 else RewardWeights).from_value(reward_weights)
        self.base_params = vehicle_params or VehicleParams.paper_sedan()
        self.car = Vehicle(self.base_params, tire=tire, num_vehicles=n, physics_dt=physics_dt)
        self.sensors = Sensors(n, SensorConfig(), SensorFaults.from_dict(sensor_faults))
        self.estimator = make_estimator(estimator, n, control_dt)
        fz = self.base_params.static_wheel_loads
        _, c_alpha = self.car.tire.stiffness(fz, 1.0, 0)
        self._mean_load = float(fz.mean())
        self._rule_peak_slip = np.zeros((n, 1))  # (N, rules): peak slip of each rule's surface
        self._understeer = fz[:2].sum() / (2 * c_alpha[0]) - fz[2:].sum() / (2 * c_alpha[2])  # rad per g

        self.obs_size = O.OBS_SIZE_V1 if v1 else O.OBS_SIZE
        self.obs = np.zeros((n, self.obs_size), dtype=np.float32)
        self.scenarios: list = [None] * n
        self.meas = np.zeros((n, NC))
        self.est: dict[str, np.ndarray] = self.estimator.current
        self.truth: dict[str, np.ndarray] = self.car.truth
        self._mode = {"estimated": K.MODE_ESTIMATED, "measured": K.MODE_MEASURED, "true": K.MODE_TRUE}[obs_mode]
        self._action = np.zeros((n, 4))  # normalised action of the last step
        self._normalised = np.zeros((n, 4))
        self._command = np.zeros((n, 4))
        self._demand = np.zeros((n, 4))  # driver demand at the current time, N m
        self._steer = np.zeros(n)  # driver (or trim) steering at the current time, rad
        self._brake_max = np.tile(self.base_params.brake_max, (n, 1))
        self._brake_prof = np.zeros((n, 7))  # level x4, ramp, start, release (vectorised BrakeDemand)
        self._steer_prof = np.zeros((n, 3))  # initial, angle, start (vectorised SteerProfile)
        self._custom = np.zeros(n, dtype=bool)  # driver inputs given as functions
        self._passthrough = np.zeros(n, dtype=bool)
        self._steer_hold = np.full(n, np.nan)
        self._prev_wheel = np.zeros((n, 4))  # wheel circumferential speed of the observed source, m/s
        self._wheel_scratch = np.zeros(4)
        self._prev_dist = np.zeros(n)
        self._prev_speed = np.zeros(n)  # ground speed at the last step, m/s
        self._steps = np.zeros(n, dtype=np.int64)
        self._max_steps = np.zeros(n, dtype=np.int64)
        self._acc = np.zeros((n, K.NA))
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self.step_limit: int | None = None  # ABS-v1 vector env: truncate no later than this many steps
        self.failed: str | None = None  # why the state is half-written (a step or reset raised); None when sound
        if v1:
            p = self.base_params
            self._log_range = I.LOG_RANGE if self.action_scale == "log" else 1.0
            self._neutral = I.NEUTRAL_ACTION if action_mode == "fraction" else 0.0
            self._rule_peak_mu = np.zeros((n, 1))  # (N, rules): peak friction of each rule's surface
            self._heading_err = np.zeros(n)  # rad: integral of r - r_intended
            self.wheel_charge = np.zeros((n, 4))  # each wheel's own share of the last reward (abs_env.wheels)
            self._bookkeeping_reward = np.zeros(n)  # the v0 reward the shared kernel computes, unused
            self._transfer_per_ax = p.mass * p.cg_height / (2.0 * p.wheelbase)  # N per m/s² per wheel
            self._fz_static = np.ascontiguousarray(p.static_wheel_loads, dtype=np.float64)

    @property
    def max_episode_steps(self) -> int:
        """The longest episode (control steps) the scenario can produce (its longest duration / control_dt)."""
        return max(1, int(round(max_duration(self.scenario) / self.control_dt)))

    def scenario_info(self, i: int) -> dict:
        """The scenario of env i's current episode (for ``info["scenario"]`` at reset): plain values."""
        s = self.scenarios[i]
        return {
            "name": s.name,
            "description": s.description,
            "speed": float(s.speed),
            "heading": float(s.heading),
            "road": s.friction_map.describe(),
            "turn_radius": math.inf if s.turn_radius is None else float(s.turn_radius),
            "payload": float(s.payload),
            "noise_scale": float(s.noise_scale) * self.noise_scale,
            "duration": float(s.duration),
        }

    # ------------------------------------------------------------------ driver
    def _driver(self, t: np.ndarray) -> None:
        """Driver brake demand and steering of every env at times t (N,)."""
        K.driver_inputs(t, self._brake_prof, self._steer_prof, self._steer_hold, self._demand, self._steer)
        for i in np.flatnonzero(self._custom):
            s = self.scenarios[i]
            self._demand[i] = s.brake_torque(float(t[i]), self._brake_max[i])
            if np.isnan(self._steer_hold[i]):
                self._steer[i] = s.steer_angle(float(t[i]))

    def _set_profiles(self, i: int, s: Scenario) -> None:
        self._passthrough[i] = s.passthrough
        self._custom[i] = not (isinstance(s.brake, BrakeDemand) and isinstance(s.steer, SteerProfile))
        if isinstance(s.brake, BrakeDemand):
            b = s.brake
            level = self._brake_max[i] if b.level == FULL else np.broadcast_to(np.asarray(b.level, float), (4,))
            release = np.inf if b.release is None else b.release
            self._brake_prof[i] = [*np.minimum(level, self._brake_max[i]), b.ramp, b.start, release]
        if isinstance(s.steer, SteerProfile):
            self._steer_prof[i] = [s.steer.initial, s.steer.angle, s.steer.start]

    # ------------------------------------------------------------------ reset
    def _draw(self, rng: np.random.Generator) -> tuple[Scenario, VehicleParams, tuple | None]:
        """The episode's scenario, its vehicle parameters and, for a curved start, its steady turn
        (:func:`abs_env.vehicle.trim.steady_turn`'s state and road-wheel angle; None when straight).
        A randomised curved start whose circle the car cannot hold (``steady_turn`` raises: on ice
        at high speed drag and rolling resistance exceed what the tyres carry) is drawn again; a
        fixed scenario raises."""
        redraw = isinstance(self.scenario, RandomScenario)
        for _ in range(MAX_DRAWS):
            s = self.scenario.sample(rng)
            params = s.vehicle_params(self.base_params)
            if s.turn_radius is None:
                return s, params, None
            try:
                return s, params, steady_turn(params, self.tire_name, s.speed, s.turn_radius, s.friction_map.base)
            except ValueError:
                if not redraw:
                    raise
        raise ValueError(f"scenario {self.scenario.name!r}: {MAX_DRAWS} draws in a row had a steady circle "
                         "the tyres cannot hold")

    @while_cold
    def reset(self, indices: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Start new episodes for `indices`, each drawing its scenario and noise from its own generator.

        Everything that can be refused is computed before the first write (a refused draw leaves
        the state as it was); an error after that marks the core as needing a reset (``failed``).
        A successful reset of every environment clears that mark.
        """
        idx = np.asarray(indices, dtype=np.int64)
        if idx.ndim != 1 or len(idx) != len(rngs) or (idx < 0).any() or (idx >= self.num_envs).any():
            raise ValueError(f"reset: indices must be a 1-D array of env indices in [0, {self.num_envs}) with one "
                             f"generator each, got {len(rngs)} generators for {idx!r}")
        if not len(idx):
            return
        scen, params, turns = zip(*[self._draw(rng) for rng in rngs])
        ideal = [M.ideal_distance(s, self.car.tire, p) for s, p in zip(scen, params)]
        lanes = [M.lane_limit(s) for s in scen]
        try:
            self._reset(idx, rngs, scen, params, turns, ideal, lanes)
        except BaseException as exc:
            self.failed = f"reset() raised {type(exc).__name__}: {exc}"
            raise
        if self.failed is not None and len(np.unique(idx)) == self.num_envs:
            self.failed = None

    def _reset(self, idx, rngs, scen, params, turns, ideal, lanes) -> None:
        speeds = np.array([s.speed for s in scen])
        headings = np.array([s.heading for s in scen])
        self.car.reset(speed=speeds, road=[s.friction_map for s in scen], heading=headings, params=params, indices=idx)
        acc = self._acc
        acc[idx] = 0.0
        acc[idx, K.A_ONSET] = np.nan
        acc[idx, K.A_STOP] = np.nan
        acc[idx, K.A_SPEED0] = speeds
        acc[idx, K.A_HEADING0] = headings
        acc[idx, K.A_RADIUS] = np.inf
        for j, i in enumerate(idx):
            s = scen[j]
            self.scenarios[i] = s
            self._brake_max[i] = params[j].brake_max
            self._steer_hold[i] = np.nan
            if turns[j] is not None:
                state, hold = turns[j]
                state = state.copy()
                state[L.YAW] = s.heading
                self.car.set_state(state[None, :], indices=[i])
                self._steer_hold[i] = hold
                acc[i, K.A_RADIUS] = s.turn_radius
            acc[i, K.A_IDEAL] = ideal[j]
            acc[i, K.A_LANE] = lanes[j]
            rows = s.friction_map.to_array()
            peaks = [M.surface_peak(self.car.tire, self._mean_load, row[6], int(row[5])) for row in rows]
            self._rule_peak_slip = _per_rule(self._rule_peak_slip, i, [slip for slip, _ in peaks])
            if self.v1:
                self._rule_peak_mu = _per_rule(self._rule_peak_mu, i, [mu for _, mu in peaks])
            self._set_profiles(i, s)
        self._steps[idx] = 0
        self._max_steps[idx] = [max(1, int(round(s.duration / self.control_dt))) for s in scen]
        if self.step_limit is not None:
            self._max_steps[idx] = np.minimum(self._max_steps[idx], self.step_limit)
        self._action[idx] = 0.0
        if self.v1:
            self._action[idx] = self._neutral
            self._normalised[idx] = self._neutral
            self._heading_err[idx] = 0.0
        self._command[idx] = 0.0
        self.sensors.reset(rngs, idx, np.array([s.noise_scale for s in scen]) * self.noise_scale)
        truth = self.car.truth
        self.truth = truth
        self.meas[idx] = self.sensors.measure(truth, idx)
        wheel = self.meas[idx, OMEGA : OMEGA + 4]
        self.estimator.reset(idx, vx0=wheel.mean(axis=1) * self.base_params.wheel_radius, omega0=wheel,
                             r0=self.meas[idx, YAW_RATE])
        self.est = self.estimator.current
        self._driver(truth["t"])
        self._prev_dist[idx] = truth["distance"][idx]
        self._prev_speed[idx] = np.hypot(truth["vx"][idx], truth["vy"][idx])
        self._observe(idx, first=True)

    # ------------------------------------------------------------------ step
    @while_cold
    def step(self, action: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every environment one control step; `active` marks those whose results count
        (the others are about to be reset and consume no randomness).

        Returns rewards (N,), terminated (N,), truncated (N,) and the episode metrics of the
        environments whose episode ended (dict of (N,) arrays, 0 elsewhere; empty if none ended).

        Failures: the plant and sensors advance first, and the estimator, the driver's
        inputs (a custom scenario's functions) and the reward follow on the new state, so an
        error in any of them cannot be checked ahead. Instead the core is marked as needing a
        reset (``failed``), the error propagates, and every later step raises RuntimeError until
        a reset of all environments.
        """
        if self.failed is not None:
            raise RuntimeError(f"step() refused: the environment's state is half-updated because an earlier "
                               f"{self.failed}; call reset() before stepping again")
        try:
            return self._step(action, active)
        except BaseException as exc:
            self.failed = f"step() raised {type(exc).__name__}: {exc}"
            raise

    def _step(self, action: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        if self.action_mode == "fraction":
            K.brake_fraction(action, self._normalised, self._command, self._demand, self._passthrough, self._log_range)
        else:
            K.brake_command(self.action_mode == "torque", action, self._normalised, self._command, self._demand,
                            self._brake_max, self._passthrough, self.control_dt, VALVE_RATES)
        self.car.step(self._command, self._steer, self.substeps)
        truth = self.car.truth
        self.truth = truth
        idx = np.flatnonzero(active)
        self.meas[idx] = self.sensors.measure(truth, idx)
        m = self.meas
        self.est = self.estimator.step(m[:, BRAKE : BRAKE + 4], m[:, Y_CHANNELS], m[:, STEER])
        self._driver(truth["t"])
        self._observe(np.arange(self.num_envs), first=False)
        e, std, w, p = self.est, self.est["std"], self.weights, self.base_params
        if self.v1:
            K.reward_v1(
                self._reward, self.wheel_charge, self._acc, self._prev_dist, self._normalised, self._action, self._heading_err,
                self._demand, self._steer, self._steps, self._max_steps, w.distance, w.utilisation, w.lock, w.slip,
                w.yaw, w.heading, w.jerk, self.control_dt, p.wheelbase, self._understeer, GRAVITY, p.wheel_radius,
                LOCK_SLIP, LOCK_SPEED, M.STOP_SPEED, self._rule_peak_mu, self._rule_peak_slip, truth["rule"], truth["vx"], truth["vy"], truth["r"],
                truth["slip"], truth["Fx"], truth["Fz"], truth["distance"],
            )
            w = RewardWeights()  # the shared kernel's own (v0) reward goes to a scratch array
        K.reward_and_bookkeeping(
            self._acc, self._bookkeeping_reward if self.v1 else self._reward, self._terminated, self._truncated, self._steps, self._max_steps,
            self._prev_dist, self._prev_speed, self._normalised, self._action, self._demand, self._steer,
            w.distance, w.lock, w.yaw, w.jerk, self.control_dt, p.wheelbase, self._understeer, GRAVITY,
            LOCK_SLIP, LOCK_SPEED, M.STOP_SPEED, M.SIDESLIP_SPEED, self.estimator.has_covariance, self._rule_peak_slip, truth["rule"],
            truth["vx"], truth["vy"], truth["r"], truth["slip"], truth["Fx"], truth["Fy"], truth["distance"],
            truth["x"], truth["y"], truth["psi"], e["vx"], e["vy"], e["r"], e["slip"], e["Fx"], e["Fyf"], e["Fyr"],
            e["nis"], std["vx"], std["vy"], std["r"], std["Fx"],
        )
        done = self._terminated | self._truncated
        metrics = self._metrics(done) if done.any() else {}
        return self._reward.copy(), self._terminated.copy(), self._truncated.copy(), metrics

    # ------------------------------------------------------------------ observation
    def _observe(self, rows: np.ndarray, first: bool) -> None:
        t, e, p = self.truth, self.est, self.base_params
        K.observe(self._mode, first, rows, self.obs[:, : O.OBS_SIZE] if self.v1 else self.obs, self._prev_wheel, self._wheel_scratch, self.control_dt,
                  p.wheel_radius, p.wheel_inertia, t["slip"], t["Fx"], t["omega"], t["brake_torque"], t["vx"], t["vy"],
                  t["r"], t["ax"], t["ay"], t["steer"], self.meas, e["slip"], e["Fx"], e["omega"], e["vx"], e["vy"],
                  e["r"], self._demand)
        if self.v1:
            K.observe_v1(self._mode, rows, self.obs, self._normalised, t["Fx"], t["Fz"], self.meas, self._fz_static,
                         self._transfer_per_ax, O.SCALES["Fx"])

    # ------------------------------------------------------------------ metrics
    def _metrics(self, done: np.ndarray) -> dict[str, np.ndarray]:
        a = self._acc
        n_est = np.maximum(a[:, K.A_EST_N], 1.0)
        rms = np.sqrt(a[:, K.A_EST_SQ : K.A_EST_SQ + 7] / n_est[:, None])
        stopped = ~np.isnan(a[:, K.A_STOP])
        onset = np.where(np.isnan(a[:, K.A_ONSET]), self._prev_dist, a[:, K.A_ONSET])
        stop = np.where(stopped, a[:, K.A_STOP], self._prev_dist - onset)
        ideal = a[:, K.A_IDEAL]
        out = {
            "stopped": stopped.astype(float),
            "stopping_distance": stop,
            "ideal_distance": ideal,
            "efficiency": np.where(stopped, ideal / np.maximum(stop, 1e-9), 0.0),
            "slip_rmse": np.sqrt(a[:, K.A_SLIP_SQ] / np.maximum(a[:, K.A_SLIP_N], 1.0)),
            "lock_time": a[:, K.A_LOCK].copy(),
            "max_yaw_rate_error": a[:, K.A_YAW].copy(),
            "lateral_deviation": a[:, K.A_LATERAL].copy(),
            "heading_change": np.abs(np.angle(np.exp(1j * (self.truth["psi"] - a[:, K.A_HEADING0])))),
            "max_sideslip": a[:, K.A_SIDESLIP].copy(),
            "unstable": M.unstable(a[:, K.A_LOCK], a[:, K.A_SIDESLIP], a[:, K.A_LATERAL], a[:, K.A_LANE]).astype(float),
            **{name: rms[:, j] for j, name in enumerate(EST_ERROR_KEYS)},
            "duration": self._steps * self.control_dt,
            "initial_speed": a[:, K.A_SPEED0].copy(),
        }
        if self.estimator.has_covariance:
            used = np.maximum(self.estimator.channels_used, 1.0)  # the NIS's expectation, summed over the steps
            out.update(nis_mean=a[:, K.A_NIS] / n_est, nis_ratio=a[:, K.A_NIS] / used, nees_mean=a[:, K.A_NEES] / n_est)
        return {k: np.where(done, v, 0.0) for k, v in out.items()}
