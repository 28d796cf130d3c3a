"""Noisy production-car sensors (SPEC §4), batched over N vehicles.

Channels, in the order of :data:`CHANNELS`: longitudinal and lateral acceleration (m/s², in
the road plane, as a levelled IMU reports them), yaw rate (rad/s), four wheel speeds (rad/s),
road-wheel steering angle (rad) and four brake torques (N m, from brake pressure).
Every vehicle has its own random stream (xoshiro256**, seeded from the episode's generator at
reset), so a batch of N equals N single vehicles with the same seeds.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, fields

import numpy as np
from numba import njit, prange

from abs_env.checks import is_integer, is_real
from abs_env.parallel import run_batch

CHANNELS = ("ax", "ay", "r", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer",
            "brake_fl", "brake_fr", "brake_rl", "brake_rr")
NC = len(CHANNELS)
MAX_SPIKE_SIZE = 100.0
"""Largest SensorFaults.spike_size (noise standard deviations): beyond it a spike is no sensor's outlier."""
AX, AY, YAW_RATE, OMEGA, STEER, BRAKE = 0, 1, 2, 3, 7, 8


@dataclass(frozen=True)
class SensorConfig:
    """Noise model of each sensor; every standard deviation is multiplied by the noise scale."""

    wheel_speed_sigma: float = 0.1  # rad/s, additive Gaussian
    wheel_speed_quantum: float = 0.01  # rad/s, quantisation step of the wheel-speed signal
    accel_sigma: float = 0.05  # m/s², additive Gaussian on ax and ay
    accel_bias_sigma: float = 0.02  # m/s², constant bias per episode
    yaw_rate_sigma: float = 0.005  # rad/s
    yaw_rate_bias_sigma: float = 0.002  # rad/s, constant bias per episode
    steer_quantum: float = 0.001  # rad, quantisation of the steering angle
    brake_relative_sigma: float = 0.01  # proportional noise of the brake torque (1 %)
    brake_sigma: float = 5.0  # N m, additive noise of the brake torque

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (is_real(v) and np.isfinite(v) and v >= 0):
                raise ValueError(f"SensorConfig.{f.name} must be a finite number >= 0, got {v!r}")

    def noise_sigma(self) -> np.ndarray:
        """White-noise standard deviation per channel (steering is only quantised; brakes see brake_sigma)."""
        s = np.zeros(NC)
        s[AX] = s[AY] = self.accel_sigma
        s[YAW_RATE] = self.yaw_rate_sigma
        s[OMEGA : OMEGA + 4] = self.wheel_speed_sigma
        s[BRAKE : BRAKE + 4] = self.brake_sigma
        return s

    def bias_sigma(self) -> np.ndarray:
        s = np.zeros(NC)
        s[AX] = s[AY] = self.accel_bias_sigma
        s[YAW_RATE] = self.yaw_rate_bias_sigma
        return s


