"""IMU simulator of the paper's synthetic dataset (§3.4) with its sensor-error model.

A draw gives the *exact* trace (it blurs the image) and the *measured* trace (it gives the
estimated kernel): the same samples plus white noise, and an exposure window shifted by the
clock delay between camera and IMU. ``error_level`` k multiplies the delay (mean and std) and
the noise by k and scales the exposure range by k, as in the paper's ×2/×3 robustness test.

A real gyro log runs on before and after the exposure. :func:`extend_measured_log` continues a
draw's measured trace by :func:`delay_search_radius` on both sides (from a random stream of its
own, so the draw itself, the blur and the estimated kernel do not change): the log that a delay
search (:mod:`imuedge.delay`) reads for any candidate delay.

Motion processes per axis, each with the configured standard deviation:

* ``"white"``: every 200 Hz sample drawn independently (the paper and the generator it follows);
* ``"hold"``: one rate held over the whole trace;
* ``"smooth"``: a stationary Ornstein–Uhlenbeck process with correlation time
  ``correlation_time`` (hand shake is smooth on the scale of an exposure).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from imuedge._checks import check_choice

PROCESSES = ("white", "hold", "smooth")


@dataclass(frozen=True)
class IMUConfig:
    """Motion, camera and sensor-error settings of one simulated scenario (a Hydra ``imu`` preset).

    Attributes:
        rate_hz: IMU sampling rate.
        exposure: ``(min, max)`` of the uniform exposure time, seconds (×k at error level k).
        gyro_std: angular-rate std per axis (x pitch, y yaw, z roll), rad/s.
        accel_std: acceleration std per axis, m/s² (gravity removed).
        process: ``"white"``, ``"hold"`` or ``"smooth"`` (module docstring).
        correlation_time: seconds, for ``"smooth"``.
        delay_mean, delay_std: camera–IMU clock delay ``t_d ~ N(mean, std²)``, seconds (×k).
        noise_ratio: white-noise std as a fraction of each axis' configured std (×k).
        focal: focal length in pixels. depth: scene depth in metres.
        principal_offset: std of the rotation-centre (principal point) shift as a fraction of the
            image width and height; the paper's generator uses 1/4.
    """

    rate_hz: float = 200.0
    exposure: tuple[float, float] = (0.02, 0.2)
    gyro_std: tuple[float, float, float] = (1e-6, 1e-6, 0.1)
    accel_std: tuple[float, float, float] = (1e-3, 1e-3, 1e-5)
    process: str = "white"
    correlation_time: float = 0.1
    delay_mean: float = 0.03
    delay_std: float = 0.01
    noise_ratio: float = 0.1
    focal: float = 500.0
    depth: float = 2.0
    principal_offset: float = 0.0

    def __post_init__(self):
        check_choice("process", self.process, PROCESSES)
        for name in ("rate_hz", "focal", "depth", "correlation_time"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        low, high = self.exposure
        if not 0 < low <= high:
            raise ValueError(f"exposure must be (min, max) with 0 < min <= max, got {self.exposure}")
        for name in ("gyro_std", "accel_std"):
            values = getattr(self, name)
            if len(values) != 3 or min(values) < 0:
                raise ValueError(f"{name} must be 3 non-negative values, got {values}")
        for name in ("delay_std", "noise_ratio", "principal_offset"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, values: dict) -> IMUConfig:
        """Build from a plain or OmegaConf mapping; unknown keys raise ``ValueError`` listing valid ones."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise ValueError(f"unknown imu setting(s) {sorted(unknown)}; valid: {sorted(names)}")
        as_tuple = {k: tuple(v) for k, v in values.items() if isinstance(v, Sequence) and not isinstance(v, str)}
        return cls(**{**values, **as_tuple})

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def trace_margin(config: IMUConfig, error_level: float) -> float:
    """Seconds simulated before shutter open and after the longest exposure: covers any delay drawn."""
    return error_level * (abs(config.delay_mean) + 4 * config.delay_std) + 2 / config.rate_hz


def trace_length(config: IMUConfig, error_level: float) -> int:
    """Number of samples in every trace of this scenario (fixed, so traces batch)."""
    span = error_level * config.exposure[1] + 2 * trace_margin(config, error_level)
    return math.ceil(span * config.rate_hz) + 1


def delay_search_radius(config: IMUConfig, error_level: float) -> float:
    """Half-width ``S`` of the delay search ``[-S, S]`` that covers every delay the simulator draws.

    ``S = k (|delay_mean| + 4 delay_std)``, the bound the drawn delay is clipped to (less a sample):
    symmetric about zero, so a search over it does not start from the mean delay.
    """
    return error_level * (abs(config.delay_mean) + 4 * config.delay_std) + 1 / config.rate_hz


def _continue_motion(
    process: str, edge: np.ndarray, std: np.ndarray, count: int, dt: float, tau: float, rng: np.random.Generator
) -> np.ndarray:
    # `count` further samples of a stationary process, going on from the sample `edge` (white noise
    # and a held rate need no history; the Ornstein–Uhlenbeck process is time-reversible, so the
    # same recursion continues it backwards in time as well as forwards).
    if process == "white":
        return rng.standard_normal((count, 3)) * std
    if process == "hold":
        return np.repeat(edge[None], count, axis=0)
    decay = math.exp(-dt / tau)
    values = np.empty((count, 3))
    previous = np.divide(edge, std, out=np.zeros(3), where=std > 0)
    for n in range(count):
        previous = decay * previous + rng.standard_normal(3) * math.sqrt(1 - decay**2)
        values[n] = previous
    return values * std


