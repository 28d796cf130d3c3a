"""Sensor models: noise levels, per-episode biases, quantisation, noise scale and faults."""

import numpy as np
import pytest

from abs_env.sensors import AX, BRAKE, CHANNELS, OMEGA, STEER, YAW_RATE, NC, SensorConfig, SensorFaults, Sensors


def _truth(n, t=0.0):
    return {"t": np.full(n, t), "ax": np.full(n, -5.0), "ay": np.full(n, 1.0), "r": np.full(n, 0.1),
            "omega": np.full((n, 4), 60.0), "steer": np.full((n, 2), 0.0123), "brake_torque": np.full((n, 4), 1000.0)}


def _sensors(n, scale=1.0, faults=None, seed=0):
    s = Sensors(n, SensorConfig(), faults)
    s.reset([np.random.default_rng(seed + i) for i in range(n)], np.arange(n), np.full(n, scale))
    return s


def test_noise_bias_and_quantisation_statistics():
    n = 20000
    c = SensorConfig()
    y = _sensors(n).measure(_truth(n))
    # wheel speeds: Gaussian 0.1 rad/s plus a 0.01 rad/s quantiser (uniform error, variance q²/12)
    err = y[:, OMEGA : OMEGA + 4] - 60.0
    assert err.std() == pytest.approx(np.hypot(c.wheel_speed_sigma, c.wheel_speed_quantum / np.sqrt(12)), rel=0.03)
    assert np.allclose(np.round(y[:, OMEGA] / 0.01) * 0.01, y[:, OMEGA])
    # accelerations: white noise and a per-episode bias add in variance
    assert (y[:, AX] + 5.0).std() == pytest.approx(np.hypot(c.accel_sigma, c.accel_bias_sigma), rel=0.03)
    assert (y[:, YAW_RATE] - 0.1).std() == pytest.approx(np.hypot(c.yaw_rate_sigma, c.yaw_rate_bias_sigma), rel=0.03)
    assert np.all(y[:, STEER] == pytest.approx(0.012))  # quantised to 1 mrad
    # brake torque: 1 % proportional and 5 N m additive
    assert (y[:, BRAKE] - 1000.0).std() == pytest.approx(np.hypot(10.0, c.brake_sigma), rel=0.03)


def test_bias_is_constant_within_an_episode_and_noise_scale_scales():
    s = _sensors(2000)
    a, b = s.measure(_truth(2000)), s.measure(_truth(2000))
    bias = 0.5 * (a[:, AX] + b[:, AX]) + 5.0
    corr = np.corrcoef(a[:, AX] + 5.0, b[:, AX] + 5.0)[0, 1]
    c = SensorConfig()
    assert corr == pytest.approx(c.accel_bias_sigma**2 / (c.accel_bias_sigma**2 + c.accel_sigma**2), abs=0.05)
    assert bias.std() > 0
    quiet = _sensors(2000, scale=0.0).measure(_truth(2000))
    assert np.allclose(quiet[:, AX], -5.0) and np.allclose(quiet[:, OMEGA : OMEGA + 4], 60.0)


def test_faults():
    n = 4000
    drop = _sensors(n, faults=SensorFaults(dropout=0.5))
    first = drop.measure(_truth(n))
    second = drop.measure({**_truth(n), "omega": np.full((n, 4), 30.0)})
    held = np.isclose(second[:, OMEGA], first[:, OMEGA])
    assert held.mean() == pytest.approx(0.5, abs=0.03)
    stuck = _sensors(3, faults=SensorFaults(stuck=("ax",), stuck_time=0.0))
    a = stuck.measure(_truth(3))
    b = stuck.measure({**_truth(3), "ax": np.full(3, 3.0)})
    assert np.array_equal(a[:, AX], b[:, AX]) and not np.array_equal(a[:, OMEGA], b[:, OMEGA])
    late = _sensors(3, faults=SensorFaults(latency=1))
    a = late.measure(_truth(3))
    b = late.measure({**_truth(3), "omega": np.full((3, 4), 30.0)})
    assert np.allclose(b[:, OMEGA], 60.0, atol=1)  # one step old
    spikes = _sensors(n, faults=SensorFaults(spike=0.1, spike_size=20.0)).measure(_truth(n))
    big = np.abs(spikes[:, OMEGA] - 60.0) > 1.5
    assert big.mean() == pytest.approx(0.1, abs=0.02)


def test_fault_and_config_validation():
    for bad, match in (({"dropout": 2.0}, "dropout"), ({"stuck": ["gps"]}, "valid"), ({"latency": 3}, "latency"),
                       ({"colour": 1}, "unknown")):
        with pytest.raises(ValueError, match=match):
            SensorFaults.from_dict(bad)
    with pytest.raises(ValueError, match="accel_sigma"):
        SensorConfig(accel_sigma=-1.0)
    assert len(CHANNELS) == NC


def test_a_threaded_batch_equals_vehicles_measured_one_by_one():
    n = 200  # large enough to be split over threads
    faults = SensorFaults(dropout=0.1, spike=0.05, latency=1)
    batch = _sensors(n, faults=faults, seed=7)
    singles = [Sensors(1, SensorConfig(), faults) for _ in range(n)]
    for i, s in enumerate(singles):
        s.reset([np.random.default_rng(7 + i)], np.arange(1), np.ones(1))
    for step in range(3):
        truth = _truth(n, t=0.01 * step)
        expected = np.vstack([s.measure({k: v[i : i + 1] for k, v in truth.items()}) for i, s in enumerate(singles)])
        assert np.array_equal(batch.measure(truth), expected)
    subset = np.array([3, 150, 199])
    expected = np.vstack([singles[i].measure({k: v[i : i + 1] for k, v in _truth(n).items()}) for i in subset])
    assert np.array_equal(batch.measure(_truth(n), subset), expected)