@dataclass(frozen=True)
class SensorFaults:
    """Optional faults, applied per channel and sample.

    dropout: probability that a sample is lost (the last value is held);
    spike: probability of an outlier of ``spike_size`` noise standard deviations (a finite
    number in [0, MAX_SPIKE_SIZE] = [0, 100]);
    stuck: channel names (of :data:`CHANNELS`) frozen at their value from ``stuck_time`` (s, finite,
    >= 0) on: a list or tuple of names (stored as a tuple); a bare string is one channel name;
    latency: 0 or 1 control steps of transport delay on every channel (an integer, not a bool).
    Every number may be a numpy scalar; a bool, string or NaN is a ValueError naming the field.
    """

    dropout: float = 0.0
    spike: float = 0.0
    spike_size: float = 20.0
    stuck: tuple[str, ...] = ()
    stuck_time: float = 0.0
    latency: int = 0

    def __post_init__(self) -> None:
        for name in ("dropout", "spike"):
            v = getattr(self, name)
            if not (is_real(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"SensorFaults.{name} must be a probability in [0, 1], got {v!r}")
        if not (is_real(self.spike_size) and 0.0 <= self.spike_size <= MAX_SPIKE_SIZE):
            raise ValueError(f"SensorFaults.spike_size must be a finite number of noise standard deviations in "
                             f"[0, {MAX_SPIKE_SIZE:g}], got {self.spike_size!r}")
        stuck = (self.stuck,) if isinstance(self.stuck, str) else self.stuck
        if not isinstance(stuck, (tuple, list)) or not all(isinstance(c, str) for c in stuck):
            raise ValueError(f"SensorFaults.stuck must be a list or tuple of channel names ({', '.join(CHANNELS)}), "
                             f"got {self.stuck!r}")
        unknown = [c for c in stuck if c not in CHANNELS]
        if unknown:
            raise ValueError(f"SensorFaults.stuck: unknown channels {unknown}; valid: {', '.join(CHANNELS)}")
        object.__setattr__(self, "stuck", tuple(stuck))
        if not (is_integer(self.latency) and self.latency in (0, 1)):
            raise ValueError(f"SensorFaults.latency must be the integer 0 or 1 (control steps), got {self.latency!r}")
        if not (is_real(self.stuck_time) and np.isfinite(self.stuck_time) and self.stuck_time >= 0):
            raise ValueError(f"SensorFaults.stuck_time must be a finite number >= 0 s, got {self.stuck_time!r}")
        for name in ("dropout", "spike", "spike_size", "stuck_time"):  # numba sees floats, whatever the caller's type
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "latency", int(self.latency))

    @classmethod
    def from_dict(cls, value: "SensorFaults | dict | None") -> "SensorFaults":
        if value is None:
            return cls()
        if isinstance(value, SensorFaults):
            return value
        if not isinstance(value, dict):
            raise ValueError(f"sensor_faults must be a dict or SensorFaults, got {type(value).__name__}")
        valid = {f.name for f in fields(cls)}
        unknown = sorted(set(value) - valid)
        if unknown:
            raise ValueError(f"sensor_faults: unknown keys {unknown}; valid: {', '.join(sorted(valid))}")
        return cls(**value)


class Sensors:
    """Measurements of N vehicles from their truth, with per-episode biases and optional faults."""

    def __init__(self, num_vehicles: int, config: SensorConfig | None = None, faults: SensorFaults | None = None):
        self.config = config or SensorConfig()
        self.faults = faults or SensorFaults()
        n = num_vehicles
        self.num_vehicles = n
        self._sigma = self.config.noise_sigma()
        self._bias_sigma = self.config.bias_sigma()
        self._stuck = np.array([c in self.faults.stuck for c in CHANNELS])
        self._rng_state = np.zeros((n, 4), dtype=np.uint64)  # xoshiro256** state per vehicle
        self._scale = np.ones(n)
        self._bias = np.zeros((n, NC))
        self._last = np.zeros((n, NC))
        self._delayed = np.zeros((n, NC))
        self._fresh = np.ones(n, dtype=bool)
        self._random_faults = self.faults.dropout > 0 or self.faults.spike > 0

    def reset(self, rngs: list[np.random.Generator], indices: np.ndarray, noise_scale: np.ndarray) -> None:
        """Start new episodes for `indices`: biases drawn from, and the sample noise seeded by, their generators."""
        for j, i in enumerate(indices):
            self._rng_state[i] = rngs[j].integers(1, 2**63, size=4, dtype=np.uint64)
            self._scale[i] = noise_scale[j]
            self._bias[i] = self._bias_sigma * noise_scale[j] * rngs[j].standard_normal(NC)
        self._fresh[indices] = True

    def measure(self, truth: dict[str, np.ndarray], indices: np.ndarray | None = None) -> np.ndarray:
        """(len(indices), NC) measurements of the current truth of vehicles `indices` (default all).

        Only the measured vehicles advance their random streams.
        """
        idx = np.arange(self.num_vehicles) if indices is None else np.asarray(indices, dtype=np.int64)
        c, f = self.config, self.faults
        out = np.empty((len(idx), NC))
        args = (idx, self._rng_state, self._random_faults, truth["t"], truth["ax"], truth["ay"], truth["r"],
                truth["omega"], truth["steer"], truth["brake_torque"], self._bias, self._sigma, self._scale,
                self._fresh, self._last, self._delayed, self._stuck, c.brake_relative_sigma, c.wheel_speed_quantum,
                c.steer_quantum, f.spike, f.spike_size, f.dropout, f.stuck_time, f.latency, out)
        run_batch(_measure_range, _measure_chunks, len(idx), *args)
        return out


