"""homography_blur (eq. 1) and kernel_blur: direction, consistency with the kernel, gradients, bad input."""

from __future__ import annotations

import pytest
import torch
from helpers import textured_image, tolerance, yaw_length

from imuedge import (
    HomographyBlur,
    homography_blur,
    imu_to_homographies,
    imu_to_kernel,
    kernel_blur,
    pinhole_intrinsics,
)
from imuedge.imu import constant_motion_trace

FOCAL = 500.0


def _rmse(a: torch.Tensor, b: torch.Tensor) -> float:
    return (a - b).pow(2).mean().sqrt().item()


def test_camera_panning_right_moves_content_left():
    size, rate, duration = 128, 0.4, 0.05
    image = torch.zeros(1, 1, size, size)
    image[..., 64] = 1.0  # a bright vertical line through the principal point's column (63.5 ± 0.5)
    trace = constant_motion_trace(duration, gyro=(0.0, rate, 0.0))
    h = imu_to_homographies(**trace, intrinsics=pinhole_intrinsics(FOCAL, (size, size)), num_poses=41)
    blurred = homography_blur(image, h, padding_mode="zeros")
    columns = torch.arange(size, dtype=torch.float32)
    row = blurred[0, 0, size // 2]
    centroid = (row * columns).sum() / row.sum()
    # The line is smeared over [64 - L, 64]: its centroid moves left by about L / 2.
    assert centroid.item() == pytest.approx(64 - yaw_length(FOCAL, rate, duration) / 2, abs=0.3)
    assert row[70:].abs().max().item() < 1e-6  # nothing moved right


def test_single_pose_translation_follows_warp_perspective_convention():
    image = torch.zeros(1, 1, 16, 16)
    image[0, 0, 8, 5] = 1.0
    shift = torch.eye(3).reshape(1, 1, 3, 3).clone()
    shift[..., 0, 2] = 3.0  # H maps sharp pixel x to x + 3
    moved = homography_blur(image, shift, padding_mode="zeros")
    assert moved[0, 0, 8, 8].item() == pytest.approx(1.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_uniform_motion_matches_convolution_with_the_kernel(seed):
    size = 160
    image = textured_image(size, seed=seed, dtype=torch.float64)
    trace = constant_motion_trace(0.05, gyro=(0.15, 0.3, 0.0), accel=(0.5, 0.3, 0.0), dtype=torch.float64)
    k = pinhole_intrinsics(FOCAL, (size, size), dtype=torch.float64)
    h = imu_to_homographies(**trace, intrinsics=k, depth=2.0, num_poses=30)
    kernel = imu_to_kernel(**trace, intrinsics=k, depth=2.0, kernel_size=21, num_poses=30)
    spatial = homography_blur(image, h)
    uniform = kernel_blur(image, kernel)
    flipped = kernel_blur(image, kernel.flip(-2, -1))
    centre = slice(size // 2 - 32, size // 2 + 32)
    region = (..., centre, centre)
    assert _rmse(spatial[region], uniform[region]) < 5e-3
    # A kernel pointing the wrong way must fail the same test.
    assert _rmse(spatial[region], flipped[region]) > 4 * 5e-3


def test_kernel_blur_is_true_convolution():
    image = torch.zeros(1, 1, 11, 11)
    image[0, 0, 5, 5] = 1.0
    kernel = torch.zeros(1, 1, 5, 5)
    kernel[0, 0, 2, 4] = 1.0  # offset (+2, 0)
    out = kernel_blur(image, kernel, border_type="constant")
    assert out[0, 0, 5, 7].item() == pytest.approx(1.0)  # g = f ⊛ k moves mass by the offset


def test_identity_poses_return_the_image(device, dtype):
    image = torch.rand(2, 3, 20, 24, dtype=dtype, device=device)
    h = torch.eye(3, dtype=dtype, device=device).expand(2, 5, 3, 3)
    torch.testing.assert_close(homography_blur(image, h), image, atol=tolerance(dtype) * 10, rtol=0)


def test_chunking_does_not_change_the_result():
    image = textured_image(64, seed=3)
    trace = constant_motion_trace(0.08, gyro=(0.3, -0.2, 0.4))
    h = imu_to_homographies(**trace, intrinsics=pinhole_intrinsics(FOCAL, (64, 64)), num_poses=13)
    reference = homography_blur(image, h, chunk_size=13)
    for chunk in (1, 4, 100):
        torch.testing.assert_close(homography_blur(image, h, chunk_size=chunk), reference)


def test_batch_items_are_independent():
    images = torch.stack([textured_image(48, seed=s)[0] for s in (4, 5)])
    trace = constant_motion_trace(0.1, gyro=(0.3, 0.2, 0.1), batch_size=2)
    trace["exposure"][1] = torch.tensor([0.02, 0.04], dtype=torch.float64)
    h = imu_to_homographies(**trace, intrinsics=pinhole_intrinsics(FOCAL, (48, 48), batch_size=2))
    both = homography_blur(images, h)
    for item in range(2):
        torch.testing.assert_close(both[item : item + 1], homography_blur(images[item : item + 1], h[item : item + 1]))


def test_gradcheck_wrt_image():
    image = torch.rand(1, 2, 7, 8, dtype=torch.float64, requires_grad=True)
    trace = constant_motion_trace(0.05, gyro=(0.2, 0.4, 0.3), dtype=torch.float64)
    h = imu_to_homographies(**trace, intrinsics=pinhole_intrinsics(40.0, (7, 8), dtype=torch.float64), num_poses=3)
    assert torch.autograd.gradcheck(lambda x: homography_blur(x, h, chunk_size=2), (image,))


def test_module_equals_functional_and_repr():
    image = textured_image(32)
    trace = constant_motion_trace(0.05, gyro=(0.1, 0.2, 0.3))
    h = imu_to_homographies(**trace, intrinsics=pinhole_intrinsics(FOCAL, (32, 32)), num_poses=5)
    module = HomographyBlur(padding_mode="border", chunk_size=2)
    torch.testing.assert_close(module(image, h), homography_blur(image, h, padding_mode="border"))
    assert "border" in repr(module)


@pytest.mark.parametrize(
    ("image", "homographies", "kwargs", "error", "match"),
    [
        (torch.rand(3, 8, 8), torch.eye(3).expand(1, 2, 3, 3), {}, ValueError, "image must have shape"),
        (torch.rand(1, 1, 8, 8), torch.eye(3).expand(2, 2, 3, 3), {}, ValueError, "homographies must have shape"),
        (
            torch.rand(1, 1, 8, 8),
            torch.eye(3, dtype=torch.float64).expand(1, 2, 3, 3),
            {},
            TypeError,
            "homographies has dtype",
        ),
        (
            torch.rand(1, 1, 8, 8),
            torch.eye(3).expand(1, 2, 3, 3),
            {"padding_mode": "wrap"},
            ValueError,
            "padding_mode must be one of",
        ),
        (
            torch.rand(1, 1, 8, 8),
            torch.eye(3).expand(1, 2, 3, 3),
            {"chunk_size": 0},
            ValueError,
            "chunk_size must be >= 1",
        ),
        (torch.rand(1, 1, 8, 8).numpy(), torch.eye(3).expand(1, 2, 3, 3), {}, TypeError, "image must be a torch"),
    ],
)
def test_homography_blur_bad_input(image, homographies, kwargs, error, match):
    with pytest.raises(error, match=match):
        homography_blur(image, homographies, **kwargs)


def test_kernel_blur_bad_input():
    with pytest.raises(ValueError, match="kernel must have odd sizes"):
        kernel_blur(torch.rand(1, 1, 8, 8), torch.rand(1, 1, 4, 4))
    with pytest.raises(ValueError, match="kernel must have batch size"):
        kernel_blur(torch.rand(2, 1, 8, 8), torch.rand(3, 1, 3, 3))
    with pytest.raises(ValueError, match="border_type must be one of"):
        kernel_blur(torch.rand(1, 1, 8, 8), torch.rand(1, 1, 3, 3), border_type="mirror")
