"""Camera–IMU time-offset self-calibration on synthetic rolling-shutter captures (imuedge.real.time_offset)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from imuedge import pinhole_intrinsics
from imuedge.blur_spectra import blur_consistency
from imuedge.data.deadleaves import dead_leaves
from imuedge.imu.io import FrameTimes, IMULog
from imuedge.paths import shared_dir
from imuedge.real.rolling import (
    RotationTrack,
    frame_span,
    reference_time,
    rolling_shutter_blur,
    row_homographies,
    tile_kernels,
)
from imuedge.real.time_offset import estimate_time_offset

SIZE, FOCAL, EXPOSURE, READOUT = 256, 400.0, 0.03, 0.02


def _shake(constant: bool = False) -> IMULog:
    # A hand-shake-like log at 200 Hz: rates that change within an exposure make the offset
    # observable; a constant rotation rate makes every offset predict the same kernels.
    time = np.arange(0.0, 0.5, 0.005)
    if constant:
        return IMULog(time, np.tile([0.4, 0.9, 0.1], (time.size, 1)))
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


def _blurred_frames(log, frames, intrinsics, true_offset, size=SIZE, noise=0.005):
    # Dead-leaves frames blurred exactly (per readout line) with the poses of `true_offset`, plus noise.
    rng, images = np.random.default_rng(0), []
    lines = frames.lines((size, size))
    for index in range(len(frames)):
        sharp = torch.from_numpy(dead_leaves(size, rng)[0]).double()[None, None]
        track = RotationTrack(log, frame_span(frames, index, lines, true_offset))
        line_time = frames.readout[index] / lines
        opens = frames.start[index] - true_offset + torch.arange(lines, dtype=torch.float64) * line_time
        t_ref = reference_time(frames, index, lines, true_offset)
        homographies = row_homographies(track, intrinsics, opens, float(frames.exposure[index]), t_ref, num_poses=48)
        generator = torch.Generator().manual_seed(index)
        blurred = rolling_shutter_blur(sharp, homographies)
        images.append(blurred + noise * torch.randn(blurred.shape, generator=generator, dtype=torch.float64))
    return images


def _capture(true_offset: float, frames_count: int = 3, noise: float = 0.005, constant: bool = False, first=0.1):
    log = _shake(constant)
    frames = FrameTimes(first + true_offset + np.arange(frames_count) * 0.1, EXPOSURE, READOUT)
    return _blurred_frames(log, frames, _intrinsics(), true_offset, noise=noise), log, frames


@pytest.mark.parametrize("true_offset", [-0.007, 0.011])
def test_offset_of_a_synthetic_capture_is_recovered_within_2_ms(true_offset):
    images, log, frames = _capture(true_offset)
    estimate = estimate_time_offset(
        images, log, frames, _intrinsics(), search=(-0.03, 0.03), grid=(2, 2), tile_size=128, kernel_size=41
    )
    assert abs(estimate.time_offset - true_offset) < 0.002
    assert estimate.observable and estimate.reason == ""
    assert estimate.interval[0] <= true_offset <= estimate.interval[1]
    assert estimate.interval[1] - estimate.interval[0] < 0.015
    assert estimate.search == (-0.03, 0.03)  # interior optimum: no widening
    assert estimate.frames == (0, 1, 2) and [entry["frame"] for entry in estimate.per_frame] == [0, 1, 2]
    for entry in estimate.per_frame:  # each frame alone finds it too (offsets that drift)
        assert entry["interval"][0] <= true_offset <= entry["interval"][1]
    assert len(estimate.offsets) == len(estimate.scores) == len(estimate.frame_counts)
    assert list(estimate.offsets) == sorted(estimate.offsets)


def test_an_offset_beyond_the_first_search_is_found_by_widening_it():
    # The true offset lies above the search: the optimum touches its upper end, so it widens.
    images, log, frames = _capture(0.027)
    estimate = estimate_time_offset(
        images, log, frames, _intrinsics(), search=(-0.01, 0.01), grid=(2, 2), tile_size=128, kernel_size=41
    )
    assert estimate.search[1] > 0.027 and estimate.observable, estimate.reason
    assert abs(estimate.time_offset - 0.027) < 0.002
    assert estimate.search[0] == -0.01  # the lower side did not need it


def test_frames_near_the_end_of_the_log_count_where_they_can():
    # The first frame leaves the log for offsets above ~0.06 s; it is scored below that, not dropped.
    images, log, frames = _capture(0.0, first=0.065)
    estimate = estimate_time_offset(
        images,
        log,
        frames,
        _intrinsics(),
        search=(-0.03, 0.09),
        step=0.004,
        grid=(2, 2),
        tile_size=128,
        kernel_size=41,
        widen=0,
    )
    assert 0 in estimate.frames and min(estimate.frame_counts) < max(estimate.frame_counts) == 3
    assert abs(estimate.time_offset) < 0.003 and estimate.observable


def test_constant_rotation_rate_is_not_observable():
    images, log, frames = _capture(0.004, constant=True)
    estimate = estimate_time_offset(
        images, log, frames, _intrinsics(), search=(-0.03, 0.03), grid=(2, 2), tile_size=128, kernel_size=41, widen=1
    )
    assert not estimate.observable
    assert "end of the search" in estimate.reason or "span more than" in estimate.reason
    assert estimate.interval[1] - estimate.interval[0] > 0.03


@pytest.mark.parametrize("prior", [None, 0.012])
def test_an_offset_that_is_not_observable_keeps_its_prior_and_the_search_does_not_widen(prior):
    # A flat curve holds the prior: it is used (never the flat curve's best), and the search stays
    # where it was, since nothing speaks against the prior.
    images, log, frames = _capture(0.004, constant=True)
    estimate = estimate_time_offset(
        images,
        log,
        frames,
        _intrinsics(),
        search=(-0.02, 0.03),
        grid=(2, 2),
        tile_size=128,
        kernel_size=41,
        prior=prior,
    )
    expected = 0.005 if prior is None else prior  # None: the search's centre
    assert not estimate.observable and estimate.source == "prior"
    assert estimate.time_offset == pytest.approx(expected) and estimate.prior == pytest.approx(expected)
    assert estimate.search == (-0.02, 0.03) and "no wider: the prior" in estimate.reason
    assert estimate.interval[0] <= estimate.best <= estimate.interval[1]


def test_a_prior_the_frames_rule_out_widens_the_search_and_is_not_used():
    # The true offset (+27 ms) lies beyond the search and its curve excludes the prior: the search
    # widens on that side and the estimate is used.
    images, log, frames = _capture(0.027)
    estimate = estimate_time_offset(
        images, log, frames, _intrinsics(), search=(-0.01, 0.01), grid=(2, 2), tile_size=128, kernel_size=41, prior=0.0
    )
    assert estimate.observable and estimate.source == "estimated" and estimate.search[1] > 0.027
    assert estimate.time_offset == estimate.best and abs(estimate.best - 0.027) < 0.002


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
    with pytest.raises(ValueError, match="no frame lies inside the IMU log .* the log allows offsets"):
        estimate_time_offset(images, log, frames, _intrinsics(), search=(0.45, 0.6))
    with pytest.raises(ValueError, match="widen"):
        estimate_time_offset(images, log, frames, _intrinsics(), widen=-1)
    with pytest.raises(ValueError, match="must not be larger than the tiles"):
        blur_consistency(torch.zeros(1, 1, 16, 16), torch.zeros(1, 1, 17, 17))


REAL = shared_dir() / "real"  # $IMUEDGE_SHARED/real, else ../shared/real
CALIBRATIONS = Path(__file__).resolve().parents[1] / "experiments" / "real"


def _real_motion_capture(folder: str, calibration: str, true_offset: float, size: int = 256, scale: float = 0.25):
    # Dead-leaves frames blurred with a shared capture's own gyro log, exposure, readout and focal
    # length (at `scale` of its frames), at a known offset: the frames the log covers at that offset.
    import cv2

    from imuedge.imu.io import check_coverage, exposure_window, load_capture, remap_axes
    from imuedge.real import Calibration, scale_rates

    settings = Calibration.from_yaml(CALIBRATIONS / calibration)
    capture = load_capture(REAL / folder, readout=settings.readout_s, direction=settings.readout_direction)
    log = scale_rates(remap_axes(capture.imu, settings.axes), settings.gyro_scale)
    height, width = cv2.imread(str(capture.images[0])).shape[:2]
    focal = float(settings.intrinsics((round(height * scale), round(width * scale)))[0, 0])
    source, lines = capture.frames, capture.frames.lines((size, size))
    kept = []
    for index in range(len(source)):
        try:
            check_coverage(log, exposure_window(source, index, None, lines, true_offset))
            kept.append(index)
        except ValueError:
            continue
    frames = FrameTimes(
        np.asarray(source.start)[kept],
        np.asarray(source.exposure)[kept],
        np.asarray(source.readout)[kept],
        direction=source.direction,
    )
    intrinsics = pinhole_intrinsics(focal, (size, size), dtype=torch.float64)[0]
    return _blurred_frames(log, frames, intrinsics, true_offset, size), log, frames, intrinsics


@pytest.mark.skipif(not REAL.is_dir(), reason="the shared real captures (../shared/real) are not on this machine")
@pytest.mark.parametrize(
    ("folder", "calibration", "true_offset", "search", "kernel_size"),
    [
        ("mars-logger", "mars_logger.yaml", 0.0, (-0.03, 0.03), 65),
        ("mars-logger", "mars_logger.yaml", 0.012, (-0.03, 0.03), 65),
        ("deepgyro-shield", "deepgyro_shield.yaml", 0.0, (-0.02, 0.07), 101),
        ("deepgyro-shield", "deepgyro_shield.yaml", 0.03, (-0.02, 0.07), 101),
    ],
)
def test_offsets_made_with_real_motion_are_recovered_or_reported_unsure(
    folder, calibration, true_offset, search, kernel_size
):
    # Issue 23: the real captures' own motion, a known offset. Where the curve pins the offset down
    # the estimate is within 10 ms; either way the interval holds the truth.
    images, log, frames, intrinsics = _real_motion_capture(folder, calibration, true_offset)
    estimate = estimate_time_offset(
        images, log, frames, intrinsics, search=search, step=0.003, grid=(2, 2), tile_size=128, kernel_size=kernel_size
    )
    assert estimate.interval[0] <= true_offset <= estimate.interval[1], estimate
    if estimate.observable:  # weakly: these intervals are 40-60 ms wide, errors 4-8 ms (thread count moves them)
        assert abs(estimate.time_offset - true_offset) < 0.010, estimate


def test_kernel_scale_of_a_synthetic_capture_is_recovered_even_at_a_constant_rate():
    # Frames blurred with the rates × 1.25: the kernels' length says so, whether or not the rate changes.
    from imuedge.real.time_offset import estimate_kernel_scale

    for constant in (False, True):
        log = _shake(constant)
        frames = FrameTimes(0.1 + np.arange(3) * 0.1, EXPOSURE, READOUT)
        faster = IMULog(log.time, log.gyro * 1.25)
        images = _blurred_frames(faster, frames, _intrinsics(), 0.0)
        estimate = estimate_kernel_scale(
            images, log, frames, _intrinsics(), 0.0, grid=(2, 2), tile_size=128, kernel_size=41
        )
        assert estimate.observable, estimate.reason
        assert abs(estimate.gyro_scale - 1.25) < 0.05 and estimate.interval[0] <= 1.25 <= estimate.interval[1]
    with pytest.raises(ValueError, match="increasing positive"):
        estimate_kernel_scale(images, log, frames, _intrinsics(), 0.0, scales=[1.0, 0.9, 1.1])
    with pytest.raises(ValueError, match="no frame lies inside the IMU log"):
        estimate_kernel_scale(images, log, frames, _intrinsics(), 5.0)


def test_too_few_tiles_at_the_best_offset_is_not_observable():
    images, log, frames = _capture(0.0, frames_count=1)
    estimate = estimate_time_offset(images, log, frames, _intrinsics(), grid=(1, 2), tile_size=128, kernel_size=41)
    assert not estimate.observable and "too few" in estimate.reason


def test_a_log_that_starts_just_before_the_frames_is_searched_to_its_first_sample():
    # A clip's gyro starting 0.1 s before its first frame: at the offset that opens a frame on the
    # log's first sample, opened − (opened − t0) rounds to a hair before t0 for most frame times
    # (here 2/30 s): the search must clip to the log, not raise that the exposure lies outside it.
    shaken = _shake()
    log = IMULog(shaken.time - 0.1, shaken.gyro)
    frames = FrameTimes(2 / 30 + np.arange(3) * 0.1, EXPOSURE, READOUT)
    assert frames.start[0] - (frames.start[0] - log.time[0]) < log.time[0]  # the rounding this is about
    images = _blurred_frames(log, frames, _intrinsics(), 0.0)
    estimate = estimate_time_offset(
        images, log, frames, _intrinsics(), search=(-0.03, 0.03), grid=(2, 2), tile_size=128, kernel_size=41
    )
    assert abs(estimate.time_offset) < 0.003 and estimate.observable, estimate.reason