@njit(cache=True, inline="always")
def _next(state) -> np.uint64:
    """xoshiro256** (Blackman & Vigna): the next 64-bit output of the 4-word state, updated in place."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    x = s1 * np.uint64(5)
    result = ((x << np.uint64(7)) | (x >> np.uint64(57))) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << np.uint64(45)) | (s3 >> np.uint64(19))
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return result


@njit(cache=True, inline="always")
def _uniform(state) -> float:
    """Uniform on [0, 1) with 53 random bits."""
    return float(_next(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _normal_pair(state) -> tuple[float, float]:
    """Two independent standard normals (Box–Muller)."""
    u1 = 1.0 - _uniform(state)  # (0, 1]
    u2 = _uniform(state)
    radius = math.sqrt(-2.0 * math.log(u1))
    return radius * math.cos(2.0 * math.pi * u2), radius * math.sin(2.0 * math.pi * u2)


@njit(cache=True)
def _measure_range(lo, hi, idx, rng_state, random_faults, t, ax, ay, yaw_rate, omega, steer, brake, bias, sigma, scale,
                   fresh, last, delayed, stuck, brake_rel, wheel_q, steer_q, spike_p, spike_size, dropout_p, stuck_time,
                   latency, out):
    """Noise, bias, quantisation and faults for vehicles idx[lo:hi] (each with its own random stream)."""
    true = np.empty(NC)
    d = np.zeros(3 * NC + 4)  # NC + 4 normals, then 2 NC uniforms (spikes, dropouts)
    for j in range(lo, hi):
        n = idx[j]
        state = rng_state[n]
        for k in range(0, NC + 4, 2):
            d[k], d[k + 1] = _normal_pair(state)
        if random_faults:
            for k in range(NC + 4, 3 * NC + 4):
                d[k] = _uniform(state)
        true[AX], true[AY], true[YAW_RATE] = ax[n], ay[n], yaw_rate[n]
        for i in range(4):
            true[OMEGA + i] = omega[n, i]
            true[BRAKE + i] = brake[n, i]
        true[STEER] = 0.5 * (steer[n, 0] + steer[n, 1])
        held = not fresh[n]
        for k in range(NC):
            y = true[k] + bias[n, k] + d[k] * sigma[k] * scale[n]
            if BRAKE <= k < BRAKE + 4:
                y += true[k] * brake_rel * scale[n] * d[NC + k - BRAKE]
            if OMEGA <= k < OMEGA + 4 and wheel_q > 0:
                y = np.round(y / wheel_q) * wheel_q
            if k == STEER and steer_q > 0:
                y = np.round(true[k] / steer_q) * steer_q
            if spike_p > 0 and d[NC + 4 + k] < spike_p:
                y += np.sign(d[k]) * spike_size * sigma[k] * scale[n]
            if held and dropout_p > 0 and d[2 * NC + 4 + k] < dropout_p:
                y = last[n, k]
            if held and stuck[k] and t[n] >= stuck_time:
                y = last[n, k]
            last[n, k] = y
            if latency:
                out[j, k] = delayed[n, k] if held else y
                delayed[n, k] = y
            else:
                out[j, k] = y
        fresh[n] = False


@njit(cache=True, parallel=True)
def _measure_chunks(chunks, idx, rng_state, random_faults, t, ax, ay, yaw_rate, omega, steer, brake, bias, sigma, scale,
                    fresh, last, delayed, stuck, brake_rel, wheel_q, steer_q, spike_p, spike_size, dropout_p,
                    stuck_time, latency, out):
    m = idx.shape[0]
    for c in prange(chunks):
        _measure_range(c * m // chunks, (c + 1) * m // chunks, idx, rng_state, random_faults, t, ax, ay, yaw_rate,
                       omega, steer, brake, bias, sigma, scale, fresh, last, delayed, stuck, brake_rel, wheel_q,
                       steer_q, spike_p, spike_size, dropout_p, stuck_time, latency, out)
