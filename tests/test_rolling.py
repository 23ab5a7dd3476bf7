"""Rolling-shutter kernels, the exact rolling-shutter blur and the tiled blend (imuedge.real.rolling)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from kornia.filters import gaussian_blur2d

from imuedge import homography_blur, imu_to_homographies, kernel_blur, pinhole_intrinsics
from imuedge.blur_spectra import tile_centres
from imuedge.imu.io import FrameTimes, IMULog, imu_trace
from imuedge.kernels import kernel_centroid
from imuedge.real.rolling import (
    RotationTrack,
    blend_tiles,
    frame_blur,
    frame_span,
    line_poses,
    rectify_lines,
    reference_time,
    rolling_shutter_blur,
    row_homographies,
    tile_kernels,
)

SIZE, FOCAL = 96, 300.0


def _shake_log(constant: bool = False) -> IMULog:
    time = np.arange(0.0, 0.3, 0.005)
    if constant:
        rates = np.tile([0.0, 0.6, 0.0], (time.size, 1))
    else:
        rates = np.stack(
            (0.3 * np.cos(2 * np.pi * 6 * time), 0.6 + 0.4 * np.sin(2 * np.pi * 8 * time), 0.4 + 0 * time), axis=1
        )
    return IMULog(time, rates)


def _sharp(seed: int = 0) -> torch.Tensor:
    noise = torch.rand(1, 1, SIZE, SIZE, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    return gaussian_blur2d(noise, (9, 9), (1.5, 1.5))


def _intrinsics() -> torch.Tensor:
    return pinhole_intrinsics(FOCAL, (SIZE, SIZE), dtype=torch.float64)[0]


def _row_homographies(log, frames, track=None):
    track = track or RotationTrack(log, frame_span(frames, 0, SIZE))
    rows = frames.start[0] + torch.arange(SIZE, dtype=torch.float64) * frames.readout[0] / SIZE
    return row_homographies(track, _intrinsics(), rows, float(frames.exposure[0]), reference_time(frames, 0, SIZE))


def test_global_shutter_blur_matches_homography_blur():
    # Two routes to the same blur: per-row poses with zero readout and t_ref = shutter open, and
    # the library's homography_blur of the poses imu_to_homographies integrates over the exposure.
    log = _shake_log()
    opened, exposure = 0.1, 0.04
    track = RotationTrack(log, (opened, opened + exposure))
    rows = torch.full((SIZE,), opened, dtype=torch.float64)
    per_row = row_homographies(track, _intrinsics(), rows, exposure, t_ref=opened, num_poses=24)
    trace = imu_trace(log, (opened, opened + exposure))
    reference = imu_to_homographies(**trace, intrinsics=_intrinsics()[None], num_poses=24)
    torch.testing.assert_close(per_row[0], reference[0], atol=2e-3, rtol=0)
    image = _sharp()
    torch.testing.assert_close(
        rolling_shutter_blur(image, per_row), homography_blur(image, reference), atol=2e-4, rtol=0
    )


def test_rolling_shutter_shifts_the_kernel_by_the_motion_between_rows():
    # A constant pan of ω about +y: row r's kernel is the exposure streak shifted by
    # −f ω (t_r − t_ref) (content moves left as the camera pans right), centred on t_ref's row.
    log = _shake_log(constant=True)
    frames = FrameTimes([0.1], 0.02, 0.03)
    kernels = tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), (4, 1), kernel_size=31, num_poses=48)
    centroid = kernel_centroid(kernels[:, 0, 0]) - 15.0  # (rows, 2) relative to the kernel centre
    rows = tile_centres(SIZE, SIZE, 4, 1)[:, 0, 1]
    delay = (rows - (SIZE - 1) / 2) * 0.03 / SIZE
    torch.testing.assert_close(centroid[:, 0], -FOCAL * 0.6 * delay, atol=0.15, rtol=0)
    assert float(centroid[:, 1].abs().max()) < 0.05
    assert float(centroid[:, 0].max() - centroid[:, 0].min()) > 3.0  # the effect is real at this size


def test_tile_kernels_reproduce_the_exact_rolling_shutter_blur():
    # Stated error: with 4 × 4 tiles the tiled kernel blur is within 5 % of the blur itself (mean
    # absolute difference to the exact per-row blur, away from the borders, against the mean
    # absolute change the blur makes), and 4× closer than one kernel for the frame. Measured:
    # blur 0.030; error 0.0078 (1 × 1), 0.0025 (2 × 2), 0.00078 (4 × 4), 0.00044 (6 × 6).
    log = _shake_log()
    frames = FrameTimes([0.1], 0.04, 0.03)
    image = _sharp()
    exact = rolling_shutter_blur(image, _row_homographies(log, frames))

    def tiled_error(grid):
        kernels = tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), grid, kernel_size=31, num_poses=48)
        tiled = blend_tiles(image, kernels, kernel_blur)
        return float((tiled - exact)[..., 16:-16, 16:-16].abs().mean())

    blur = float((exact - image)[..., 16:-16, 16:-16].abs().mean())
    many, one = tiled_error((4, 4)), tiled_error((1, 1))
    assert many < 0.05 * blur
    assert many < 0.25 * one


def test_blend_weights_are_a_partition_of_unity():
    image = _sharp()
    kernels = torch.zeros(3, 2, 1, 5, 5, dtype=torch.float64)
    kernels[..., 2, 2] = 1.0
    torch.testing.assert_close(blend_tiles(image, kernels, lambda crop, k: crop), image)
    # The same kernel everywhere: the blend of tile-wise blurs is the global blur (margin ≥ k).
    box = torch.full((1, 1, 5, 5), 1 / 25, dtype=torch.float64)
    same = box.expand(3, 2, 1, 5, 5)
    blended = blend_tiles(image, same, kernel_blur, margin=8)
    torch.testing.assert_close(blended[..., 4:-4, 4:-4], kernel_blur(image, box)[..., 4:-4, 4:-4])


def test_track_refuses_times_outside_and_tiles_need_positive_counts():
    track = RotationTrack(_shake_log(), (0.1, 0.2))
    with pytest.raises(ValueError, match="outside the pose track"):
        track.rotation(0.25)
    with pytest.raises(ValueError, match="span must have end > start"):
        RotationTrack(_shake_log(), (0.2, 0.1))
    with pytest.raises(ValueError, match="rows"):
        tile_centres(10, 10, 0, 1)
    with pytest.raises(ValueError, match="outside the IMU log"):
        tile_kernels(_shake_log(), FrameTimes([0.28], 0.04, 0.0), 0, _intrinsics(), (SIZE, SIZE), (1, 1), 31)
    assert math.isclose(float(track.rotation(0.1).trace()), 3.0)


def _mirror_case(direction: str, height: int, width: int):
    # The pixel map F (homogeneous, 3 × 3) that turns a frame read in `direction` into one read top
    # to bottom, and its linear part S acting on camera rays (x right, y down, z forward).
    cases = {
        "bottom_to_top": [[1, 0, 0], [0, -1, height - 1], [0, 0, 1]],
        "left_to_right": [[0, 1, 0], [1, 0, 0], [0, 0, 1]],
        "right_to_left": [[0, 1, 0], [-1, 0, width - 1], [0, 0, 1]],
    }
    pixel_map = torch.tensor(cases[direction], dtype=torch.float64)
    ray_map = pixel_map.clone()
    ray_map[:2, 2] = 0.0
    return pixel_map, ray_map


@pytest.mark.parametrize("direction", ["bottom_to_top", "left_to_right", "right_to_left"])
def test_tile_kernels_follow_the_readout_direction(direction):
    # Two routes to the kernels of a frame read in another direction: directly, and by mirroring /
    # turning the whole problem (frame, intrinsics, gyro rates) into one read top to bottom, then
    # mapping its kernels back. A rotation's rates are a pseudovector: ω' = det(S) S ω.
    height, width, grid = 60, 90, (3, 4)
    log = _shake_log()
    k = torch.tensor([[250.0, 0.0, 41.0], [0.0, 260.0, 33.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    frames = FrameTimes([0.1], 0.03, 0.04, direction)
    kernels = tile_kernels(log, frames, 0, k, (height, width), grid, kernel_size=41, num_poses=32)

    pixel_map, ray_map = _mirror_case(direction, height, width)
    turned = direction != "bottom_to_top"
    size2, grid2 = ((width, height), grid[::-1]) if turned else ((height, width), grid)
    k2 = pixel_map @ k @ torch.linalg.inv(ray_map)
    assert abs(float(k2[0, 1])) < 1e-12 and float(k2[0, 0]) > 0 and float(k2[1, 1]) > 0  # a pinhole again
    log2 = IMULog(log.time, log.gyro @ (float(torch.det(ray_map)) * ray_map.numpy()).T)
    kernels2 = tile_kernels(log2, FrameTimes([0.1], 0.03, 0.04), 0, k2, size2, grid2, kernel_size=41, num_poses=32)

    centres, centres2 = tile_centres(height, width, *grid), tile_centres(*size2, *grid2)
    offsets = torch.stack(torch.meshgrid(torch.arange(-20, 21), torch.arange(-20, 21), indexing="ij"), -1)  # (dy, dx)
    mapped = offsets.flip(-1).double() @ ray_map[:2, :2].T  # (dx', dy') of each (dy, dx)
    for i in range(grid[0]):
        for j in range(grid[1]):
            x2, y2 = (pixel_map @ torch.tensor([*centres[i, j].tolist(), 1.0], dtype=torch.float64))[:2]
            match = ((centres2[..., 0] - x2).abs() + (centres2[..., 1] - y2).abs()).argmin()
            i2, j2 = divmod(int(match), grid2[1])
            assert float((centres2[i2, j2] - torch.stack((x2, y2))).abs().max()) < 1e-9
            back = kernels2[i2, j2, 0][20 + mapped[..., 1].round().long(), 20 + mapped[..., 0].round().long()]
            torch.testing.assert_close(kernels[i, j, 0], back, atol=1e-9, rtol=0)
    # The direction matters: read top to bottom, the same frame has other kernels.
    default = tile_kernels(log, FrameTimes([0.1], 0.03, 0.04), 0, k, (height, width), grid, kernel_size=41)
    assert float((default - kernels).abs().max()) > 0.01


def test_readout_direction_counts_lines_and_is_checked():
    frames = FrameTimes([0.0], 0.01, 0.02, "right_to_left")
    assert frames.lines((60, 90)) == 90 and frames.with_readout(direction="bottom_to_top").lines((60, 90)) == 60
    points = torch.tensor([[0.0, 0.0], [89.0, 59.0]])
    assert frames.line_of(points, (60, 90)).tolist() == [89.0, 0.0]
    with pytest.raises(ValueError, match="readout direction must be one of top_to_bottom"):
        FrameTimes([0.0], 0.01, 0.02, "sideways")


def test_frame_blur_of_a_top_to_bottom_frame_is_the_per_row_blur():
    log, frames, image = _shake_log(), FrameTimes([0.1], 0.04, 0.03), _sharp()
    exact = rolling_shutter_blur(image, _row_homographies(log, frames))
    torch.testing.assert_close(frame_blur(image, log, frames, 0, _intrinsics()), exact, atol=1e-12, rtol=0)


@pytest.mark.parametrize("direction", ["top_to_bottom", "bottom_to_top", "left_to_right", "right_to_left"])
def test_frame_blur_follows_the_readout_direction_as_the_tile_kernels_do(direction):
    # Two routes to a frame read in any direction: the exact per-line blur, and the 4 × 4 tile
    # kernels (which time each tile by its readout line) blended; they agree as closely as for rows
    # (test above: within 5 % of the blur), and a frame read the other way is further off.
    log, image = _shake_log(), _sharp()
    frames = FrameTimes([0.1], 0.04, 0.03, direction)
    exact = frame_blur(image, log, frames, 0, _intrinsics())
    kernels = tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), (4, 4), kernel_size=41, num_poses=48)
    tiled = blend_tiles(image, kernels, kernel_blur)
    error = float((tiled - exact)[..., 16:-16, 16:-16].abs().mean())
    blur = float((exact - image)[..., 16:-16, 16:-16].abs().mean())
    assert error < 0.05 * blur
    opposite = {
        "top_to_bottom": "bottom_to_top",
        "bottom_to_top": "top_to_bottom",
        "left_to_right": "right_to_left",
        "right_to_left": "left_to_right",
    }[direction]
    wrong = frame_blur(image, log, frames.with_readout(direction=opposite), 0, _intrinsics())
    assert float((tiled - wrong)[..., 16:-16, 16:-16].abs().mean()) > 2 * error


def _rectified_case(direction: str, readout: float):
    log, image = _shake_log(), _sharp()
    frames = FrameTimes([0.1], 0.04, readout, direction)
    exact = frame_blur(image, log, frames, 0, _intrinsics())
    poses = line_poses(RotationTrack(log, frame_span(frames, 0, SIZE)), _intrinsics(), frames, 0, SIZE)
    return log, image, frames, exact, poses


def test_rectifying_a_global_shutter_frame_changes_nothing():
    # Zero readout: every line's mid-exposure is the reference time, so every pose is the identity.
    _, _, frames, exact, poses = _rectified_case("top_to_bottom", 0.0)
    torch.testing.assert_close(poses, torch.eye(3, dtype=torch.float64).expand_as(poses), atol=1e-9, rtol=0)
    torch.testing.assert_close(rectify_lines(exact, poses, frames), exact, atol=1e-9, rtol=0)


def test_rectifying_fills_past_the_border_by_repeating_each_line_s_edge_pixel_or_mirroring():
    # Every line's source 6 px left of it: the first 6 columns come from outside the frame. Repeating
    # each line's edge pixel there draws a constant run per line (its noise a stack of horizontal
    # lines down SHIELD's left border in the photo shown); mirrored, the lines keep their texture.
    image = torch.rand(1, 1, 12, 20, dtype=torch.float64)
    frames = FrameTimes(np.zeros(1), 0.01, 0.0)
    shift = torch.eye(3, dtype=torch.float64)
    shift[0, 2] = -6.0
    rectified = rectify_lines(image, shift.expand(12, 3, 3), frames, "reflection")
    torch.testing.assert_close(rectified[..., 6:], image[..., :14], atol=1e-9, rtol=0)
    torch.testing.assert_close(rectified[..., :6], image[..., 1:7].flip(-1), atol=1e-9, rtol=0)
    repeated = rectify_lines(image, shift.expand(12, 3, 3), frames)  # the frames deblurred: smooth
    torch.testing.assert_close(repeated[..., :6], image[..., :1].expand(-1, -1, -1, 6), atol=1e-9, rtol=0)


@pytest.mark.parametrize("direction", ["top_to_bottom", "right_to_left"])
def test_rectified_tile_kernels_hold_across_tiles_where_the_plain_ones_drift(direction):
    # Two routes to the rectified frame: the exact blur rectified line by line, and the rectified
    # tile kernels blended over the sharp frame. With few tiles and a long readout the plain kernels
    # drift with the skew inside each tile; the rectified ones hold. Measured (readout 0.08 s, MAE):
    # 1 × 1 tile 0.0183 → 0.0053, 2 × 2 0.0101 → 0.0047 (top to bottom); 0.0190 → 0.0067 and
    # 0.0103 → 0.0070 (right to left).
    log, image, frames, exact, poses = _rectified_case(direction, 0.08)
    rectified = rectify_lines(exact, poses, frames)
    inner = (..., slice(16, -16), slice(16, -16))
    for grid in ((1, 1), (2, 2)):
        plain = tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), grid, 41, num_poses=48)
        kernels = tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), grid, 41, num_poses=48, rectified=True)
        error_plain = float((blend_tiles(image, plain, kernel_blur) - exact)[inner].abs().mean())
        error_rectified = float((blend_tiles(image, kernels, kernel_blur) - rectified)[inner].abs().mean())
        assert error_rectified < 0.7 * error_plain, (grid, error_rectified, error_plain)
    # The rectified kernels are each line's blur about its own mid-exposure: nearly centred, where
    # the plain ones drift along the readout (4 tiles along it).
    along = (4, 1) if direction == "top_to_bottom" else (1, 4)
    rectified_kernels = tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), along, 41, rectified=True)
    centroid = kernel_centroid(rectified_kernels.reshape(4, 41, 41)) - 20.0
    drift = (
        kernel_centroid(tile_kernels(log, frames, 0, _intrinsics(), (SIZE, SIZE), along, 41).reshape(4, 41, 41)) - 20.0
    )
    assert float(centroid.abs().max()) < 0.25 * float(drift.abs().max())
