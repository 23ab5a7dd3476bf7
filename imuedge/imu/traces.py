"""Hand-made IMU traces with known motion, for analytic tests, examples and demos."""

from __future__ import annotations

from collections.abc import Sequence

import torch


def constant_motion_trace(
    duration: float,
    gyro: Sequence[float] = (0.0, 0.0, 0.0),
    accel: Sequence[float] = (0.0, 0.0, 0.0),
    rate_hz: float = 200.0,
    margin: float = 0.01,
    batch_size: int = 1,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> dict[str, torch.Tensor]:
    """A trace with constant angular rate and acceleration whose exposure starts at t = 0.

    The samples run from ``-margin`` to ``duration + margin`` at ``rate_hz`` so the exposure
    ``[0, duration]`` lies strictly inside the trace.

    Returns:
        ``{"timestamps": (B, T) float64, "gyro": (B, T, 3), "accel": (B, T, 3), "exposure": (B, 2)
        float64}``: keyword arguments for :func:`imuedge.imu_to_homographies`.
    """
    if duration <= 0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    count = int(torch.ceil(torch.tensor((duration + 2 * margin) * rate_hz)).item()) + 1
    times = -margin + torch.arange(count, dtype=torch.float64, device=device) / rate_hz
    times = times.expand(batch_size, count).clone()
    gyro_t = torch.tensor(gyro, dtype=dtype, device=device).expand(batch_size, count, 3).clone()
    accel_t = torch.tensor(accel, dtype=dtype, device=device).expand(batch_size, count, 3).clone()
    exposure = torch.tensor([0.0, duration], dtype=torch.float64, device=device).expand(batch_size, 2).clone()
    return {"timestamps": times, "gyro": gyro_t, "accel": accel_t, "exposure": exposure}
