"""IMUToKernel / imu_to_kernel: analytic kernels, two rendering routes, gradients, bad input."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
import torch
from helpers import yaw_length

from imuedge import (
    IMUToKernel,
    imu_to_homographies,
    imu_to_kernel,
    kernel_from_homographies,
    pinhole_intrinsics,
    project_points,
)
from imuedge.imu import constant_motion_trace

FOCAL = 500.0
SIZE = (256, 256)


def _intrinsics(dtype=torch.float32, device="cpu", batch_size=1):
    return pinhole_intrinsics(FOCAL, SIZE, batch_size=batch_size, dtype=dtype, device=device)


def _profile_endpoints(profile: torch.Tensor) -> tuple[float, float]:
    """Sub-pixel ends of a box-like 1-D profile: where it crosses half of its plateau."""
    plateau = profile[profile > 0.5 * profile.max()].median()
    half = 0.5 * plateau
    above = (profile >= half).nonzero().flatten()
    first, last = int(above[0]), int(above[-1])
    left = first - (profile[first] - half) / (profile[first] - profile[first - 1])
    right = last + (profile[last] - half) / (profile[last] - profile[last + 1])
    return float(left), float(right)


def test_constant_yaw_gives_horizontal_line_of_predicted_length():
    rate, duration, poses, size = 0.4, 0.05, 41, 25
    length = yaw_length(FOCAL, rate, duration)  # 10.0 px
    trace = constant_motion_trace(duration, gyro=(0.0, rate, 0.0), dtype=torch.float64)
    kernel = imu_to_kernel(**trace, intrinsics=_intrinsics(torch.float64), kernel_size=size, num_poses=poses)[0, 0]
    radius = size // 2
    # All mass on the centre row, but for the bilinear warp's 1e-4 leak into the rows beside it.
    assert kernel[radius].sum().item() == pytest.approx(1.0, abs=1e-3)
    columns = torch.arange(size, dtype=torch.float64) - radius
    profile = kernel.sum(0)
    # Second moment: P evenly spaced points over [-L, 0] have variance L²(P+1)/(12(P-1)), and
    # the bilinear tent adds 1/6 px².
    mean = (profile * columns).sum()
    variance = (profile * (columns - mean) ** 2).sum()
    length_from_moment = math.sqrt(12 * (variance - 1 / 6) * (poses - 1) / (poses + 1))
    assert length_from_moment == pytest.approx(length, abs=0.5)
    left, right = _profile_endpoints(profile)
    # The half-plateau crossings of P point masses sit half a pose spacing outside the ends.
    spacing = length / (poses - 1)
    assert left - radius == pytest.approx(-length - spacing / 2, abs=0.5)
    assert right - radius == pytest.approx(spacing / 2, abs=0.5)
    assert abs(mean.item() + length / 2) < 0.5  # content moves left: the kernel lies left of centre


def test_roll_about_principal_point_is_a_delta():
    trace = constant_motion_trace(0.1, gyro=(0.0, 0.0, 0.8))
    kernel = imu_to_kernel(**trace, intrinsics=_intrinsics(), kernel_size=9)[0, 0]
    # The bilinear warp of a turned delta leaks < 1 % into its neighbours, symmetrically.
    assert kernel[4, 4].item() > 0.99
    grid = torch.arange(9.0) - 4
    assert abs((kernel.sum(0) * grid).sum().item()) < 1e-4 and abs((kernel.sum(1) * grid).sum().item()) < 1e-4
    splat = imu_to_kernel(**trace, intrinsics=_intrinsics(), kernel_size=9, method="splat")[0, 0]
    assert splat[4, 4].item() == pytest.approx(1.0, abs=1e-4)
    # The same roll blurs a pixel 100 px right of the centre upwards, by about 100·ωT/2 on average.
    centre = _intrinsics()[:, :2, 2] + torch.tensor([[100.0, 0.0]])
    off = imu_to_kernel(**trace, intrinsics=_intrinsics(), kernel_size=21, center=centre)[0, 0]
    rows = torch.arange(21.0) - 10
    mean_row = (off.sum(1) * rows).sum().item()
    assert mean_row == pytest.approx(-100 * math.sin(0.08) / 2, abs=0.3)


def test_constant_acceleration_gives_line_of_predicted_length():
    acc, duration, depth, size = 2.0, 0.1, 0.6, 31
    length = FOCAL * acc * duration**2 / (2 * depth)  # 8.33 px
    trace = constant_motion_trace(duration, accel=(acc, 0.0, 0.0), dtype=torch.float64)
    poses = 61
    kernel = imu_to_kernel(
        **trace, intrinsics=_intrinsics(torch.float64), depth=depth, kernel_size=size, num_poses=poses
    )[0, 0]
    radius = size // 2
    assert kernel[radius].sum().item() == pytest.approx(1.0, abs=1e-9)  # translation: no leak at all
    columns = torch.arange(size, dtype=torch.float64) - radius
    profile = kernel.sum(0)
    # x(t) = -L (t/T)²: mean -L/3·(2P-1)/(2(P-1)) over the P poses, and the far end at -L.
    times = torch.linspace(0, 1, poses, dtype=torch.float64)
    assert (profile * columns).sum().item() == pytest.approx(-length * (times**2).mean().item(), abs=0.05)
    extent = columns[profile > 1e-12]
    assert -length - 1 < extent.min().item() <= -length  # the far end's tent covers floor(-L)
    assert extent.max().item() == 0


def _generic_homographies(dtype=torch.float64, batch_size=3):
    trace = constant_motion_trace(
        0.08, gyro=(0.2, -0.3, 0.6), accel=(0.4, -0.2, 0.3), batch_size=batch_size, dtype=dtype
    )
    gen = torch.Generator().manual_seed(1)
    trace["gyro"] = trace["gyro"] + 0.3 * torch.randn(trace["gyro"].shape, generator=gen, dtype=dtype)
    trace["exposure"][1, 1] = 0.05
    h = imu_to_homographies(**trace, intrinsics=_intrinsics(dtype, batch_size=batch_size), num_poses=24)
    centre = torch.tensor([[128.0, 128.0], [20.5, 200.25], [240.0, 10.0]], dtype=dtype)[:batch_size]
    return h, centre


def test_windowed_warp_equals_full_warp_of_the_delta():
    h, centre = _generic_homographies()
    window = kernel_from_homographies(h, centre, kernel_size=31, method="warp")
    full = kernel_from_homographies(h, centre, kernel_size=31, method="warp_full")
    torch.testing.assert_close(window, full, atol=1e-12, rtol=0)


def test_windowed_warp_equals_full_warp_at_the_smallest_kernel_that_holds_it():
    # Each item in the smallest support the check allows, and its transpose and 180-degree turn so that
    # the trajectory touches every side: windows reach past the kernel's edge (rows outside it would
    # index out of range), and their pixels there (zero weight, indices clamped) must change nothing.
    h, centre = _generic_homographies()
    swap = torch.tensor([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=h.dtype)
    h, centre = torch.cat((h, swap @ h @ swap)), torch.cat((centre, centre.flip(-1)))  # and their transposes
    turn = torch.diag(torch.tensor([-1.0, -1.0, 1.0], dtype=h.dtype))
    h, centre = torch.cat((h, turn @ h @ turn)), torch.cat((centre, -centre))  # and turned by 180 degrees
    for item in range(h.shape[0]):
        offsets = project_points(h[item : item + 1], centre[item : item + 1]) - centre[item]
        size = 2 * math.ceil(float(offsets.abs().max())) + 3
        with pytest.raises(ValueError, match="too small"):
            kernel_from_homographies(h[item : item + 1], centre[item : item + 1], kernel_size=size - 2)
        window = kernel_from_homographies(h[item : item + 1], centre[item : item + 1], kernel_size=size)
        full = kernel_from_homographies(
            h[item : item + 1], centre[item : item + 1], kernel_size=size, method="warp_full"
        )
        torch.testing.assert_close(window, full, atol=1e-12, rtol=0)
        border = window[0, 0, [0, -1]].sum() + window[0, 0, :, [0, -1]].sum()
        assert float(window[0, 0, 1:-1, 1:-1].sum()) == pytest.approx(1.0, abs=1e-12) and float(border) == 0.0


def test_warp_and_splat_routes_agree():
    h, centre = _generic_homographies()
    warp = kernel_from_homographies(h, centre, kernel_size=31, method="warp")
    splat = kernel_from_homographies(h, centre, kernel_size=31, method="splat")
    assert (warp - splat).abs().sum(dim=(-2, -1)).max().item() < 0.01  # L1 distance of two unit masses
    # Same centroid to 0.05 px (they differ where the motion turns the pixel grid).
    grid = torch.arange(31, dtype=torch.float64)
    for axis in (-1, -2):
        torch.testing.assert_close((warp.sum(axis) * grid).sum(-1), (splat.sum(axis) * grid).sum(-1), atol=0.05, rtol=0)


def test_kernel_is_non_negative_unit_mass_and_centred(device, dtype):
    trace = constant_motion_trace(0.06, gyro=(0.1, 0.3, 0.2), dtype=dtype, device=device, batch_size=2)
    kernel = imu_to_kernel(**trace, intrinsics=_intrinsics(dtype, device, 2), kernel_size=25, num_poses=10)
    assert kernel.shape == (2, 1, 25, 25) and kernel.dtype == dtype
    assert bool((kernel >= 0).all())
    torch.testing.assert_close(kernel.sum(dim=(-2, -1)), torch.ones(2, 1, dtype=dtype, device=device))
    # Pose 0 (shutter open) puts its 1/P of the mass exactly on the centre pixel.
    assert bool((kernel[:, 0, 12, 12] >= 0.1 * 0.999).all())


def test_static_camera_gives_a_delta():
    trace = constant_motion_trace(0.1)
    kernel = imu_to_kernel(**trace, intrinsics=_intrinsics(), kernel_size=5)[0, 0]
    expected = torch.zeros(5, 5)
    expected[2, 2] = 1
    # float32: K⁻¹ and the warp round to ~3e-5 on some CPUs (the default 1e-5 failed on an AMD EPYC).
    torch.testing.assert_close(kernel, expected, atol=1e-4, rtol=0)


def test_batched_exposures_match_items_alone():
    trace = constant_motion_trace(0.1, gyro=(0.2, 0.5, 0.1), batch_size=2, dtype=torch.float64)
    trace["exposure"][1] = torch.tensor([0.02, 0.05], dtype=torch.float64)
    k = _intrinsics(torch.float64, batch_size=2)
    both = imu_to_kernel(**trace, intrinsics=k, kernel_size=61)
    for item in range(2):
        single = {name: value[item : item + 1] for name, value in trace.items()}
        torch.testing.assert_close(both[item : item + 1], imu_to_kernel(**single, intrinsics=k[:1], kernel_size=61))
    assert not torch.allclose(both[0], both[1])


@pytest.mark.parametrize("method", ["warp", "splat"])
def test_gradcheck_kernel_wrt_gyro(method):
    trace = constant_motion_trace(0.04, gyro=(0.13, 0.31, 0.07), dtype=torch.float64, rate_hz=100)
    k = _intrinsics(torch.float64)
    centre = torch.tensor([[100.3, 140.6]], dtype=torch.float64)

    def fn(gyro):
        return imu_to_kernel(
            trace["timestamps"],
            gyro,
            trace["accel"],
            k,
            trace["exposure"],
            center=centre,
            kernel_size=19,
            num_poses=4,
            method=method,
        )

    gyro = trace["gyro"].clone().requires_grad_()
    assert torch.autograd.gradcheck(fn, (gyro,))
    fn(gyro).pow(2).sum().backward()
    assert gyro.grad.abs().sum() > 0


def test_module_equals_functional_and_repr():
    trace = constant_motion_trace(0.05, gyro=(0.1, 0.2, 0.3))
    module = IMUToKernel(kernel_size=21, num_poses=12, integration="first_order", method="splat")
    expected = imu_to_kernel(
        **trace, intrinsics=_intrinsics(), kernel_size=21, num_poses=12, integration="first_order", method="splat"
    )
    torch.testing.assert_close(module(**trace, intrinsics=_intrinsics()), expected)
    assert "kernel_size=21" in repr(module) and "first_order" in repr(module)


def test_trajectory_outside_support_raises_with_needed_size():
    trace = constant_motion_trace(0.2, gyro=(0.0, 1.0, 0.0))  # ~100 px of blur
    with pytest.raises(ValueError, match=r"kernel_size=65 is too small.*kernel_size >= 20\d"):
        imu_to_kernel(**trace, intrinsics=_intrinsics())


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"kernel_size": 8}, ValueError, "kernel_size must be odd"),
        ({"kernel_size": 1}, ValueError, "kernel_size must be >= 3"),
        ({"method": "raster"}, ValueError, "method must be one of"),
        ({"center": torch.zeros(2)}, ValueError, "center must have shape"),
        ({"num_poses": 1}, ValueError, "num_poses must be >= 2"),
    ],
)
def test_bad_kernel_arguments(kwargs, error, match):
    trace = constant_motion_trace(0.05, gyro=(0.1, 0.1, 0.1))
    with pytest.raises(error, match=match):
        imu_to_kernel(**trace, intrinsics=_intrinsics(), **kwargs)


def test_module_rejects_bad_settings():
    with pytest.raises(ValueError, match="kernel_size must be odd"):
        IMUToKernel(kernel_size=64)
    with pytest.raises(ValueError, match="integration must be one of"):
        IMUToKernel(integration="rk4")


def test_rendering_a_kernel_does_not_import_sympy():
    # torch.broadcast_shapes imports sympy (0.5 s) on its first call: every process that renders kernels
    # (training, its data workers, each real photo) paid for it.
    code = (
        "import sys\n"
        "from imuedge import imu_to_kernel, pinhole_intrinsics\n"
        "from imuedge.imu import constant_motion_trace\n"
        "trace = constant_motion_trace(0.05, gyro=(0.0, 0.2, 0.0))\n"
        "imu_to_kernel(**trace, intrinsics=pinhole_intrinsics(500.0, (64, 64)), kernel_size=15)\n"
        "print('sympy' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"
