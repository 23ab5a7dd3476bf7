"""Camera–IMU time-offset self-calibration on synthetic rolling-shutter captures (imuedge.time_offset)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from imuedge import pinhole_intrinsics
from imuedge.data.deadleaves import dead_leaves
from imuedge.imu.io import FrameTimes, IMULog
from imuedge.rolling import (
    RotationTrack,
    frame_span,
    reference_time,
    rolling_shutter_blur,
    row_homographies,
    tile_kernels,
)
from imuedge.time_offset import blur_consistency, estimate_time_offset

SIZE, FOCAL, EXPOSURE, READOUT = 256, 400.0, 0.03, 0.02


def _shake() -> IMULog:
    # A hand-shake-like log at 200 Hz: rates that change within an exposure make the offset observable.
    time = np.arange(0.0, 0.5, 0.005)
    rates = np.stack(
        (
            0.8 * np.sin(2 * np.pi * 9 * time + 1),
            0.7 + 0.9 * np.sin(2 * np.pi * 12 * time),
            0.3 * np.cos(2 * np.pi * 7 * time),
        ),
        axis=1,
    )
    return IMULog(time, rates)


def _intrinsics() -> torch.Tensor:
    return pinhole_intrinsics(FOCAL, (SIZE, SIZE), dtype=torch.float64)[0]


def _capture(true_offset: float, frames_count: int = 3, noise: float = 0.005):
    # Dead-leaves frames blurred exactly (per row) with the poses of `true_offset`, plus noise.
    log = _shake()
    frames = FrameTimes(0.1 + true_offset + np.arange(frames_count) * 0.1, EXPOSURE, READOUT)
    rng = np.random.default_rng(0)
    images = []
    for index in range(frames_count):
        sharp = torch.from_numpy(dead_leaves(SIZE, rng)[0]).double()[None, None]
        track = RotationTrack(log, frame_span(frames, index, SIZE, true_offset))
        rows = frames.start[index] - true_offset + torch.arange(SIZE, dtype=torch.float64) * READOUT / SIZE
        homographies = row_homographies(
            track, _intrinsics(), rows, EXPOSURE, reference_time(frames, index, SIZE, true_offset), num_poses=48
        )
        generator = torch.Generator().manual_seed(index)
        noisy = rolling_shutter_blur(sharp, homographies)
        images.append(noisy + noise * torch.randn(noisy.shape, generator=generator, dtype=torch.float64))
    return images, log, frames


@pytest.mark.parametrize("true_offset", [-0.007, 0.011])
def test_offset_of_a_synthetic_capture_is_recovered_within_2_ms(true_offset):
    images, log, frames = _capture(true_offset)
    estimate = estimate_time_offset(
        images, log, frames, _intrinsics(), search=(-0.03, 0.03), grid=(2, 2), tile_size=128, kernel_size=41
    )
    assert abs(estimate.time_offset - true_offset) < 0.002
    assert 0 < estimate.uncertainty < 0.002
    assert estimate.frames == (0, 1, 2) and len(estimate.per_frame) == 3
    assert len(estimate.offsets) == len(estimate.scores)


def test_consistency_prefers_the_true_kernel_to_a_rotated_one():
    images, log, frames = _capture(0.0, frames_count=1, noise=0.0)
    kernels = tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), (1, 1), 41).reshape(1, 1, 41, 41)
    tile = images[0][..., 64:192, 64:192]
    right = float(blur_consistency(tile, kernels))
    wrong = float(blur_consistency(tile, kernels.transpose(-1, -2)))
    assert right > 0.3 and right > wrong + 0.2


def test_bad_searches_and_uncovered_frames():
    images, log, frames = _capture(0.0, frames_count=1)
    with pytest.raises(ValueError, match="low < high"):
        estimate_time_offset(images, log, frames, _intrinsics(), search=(0.01, -0.01))
    with pytest.raises(ValueError, match="one frame per image"):
        estimate_time_offset(images, log, frames, _intrinsics(), indices=[0, 1])
    with pytest.raises(ValueError, match="no frame stays inside the IMU log"):
        estimate_time_offset(images, log, frames, _intrinsics(), search=(-0.5, 0.5))
    with pytest.raises(ValueError, match="must not be larger than the tiles"):
        blur_consistency(torch.zeros(1, 1, 16, 16), torch.zeros(1, 1, 17, 17))
