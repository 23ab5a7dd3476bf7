"""A gyroscope log on one clock (:class:`IMULog`), whatever file it came from, and its gain (:func:`scale_rates`)."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class IMULog:
    """A gyroscope log (and optional accelerometer) on one clock.

    Attributes:
        time: ``(T,)`` float64 seconds, strictly increasing.
        gyro: ``(T, 3)`` rad/s.
        accel: ``(T, 3)`` m/s² at the same times, or ``None``; gravity included when the sensor
            includes it (phones do).
        source: the file it was read from (for messages).
    """

    time: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray | None = None
    source: str = "<memory>"

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=np.float64)
        gyro = np.asarray(self.gyro, dtype=np.float64)
        if time.ndim != 1 or time.size < 2:
            raise ValueError(f"{self.source}: an IMU log needs at least 2 gyroscope samples, got {time.size}")
        if gyro.shape != (time.size, 3):
            raise ValueError(f"{self.source}: gyro must have shape ({time.size}, 3), got {gyro.shape}")
        if not (np.isfinite(time).all() and np.isfinite(gyro).all()):
            raise ValueError(f"{self.source}: the gyroscope samples contain NaN or Inf")
        steps = np.diff(time)
        if not (steps > 0).all():
            first = int(np.flatnonzero(steps <= 0)[0])
            raise ValueError(
                f"{self.source}: gyroscope times must be strictly increasing; sample {first + 1} "
                f"({float(time[first + 1]):.6f} s) is not after sample {first} ({float(time[first]):.6f} s)"
            )
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "gyro", gyro)
        if self.accel is not None:
            accel = np.asarray(self.accel, dtype=np.float64)
            if accel.shape != (time.size, 3):
                raise ValueError(f"{self.source}: accel must have shape ({time.size}, 3), got {accel.shape}")
            if not np.isfinite(accel).all():
                raise ValueError(f"{self.source}: the accelerometer samples contain NaN or Inf")
            object.__setattr__(self, "accel", accel)

    @functools.cached_property
    def period(self) -> float:
        """Median gyroscope sample period, seconds (computed once)."""
        return float(np.median(np.diff(self.time)))

    @property
    def rate_hz(self) -> float:
        """Median gyroscope sample rate."""
        return 1.0 / self.period


def scale_rates(log: IMULog, scale: float) -> IMULog:
    """The log with its angular rates multiplied by ``scale`` (a gyroscope gain, or a focal error)."""
    return IMULog(log.time, log.gyro * scale, log.accel, log.source)
