"""Refining the motion model of real frames against their blur (imuedge.real.refine), on synthetic captures."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_time_offset import EXPOSURE, READOUT, _blurred_frames, _intrinsics, _shake

from imuedge.imu.io import FrameTimes, IMULog
from imuedge.real.refine import MotionCorrection, describe_refinement, needed, refine_burst, refine_motion

TILES = {"grid": (2, 2), "tile_size": 128, "kernel_size": 41}


@pytest.fixture(scope="module")
def capture():
    # Three dead-leaves frames blurred exactly with the log as it is (the truth: no correction).
    log = _shake()
    frames = FrameTimes(0.1 + np.arange(3) * 0.1, EXPOSURE, READOUT)
    return _blurred_frames(log, frames, _intrinsics(), 0.0), log, frames


@pytest.mark.parametrize(
    ("name", "told", "truth"),
    [
        ("offset", "frames started 4 ms late", 0.004),
        ("exposure_scale", "exposure reported as 0.8 of the true one", 1.25),
        ("bias_x", "rates + 0.15 rad/s on x", 0.15),
        ("bias_y", "rates - 0.1 rad/s on y", -0.1),
        ("scale", "rates x 0.9", 1 / 0.9),
        ("readout_scale", "readout reported as 1.5 of the true one", 1 / 1.5),
    ],
)
def test_each_error_told_to_a_run_is_recovered_within_its_interval(capture, name, told, truth):
    # Measured: 0.0041 [0.0006, 0.0066]; 1.247 [1.17, 1.37]; 0.146 [0.085, 0.165]; -0.109 [-0.17, -0.01].
    images, log, frames = capture
    if name == "offset":
        frames = FrameTimes(frames.start + 0.004, EXPOSURE, READOUT)
    elif name == "exposure_scale":
        frames = FrameTimes(frames.start, EXPOSURE * 0.8, READOUT)
    elif name == "readout_scale":
        frames = FrameTimes(frames.start, EXPOSURE, READOUT * 1.5)
    elif name == "scale":
        log = IMULog(log.time, log.gyro * 0.9)
    else:
        log = IMULog(
            log.time, log.gyro + np.array([truth if name == "bias_x" else 0, truth if name == "bias_y" else 0, 0])
        )
    # The readout shows in how the kernels change down the frame: more rows of tiles (measured 0.665 [0.51, 0.81]).
    tiles = {"grid": (3, 3), "tile_size": 96, "kernel_size": 41} if name == "readout_scale" else TILES
    found = refine_motion(images, log, frames, _intrinsics(), 0.0, parameters=[name], **tiles)
    reading = found.readings[name]
    assert reading.observable, (told, reading)
    assert reading.interval[0] <= truth <= reading.interval[1], (told, reading)
    assert abs(reading.value - truth) < 0.25 * abs(truth), (told, reading)
    assert found.score_after > found.score_before + 0.015  # the corrected kernels explain the blur better
    assert needed(found) == {name: True}


def test_the_true_motion_needs_no_correction(capture):
    images, log, frames = capture
    found = refine_motion(images, log, frames, _intrinsics(), 0.0, **TILES)
    assert not any(needed(found).values()), found.readings
    assert abs(found.correction.scale - 1) < 0.05 and abs(found.correction.offset) < 0.003
    assert abs(found.score_after - found.score_before) < 0.01


def test_a_gain_and_an_exposure_error_together_are_traded_but_their_product_is_found(capture):
    # Both lengthen the blur along the same path: the profiles find how long it is, not how it splits.
    images, log, frames = capture
    told = FrameTimes(frames.start, EXPOSURE / 1.25, READOUT)
    burst, own = refine_burst(
        images, IMULog(log.time, log.gyro / 1.2), told, _intrinsics(), 0.0, [0, 1, 2], per_frame=True, **TILES
    )
    product = burst.correction.scale * burst.correction.exposure_scale
    assert abs(product - 1.5) < 0.12, burst.correction
    assert set(own) == {0, 1, 2} and all(r.frames == (i,) for i, r in own.items())
    line = describe_refinement({"mode": "frame", "burst": burst.as_dict(), "needed": needed(burst)})
    assert line.startswith("motion refined (frame") and "scale" in line and "->" in line


def test_bad_settings_and_unscorable_frames(capture):
    images, log, frames = capture
    with pytest.raises(ValueError, match="parameters must be among"):
        refine_motion(images, log, frames, _intrinsics(), 0.0, parameters=["gain"], **TILES)
    with pytest.raises(ValueError, match="rounds"):
        refine_motion(images, log, frames, _intrinsics(), 0.0, rounds=0, **TILES)
    with pytest.raises(ValueError, match="indices must name one frame per image"):
        refine_motion(images, log, frames, _intrinsics(), 0.0, indices=[0], **TILES)
    with pytest.raises(ValueError, match="cannot be scored at time_offset=5.0000"):
        refine_motion(images, log, frames, _intrinsics(), 5.0, **TILES)


def test_a_correction_changes_the_rates_and_exposures_it_names():
    log = IMULog(np.array([0.0, 0.1]), np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]))
    corrected, timing = MotionCorrection(scale=0.5, bias_y=0.25, exposure_scale=2.0).apply(
        log, FrameTimes([0.0], 0.02, 0.01)
    )
    np.testing.assert_allclose(corrected.gyro, [[0.5, 0.75, 1.5]] * 2)
    assert timing.exposure.tolist() == [0.04] and timing.readout.tolist() == [0.01]
    same, same_timing = MotionCorrection().apply(log, FrameTimes([0.0], 0.02, 0.01))
    assert np.array_equal(same.gyro, log.gyro) and same_timing.exposure.tolist() == [0.02]
    assert torch.is_tensor(torch.as_tensor(corrected.gyro))


@pytest.mark.parametrize("told", [0.8, 1.0])
def test_the_echo_criterion_finds_a_gyro_gain_error_and_leaves_the_true_one(capture, told):
    # The frames deblurred (hyper-Laplacian) with kernels of the rates x told, then x each candidate:
    # the one whose outputs repeat their edges least is the true 1 / told.
    images, log, frames = capture
    told_log = IMULog(log.time, log.gyro * told)
    found = refine_motion(
        images[:2],
        told_log,
        frames,
        _intrinsics(),
        0.0,
        [0, 1],
        parameters=["scale"],
        rounds=1,
        criterion="echoes",
        **TILES,
    )
    # Measured: told 0.8 -> 1.300 [1.275, 1.375] (truth 1.25: the profile reads 4 % long, its interval
    # one grid step short of the truth); told 1.0 -> its interval holds 1.
    reading, step = found.readings["scale"], 0.05
    assert reading.observable, reading
    assert reading.interval[0] - step <= 1 / told <= reading.interval[1] + step, reading
    assert abs(reading.value - 1 / told) < 0.06 / told, reading
    assert found.score_after >= found.score_before
    with pytest.raises(ValueError, match="criterion"):
        refine_motion(images[:1], log, frames, _intrinsics(), 0.0, [0], parameters=["scale"], criterion="look")
