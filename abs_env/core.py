"""The batched core shared by the single environment and the native vector environment.

One control step (SPEC §1): action -> controller command -> min(command, driver demand) ->
brake actuators -> plant (RK4 substeps) -> sensors -> estimator -> observation; reward,
metrics and ``info["true"]`` come from the plant's truth, which the observation never sees
unless ``obs_mode="true"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from abs_env import observation as O
from abs_env.estimation import ESTIMATORS, make_estimator
from abs_env.metrics import STOP_SPEED, ideal_distance
from abs_env.scenarios import FULL, BrakeDemand, RandomScenario, Scenario, SteerProfile, get_scenario
from abs_env.sensors import AX, AY, BRAKE, NC, OMEGA, STEER, YAW_RATE, SensorConfig, SensorFaults, Sensors
from abs_env.tires import TIRE_MODELS
from abs_env.vehicle import GRAVITY, Vehicle, VehicleParams
from abs_env.vehicle import layout as L
from abs_env.vehicle.outputs import braking_slip
from abs_env.vehicle.trim import steady_turn

OBS_MODES = ("estimated", "measured", "true")
ACTION_MODES = ("torque", "valve")
LOCK_SLIP = 0.9  # braking slip above which a wheel counts as locked (SPEC §8)
LOCK_SPEED = 3.0  # m/s: locks below this speed are neither penalised nor counted
VALVE_RATES = np.array([-30000.0, 0.0, 15000.0])  # N m/s of command change for dump, hold, build
TRUE_KEYS = ("t", "x", "y", "psi", "vx", "vy", "r", "ax", "ay", "omega", "slip", "slip_angle", "Fx", "Fy", "Fz",
             "brake_torque", "distance", "mu")
METRIC_KEYS = ("stopped", "stopping_distance", "ideal_distance", "efficiency", "slip_rmse", "lock_time", "max_yaw_rate_error",
               "lateral_deviation", "heading_change", "vx_rmse", "vy_rmse", "r_rmse", "slip_est_rmse", "Fx_rmse",
               "Fyf_rmse", "Fyr_rmse", "duration", "nis_mean", "nees_mean")
_EST_ERRORS = ("vx", "vy", "r", "slip", "Fx", "Fyf", "Fyr")


@dataclass(frozen=True)
class RewardWeights:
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

    @classmethod
    def from_value(cls, value: "RewardWeights | dict | None") -> "RewardWeights":
        if value is None or isinstance(value, RewardWeights):
            return value or cls()
        if not isinstance(value, dict):
            raise ValueError(f"reward_weights must be a dict, got {type(value).__name__}")
        valid = ("distance", "lock", "yaw", "jerk")
        unknown = sorted(set(value) - set(valid))
        if unknown:
            raise ValueError(f"reward_weights: unknown keys {unknown}; valid: {', '.join(valid)}")
        for k, v in value.items():
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"reward_weights[{k!r}] must be a finite number >= 0, got {v!r}")
        return cls(**value)


def _choice(name: str, value, valid) -> None:
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(map(str, valid))}")


def _number(name: str, value, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")
    return float(value)


class ABSCore:
    """N environments advanced together; keyword arguments as :class:`abs_env.env.ABSEnv`."""

    def __init__(
        self,
        num_envs: int,
        scenario: Union[str, Scenario, RandomScenario] = "straight_dry",
        tire: str = "sti",
        obs_mode: str = "estimated",
        estimator: str = "srekf",
        action_mode: str = "torque",
        control_dt: float = 0.01,
        physics_dt: float = 0.001,
        noise_scale: float = 1.0,
        sensor_faults: Union[dict, SensorFaults, None] = None,
        reward_weights: Union[dict, RewardWeights, None] = None,
        vehicle_params: VehicleParams | None = None,
    ) -> None:
        self.scenario = get_scenario(scenario)
        _choice("tire", tire, TIRE_MODELS)
        _choice("obs_mode", obs_mode, OBS_MODES)
        _choice("estimator", estimator, ESTIMATORS)
        _choice("action_mode", action_mode, ACTION_MODES)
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
        self.weights = RewardWeights.from_value(reward_weights)
        self.base_params = vehicle_params or VehicleParams.paper_sedan()
        self.car = Vehicle(self.base_params, tire=tire, num_vehicles=n, physics_dt=physics_dt)
        self.sensors = Sensors(n, SensorConfig(), SensorFaults.from_dict(sensor_faults))
        self.estimator = make_estimator(estimator, n, control_dt)
        fz = self.base_params.static_wheel_loads
        _, c_alpha = self.car.tire.stiffness(fz, 1.0, 0)
        self._mean_load = float(fz.mean())
        self._slip_cache: dict[float, float] = {}
        self._understeer = fz[:2].sum() / (2 * c_alpha[0]) - fz[2:].sum() / (2 * c_alpha[2])  # rad per g

        self.obs = np.zeros((n, O.OBS_SIZE), dtype=np.float32)
        self.scenarios: list = [None] * n
        self.meas = np.zeros((n, NC))
        self.est: dict[str, np.ndarray] = {}
        self.truth: dict[str, np.ndarray] = {}
        self._action = np.zeros((n, 4))
        self._command = np.zeros((n, 4))
        self._demand = np.zeros((n, 4))
        self._brake_max = np.tile(self.base_params.brake_max, (n, 1))
        self._brake_prof = np.zeros((n, 7))  # level x4, ramp, start, release (vectorised BrakeDemand)
        self._steer_prof = np.zeros((n, 3))  # initial, angle, start (vectorised SteerProfile)
        self._custom = np.zeros(n, dtype=bool)  # driver inputs given as functions
        self._passthrough = np.zeros(n, dtype=bool)
        self._steer_hold = np.full(n, np.nan)
        self._prev_wheel = np.zeros((n, 4))  # wheel circumferential speed of the observed source, m/s
        self._prev_dist = np.zeros(n)
        self._prev_vx = np.zeros(n)
        ep = ("steps", "max_steps")
        self._steps, self._max_steps = (np.zeros(n, dtype=np.int64) for _ in ep)
        self._acc = {k: np.zeros(n) for k in ("onset", "stop", "ideal", "speed0", "heading0", "radius",
                                             "slip_sq", "slip_n", "lock_time", "yaw_err", "lateral",
                                             "est_n", "nis", "nees")}
        self._est_sq = np.zeros((n, len(_EST_ERRORS)))

    # ------------------------------------------------------------------ driver
    def _driver(self, t: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Driver brake demand (len, 4) N m and steering (len,) rad at times t (len,) for envs idx."""
        bp, sp = self._brake_prof[idx], self._steer_prof[idx]
        ramp = np.where(bp[:, 4] > 0, np.clip((t - bp[:, 5]) / np.maximum(bp[:, 4], 1e-12), 0, 1), 1.0)
        on = (t >= bp[:, 5]) & (t < bp[:, 6])
        demand = bp[:, :4] * (ramp * on)[:, None]
        steer = np.where(t >= sp[:, 2], sp[:, 1], sp[:, 0])
        for j in np.flatnonzero(self._custom[idx]):
            i = idx[j]
            s = self.scenarios[i]
            demand[j] = s.brake_torque(float(t[j]), self._brake_max[i])
            steer[j] = s.steer_angle(float(t[j]))
        hold = self._steer_hold[idx]
        return demand, np.where(np.isnan(hold), steer, hold)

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
    def reset(self, indices: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Start new episodes for `indices`, each drawing its scenario and noise from its own generator."""
        idx = np.asarray(indices, dtype=np.int64)
        scen = [self.scenario.sample(rng) for rng in rngs]
        params = [s.vehicle_params(self.base_params) for s in scen]
        speeds = np.array([s.speed for s in scen])
        headings = np.array([s.heading for s in scen])
        self.car.reset(speed=speeds, road=[s.friction_map for s in scen], heading=headings, params=params, indices=idx)
        acc = self._acc
        for j, i in enumerate(idx):
            s = scen[j]
            self.scenarios[i] = s
            self._brake_max[i] = params[j].brake_max
            self._steer_hold[i] = np.nan
            acc["radius"][i] = np.inf
            if s.turn_radius is not None:
                state, hold = steady_turn(params[j], self.tire_name, s.speed, s.turn_radius, s.friction_map.base)
                state = state.copy()
                state[L.YAW] = s.heading
                self.car.set_state(state[None, :], indices=[i])
                self._steer_hold[i] = hold
                acc["radius"][i] = s.turn_radius
            acc["ideal"][i] = ideal_distance(s.friction_map, self.car.tire, params[j], s.speed, s.heading)
            self._set_profiles(i, s)
        self._steps[idx] = 0
        self._max_steps[idx] = [max(1, int(round(s.duration / self.control_dt))) for s in scen]
        for k in ("slip_sq", "slip_n", "lock_time", "yaw_err", "lateral", "est_n", "nis", "nees"):
            acc[k][idx] = 0.0
        acc["onset"][idx] = np.nan
        acc["stop"][idx] = np.nan
        acc["speed0"][idx] = speeds
        acc["heading0"][idx] = headings
        self._est_sq[idx] = 0.0
        self._action[idx] = 0.0
        self._command[idx] = 0.0
        self.sensors.reset(rngs, idx, np.array([s.noise_scale for s in scen]) * self.noise_scale)
        truth = self.car.truth
        self.truth = truth
        self.meas[idx] = self.sensors.measure(truth, idx)
        wheel = self.meas[idx, OMEGA : OMEGA + 4]
        self.estimator.reset(idx, vx0=wheel.mean(axis=1) * self.base_params.wheel_radius, omega0=wheel)
        self.est = self.estimator.current
        self._demand[idx], _ = self._driver(np.zeros(len(idx)), idx)
        self._prev_dist[idx] = truth["distance"][idx]
        self._prev_vx[idx] = truth["vx"][idx]
        self._observe(truth, idx, first=True)

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every environment one control step; `active` marks those whose results count
        (the others are about to be reset and consume no randomness).

        Returns rewards (N,), terminated (N,), truncated (N,) and per-env episode metrics
        (dict of (N,) arrays, NaN where no episode ended)."""
        n = self.num_envs
        idx_all = np.arange(n)
        t0 = self.car.truth["t"]
        if self.action_mode == "torque":
            command = 0.5 * (np.clip(action, -1.0, 1.0) + 1.0) * self._brake_max
            normalised = np.clip(action, -1.0, 1.0)
        else:
            command = np.clip(self._command + VALVE_RATES[action] * self.control_dt, 0.0, self._brake_max)
            normalised = command / self._brake_max
        self._command = np.where(self._passthrough[:, None], self._demand, np.minimum(command, self._demand))
        _, steer = self._driver(t0, idx_all)
        self.car.step(self._command, steer, self.substeps)
        truth = self.car.truth
        idx = np.flatnonzero(active)
        self.meas[idx] = self.sensors.measure(truth, idx)
        m = self.meas
        self.est = self.estimator.step(m[:, BRAKE : BRAKE + 4], m[:, [AX, AY, YAW_RATE, *range(OMEGA, OMEGA + 4)]], m[:, STEER])
        self._demand, steer_now = self._driver(truth["t"], idx_all)
        self._observe(truth, idx_all, first=False)

        # reward from truth
        w = self.weights
        acc = self._acc
        dist = truth["distance"]
        braking = (self._demand > 0).any(axis=1) | ~np.isnan(acc["onset"])
        acc["onset"] = np.where(np.isnan(acc["onset"]) & braking, self._prev_dist, acc["onset"])
        moved = np.where(braking, dist - self._prev_dist, 0.0)
        fast = truth["vx"] > LOCK_SPEED
        locked = ((truth["slip"] > LOCK_SLIP) & fast[:, None]).sum(axis=1)
        yaw_err = np.abs(truth["r"] - self._intended_yaw_rate(truth["vx"], steer_now))
        jerk = ((normalised - self._action) ** 2).sum(axis=1)
        reward = (-w.distance * moved / acc["ideal"] - w.lock * locked * self.control_dt
                  - w.yaw * yaw_err * self.control_dt - w.jerk * jerk)
        self._action = normalised

        # episode bookkeeping
        self._steps += 1
        vx = truth["vx"]
        stopped = vx < STOP_SPEED
        cross = stopped & np.isnan(acc["stop"])
        frac = np.clip((self._prev_vx - STOP_SPEED) / np.maximum(self._prev_vx - vx, 1e-12), 0.0, 1.0)
        acc["stop"] = np.where(cross, self._prev_dist + frac * (dist - self._prev_dist) - np.nan_to_num(acc["onset"]), acc["stop"])
        self._accumulate(truth, fast, locked, yaw_err)
        self._prev_dist, self._prev_vx = dist.copy(), vx.copy()
        terminated = stopped
        truncated = ~terminated & (self._steps >= self._max_steps)
        self.truth = truth
        return reward, terminated, truncated, self._metrics(terminated | truncated)

    def _intended_yaw_rate(self, vx: np.ndarray, steer: np.ndarray) -> np.ndarray:
        """The driver's intent: the linear bicycle model's steady yaw rate for the steering, rad/s."""
        p = self.base_params
        return vx * steer / (p.wheelbase + self._understeer * vx**2 / GRAVITY)

    # ------------------------------------------------------------------ observation
    def _observe(self, truth: dict, idx: np.ndarray, first: bool) -> None:
        p = self.base_params
        m, est = self.meas[idx], {k: v[idx] for k, v in self.est.items() if k != "std"}
        if self.obs_mode == "true":
            wheel = truth["omega"][idx] * p.wheel_radius
            values = {"slip": truth["slip"][idx], "Fx": truth["Fx"][idx], "torque": truth["brake_torque"][idx],
                      "vx": truth["vx"][idx], "vy": truth["vy"][idx], "r": truth["r"][idx],
                      "ax": truth["ax"][idx], "ay": truth["ay"][idx], "steer": truth["steer"][idx].mean(axis=1)}
        else:
            measured = m[:, OMEGA : OMEGA + 4] * p.wheel_radius
            values = {"torque": m[:, BRAKE : BRAKE + 4], "ax": m[:, AX], "ay": m[:, AY], "steer": m[:, STEER]}
            if self.obs_mode == "estimated":
                wheel = est["omega"] * p.wheel_radius
                values.update(slip=est["slip"], Fx=est["Fx"], vx=est["vx"], vy=est["vy"], r=est["r"])
            else:  # raw sensors: reference speed = fastest wheel, force from the wheel's torque balance
                wheel = measured
                v_ref = measured.max(axis=1)
                accel = (measured - self._prev_wheel[idx]) / self.control_dt if not first else np.zeros_like(measured)
                values.update(slip=braking_slip(v_ref[:, None], measured / p.wheel_radius, p.wheel_radius),
                              Fx=(values["torque"] + p.wheel_inertia * accel / p.wheel_radius) / p.wheel_radius,
                              vx=v_ref, vy=np.zeros(len(idx)), r=m[:, YAW_RATE])
        values["wheel_speed"] = wheel
        values["wheel_accel"] = np.zeros_like(wheel) if first else (wheel - self._prev_wheel[idx]) / self.control_dt
        values["demand"] = self._demand[idx]
        self._prev_wheel[idx] = wheel
        out = np.empty((len(idx), O.OBS_SIZE), dtype=np.float32)
        self.obs[idx] = O.encode(values, out)

    # ------------------------------------------------------------------ metrics
    def _accumulate(self, truth: dict, fast: np.ndarray, locked: np.ndarray, yaw_err: np.ndarray) -> None:
        acc = self._acc
        dt = self.control_dt
        counting = fast & ~np.isnan(acc["onset"])
        target = self._peak_slip(truth)
        acc["slip_sq"] += np.where(counting, ((truth["slip"] - target) ** 2).sum(axis=1), 0.0)
        acc["slip_n"] += np.where(counting, 4, 0)
        acc["lock_time"] += np.where(locked > 0, dt, 0.0)
        acc["yaw_err"] = np.maximum(acc["yaw_err"], yaw_err)
        acc["lateral"] = np.maximum(acc["lateral"], self._lateral_offset(truth))
        est = self.est
        err = np.stack([est["vx"] - truth["vx"], est["vy"] - truth["vy"], est["r"] - truth["r"],
                        np.sqrt(((est["slip"] - truth["slip"]) ** 2).mean(axis=1)),
                        np.sqrt(((est["Fx"] - truth["Fx"]) ** 2).mean(axis=1)),
                        est["Fyf"] - truth["Fy"][:, :2].sum(axis=1), est["Fyr"] - truth["Fy"][:, 2:].sum(axis=1)], axis=1)
        self._est_sq += err**2
        acc["est_n"] += 1
        if not self.estimator.has_covariance:
            return
        acc["nis"] += est["nis"]
        std = est["std"]
        acc["nees"] += ((est["vx"] - truth["vx"]) / std["vx"]) ** 2 + ((est["vy"] - truth["vy"]) / std["vy"]) ** 2 \
            + ((est["r"] - truth["r"]) / std["r"]) ** 2 + (((est["Fx"] - truth["Fx"]) / std["Fx"]) ** 2).sum(axis=1)

    def _peak_slip(self, truth: dict) -> np.ndarray:
        """Each wheel's peak-friction braking slip (> 0) on its current surface, tire at mean static load."""
        keys = truth["mu"] * 16.0 + truth["surface"]  # surface index < 16: one key per (mu, shape) pair
        unique, inverse = np.unique(keys, return_inverse=True)
        for key in unique:
            if key not in self._slip_cache:
                surf = int(round(key % 16.0))
                mu = (key - surf) / 16.0
                self._slip_cache[key] = -float(self.car.tire.peak(self._mean_load, mu, surf)[0])
        return np.array([self._slip_cache[k] for k in unique])[inverse].reshape(keys.shape)

    def _lateral_offset(self, truth: dict) -> np.ndarray:
        """Distance from the reference path: the initial heading line, or the initial circle."""
        acc = self._acc
        psi0, radius = acc["heading0"], acc["radius"]
        x, y = truth["x"], truth["y"]
        straight = -np.sin(psi0) * x + np.cos(psi0) * y
        rad = np.where(np.isinf(radius), 1.0, radius)
        cx, cy = -rad * np.sin(psi0), rad * np.cos(psi0)
        circle = np.hypot(x - cx, y - cy) - np.abs(rad)
        return np.abs(np.where(np.isinf(radius), straight, circle))

    def _metrics(self, done: np.ndarray) -> dict[str, np.ndarray]:
        acc = self._acc
        n_est = np.maximum(acc["est_n"], 1)
        rms = np.sqrt(self._est_sq / n_est[:, None])
        stopped = ~np.isnan(acc["stop"])
        travelled = self._prev_dist - np.nan_to_num(acc["onset"])
        stop = np.where(stopped, acc["stop"], travelled)
        out = {
            "stopped": stopped.astype(float),
            "stopping_distance": stop,
            "ideal_distance": acc["ideal"],
            "efficiency": np.where(stopped, acc["ideal"] / np.maximum(stop, 1e-9), 0.0),
            "slip_rmse": np.sqrt(acc["slip_sq"] / np.maximum(acc["slip_n"], 1)),
            "lock_time": acc["lock_time"],
            "max_yaw_rate_error": acc["yaw_err"],
            "lateral_deviation": acc["lateral"],
            "heading_change": np.abs(np.angle(np.exp(1j * (self.truth["psi"] - acc["heading0"])))),
            **{f"{k}_rmse" if k != "slip" else "slip_est_rmse": rms[:, j] for j, k in enumerate(_EST_ERRORS)},
            "duration": self._steps * self.control_dt,
        }
        if self.estimator.has_covariance:
            out.update(nis_mean=acc["nis"] / n_est, nees_mean=acc["nees"] / n_est)
        return {k: np.where(done, v, 0.0) for k, v in out.items()}
