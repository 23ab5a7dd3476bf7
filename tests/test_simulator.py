"""IMU simulator and sensor-error model: statistics match the configuration at every error level."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from imuedge.imu import IMUConfig, load_preset, preset_names, simulate_trace, trace_length

DRAWS = 3000


def _draws(config: IMUConfig, level: float, count: int = DRAWS, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [simulate_trace(config, rng, level) for _ in range(count)]


@pytest.mark.parametrize("level", [1.0, 2.0, 3.0])
def test_error_model_statistics_scale_with_the_error_level(level):
    config = load_preset("paper")
    draws = _draws(config, level)
    delay = np.array([float(d["delay"]) for d in draws])
    tol = 3 * config.delay_std * level / math.sqrt(DRAWS)
    assert abs(delay.mean() - config.delay_mean * level) < tol
    assert delay.std() == pytest.approx(config.delay_std * level, rel=0.05)
    exposure = np.array([d["exposure"][1] for d in draws])
    low, high = config.exposure
    assert exposure.min() >= low * level and exposure.max() <= high * level
    assert exposure.mean() == pytest.approx((low + high) / 2 * level, rel=0.03)
    sensors = (("gyro_measured", "gyro", config.gyro_std), ("accel_measured", "accel", config.accel_std))
    for measured, exact, std in sensors:
        noise = np.concatenate([d[measured] - d[exact] for d in draws])
        ratio = noise.std(axis=0) / np.asarray(std)
        np.testing.assert_allclose(ratio, config.noise_ratio * level, rtol=0.03)
    for d in draws[:50]:  # measured window shifted by the delay, inside the trace
        np.testing.assert_allclose(d["exposure_measured"] - d["exposure"], float(d["delay"]))
        assert d["timestamps"][0] <= d["exposure_measured"][0] and d["exposure_measured"][1] <= d["timestamps"][-1]
        assert len(d["timestamps"]) == trace_length(config, level)


def test_white_process_draws_every_sample_with_the_configured_std():
    config = load_preset("paper")
    gyro = np.concatenate([d["gyro"] for d in _draws(config, 1.0, 500)])
    np.testing.assert_allclose(gyro.std(axis=0), config.gyro_std, rtol=0.03)
    lag1 = np.corrcoef(gyro[:-1, 2], gyro[1:, 2])[0, 1]
    assert abs(lag1) < 0.05


def test_smooth_process_is_stationary_with_its_correlation_time():
    config = load_preset("handshake")
    draws = _draws(config, 1.0, 1500)
    gyro = np.stack([d["gyro"] for d in draws])  # (N, T, 3)
    np.testing.assert_allclose(gyro.std(axis=(0, 1)), config.gyro_std, rtol=0.06)
    lag = gyro[:, 1:, 0].ravel(), gyro[:, :-1, 0].ravel()
    expected = math.exp(-1 / (config.rate_hz * config.correlation_time))
    assert np.corrcoef(*lag)[0, 1] == pytest.approx(expected, abs=0.01)


def test_hold_process_keeps_one_rate():
    config = dataclasses.replace(load_preset("handshake"), process="hold")
    trace = simulate_trace(config, np.random.default_rng(3))
    assert np.ptp(trace["gyro"], axis=0).max() == 0 and np.abs(trace["gyro"]).max() > 0


def test_zero_error_settings_give_identical_traces():
    config = dataclasses.replace(load_preset("handshake"), delay_mean=0.0, delay_std=0.0, noise_ratio=0.0)
    trace = simulate_trace(config, np.random.default_rng(1), 2.0)
    np.testing.assert_array_equal(trace["gyro_measured"], trace["gyro"])
    np.testing.assert_array_equal(trace["exposure_measured"], trace["exposure"])


def test_same_generator_state_gives_the_same_trace():
    config = load_preset("handshake")
    a = simulate_trace(config, np.random.default_rng(5))
    b = simulate_trace(config, np.random.default_rng(5))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


def test_presets_and_config_errors():
    assert {"paper", "handshake"} <= set(preset_names())
    paper = load_preset("paper")
    assert paper.gyro_std == (1e-6, 1e-6, 0.1) and paper.principal_offset == 0.25
    with pytest.raises(ValueError, match="imu preset must be one of"):
        load_preset("tripod")
    with pytest.raises(ValueError, match=r"unknown imu setting\(s\) \['gyro_sigma'\]; valid"):
        IMUConfig.from_dict({"gyro_sigma": [1, 1, 1]})
    with pytest.raises(ValueError, match="process must be one of"):
        IMUConfig(process="brownian")
    with pytest.raises(ValueError, match="gyro_std must be 3 non-negative"):
        IMUConfig(gyro_std=(0.1, -0.1, 0.1))
    with pytest.raises(ValueError, match="exposure must be"):
        IMUConfig(exposure=(0.2, 0.1))
    with pytest.raises(ValueError, match="error_level must be > 0"):
        simulate_trace(paper, np.random.default_rng(0), 0.0)