def extend_measured_log(
    trace: dict[str, np.ndarray], config: IMUConfig, rng: np.random.Generator, error_level: float = 1.0
) -> dict[str, np.ndarray]:
    """The measured IMU log of a draw, continued so that any delay in the search range is covered.

    The draw's measured samples are kept as they are; before and after them the motion process
    goes on (new draws from ``rng``, with the same sensor noise), for
    :func:`delay_search_radius` + two samples on each side. So ``exposure_measured - d`` lies
    inside the log for every ``|d| <= delay_search_radius`` (it is ``exposure + delay - d``).

    Returns:
        ``log_timestamps (L,)``, ``log_gyro``, ``log_accel (L, 3)`` (float64): the measured trace
        with ``extra`` samples before and after it, ``extra = ceil(S · rate) + 2``.
    """
    dt = 1 / config.rate_hz
    extra = math.ceil(delay_search_radius(config, error_level) * config.rate_hz) + 2
    noise = config.noise_ratio * error_level
    times = trace["timestamps"]
    log_times = np.concatenate(
        (times[0] - dt * np.arange(extra, 0, -1), times, times[-1] + dt * np.arange(1, extra + 1))
    )
    out = {"log_timestamps": log_times}
    for name in ("gyro", "accel"):
        std = np.asarray(getattr(config, f"{name}_std"), dtype=np.float64)
        exact = trace[name]
        before = _continue_motion(config.process, exact[0], std, extra, dt, config.correlation_time, rng)[::-1]
        after = _continue_motion(config.process, exact[-1], std, extra, dt, config.correlation_time, rng)
        before = before + rng.standard_normal((extra, 3)) * std * noise
        after = after + rng.standard_normal((extra, 3)) * std * noise
        out[f"log_{name}"] = np.concatenate((before, trace[f"{name}_measured"], after))
    return out


def _motion(process: str, std: np.ndarray, count: int, dt: float, tau: float, rng: np.random.Generator):
    if process == "white":
        return rng.standard_normal((count, 3)) * std
    if process == "hold":
        return np.repeat(rng.standard_normal((1, 3)) * std, count, axis=0)
    decay = math.exp(-dt / tau)
    shocks = rng.standard_normal((count, 3)) * math.sqrt(1 - decay**2)
    values = np.empty((count, 3))
    values[0] = rng.standard_normal(3)
    for n in range(1, count):
        values[n] = decay * values[n - 1] + shocks[n]
    return values * std


def simulate_trace(config: IMUConfig, rng: np.random.Generator, error_level: float = 1.0) -> dict[str, np.ndarray]:
    """Draw one exact and one measured IMU trace over one exposure.

    Args:
        config: the scenario. rng: the generator all draws come from (in a fixed order).
        error_level: k > 0 (1 = the paper's errors). A config with ``delay_mean = delay_std =
            noise_ratio = 0`` gives a measured trace identical to the exact one.

    Returns:
        A dict of float64 arrays: ``timestamps (T,)``, ``gyro``/``accel (T, 3)`` exact,
        ``gyro_measured``/``accel_measured (T, 3)``, ``exposure (2,)`` = [0, e] on the IMU clock,
        ``exposure_measured (2,)`` = exposure + delay, ``delay ()`` seconds, and
        ``principal_shift (2,)`` the rotation-centre offset as a fraction of (W, H).
    """
    if not error_level > 0:
        raise ValueError(f"error_level must be > 0, got {error_level}")
    count = trace_length(config, error_level)
    margin = trace_margin(config, error_level)
    dt = 1 / config.rate_hz
    times = -margin + np.arange(count) * dt
    low, high = config.exposure
    exposure_time = rng.uniform(low * error_level, high * error_level)
    gyro_std = np.asarray(config.gyro_std, dtype=np.float64)
    accel_std = np.asarray(config.accel_std, dtype=np.float64)
    gyro = _motion(config.process, gyro_std, count, dt, config.correlation_time, rng)
    accel = _motion(config.process, accel_std, count, dt, config.correlation_time, rng)
    limit = margin - dt
    delay = float(np.clip(rng.normal(config.delay_mean, config.delay_std) * error_level, -limit, limit))
    noise = config.noise_ratio * error_level
    gyro_measured = gyro + rng.standard_normal((count, 3)) * gyro_std * noise
    accel_measured = accel + rng.standard_normal((count, 3)) * accel_std * noise
    principal_shift = rng.standard_normal(2) * config.principal_offset
    exposure = np.array([0.0, exposure_time])
    return {
        "timestamps": times,
        "gyro": gyro,
        "accel": accel,
        "gyro_measured": gyro_measured,
        "accel_measured": accel_measured,
        "exposure": exposure,
        "exposure_measured": exposure + delay,
        "delay": np.asarray(delay),
        "principal_shift": principal_shift,
    }
