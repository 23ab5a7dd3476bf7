"""imu_to_poses / imu_to_homographies: analytic motions, integration schemes, batching, bad input."""

from __future__ import annotations

import math

import pytest
import torch
from helpers import tolerance

from imuedge import imu_to_homographies, imu_to_poses, pinhole_intrinsics, project_points
from imuedge.geometry import _SCAN_BATCH, _block_prefix_products, _rate_integral, _rotations, skew
from imuedge.imu import constant_motion_trace

FOCAL = 500.0
SIZE = (256, 256)


def _trace(duration=0.1, gyro=(0.0, 0.0, 0.0), accel=(0.0, 0.0, 0.0), dtype=torch.float32, device="cpu", **kw):
    return constant_motion_trace(duration, gyro=gyro, accel=accel, dtype=dtype, device=device, **kw)


def _intrinsics(dtype=torch.float32, device="cpu", batch_size=1):
    return pinhole_intrinsics(FOCAL, SIZE, batch_size=batch_size, dtype=dtype, device=device)


def test_shapes_and_identity_first_pose(device, dtype):
    trace = _trace(gyro=(0.3, -0.2, 0.1), accel=(0.5, 0.2, -0.1), dtype=dtype, device=device, batch_size=2)
    h = imu_to_homographies(**trace, intrinsics=_intrinsics(dtype, device, 2), num_poses=7)
    assert h.shape == (2, 7, 3, 3) and h.dtype == dtype and h.device.type == device.type
    eye = torch.eye(3, dtype=dtype, device=device).expand(2, 3, 3)
    torch.testing.assert_close(h[:, 0], eye, atol=tolerance(dtype), rtol=0)


def test_yaw_pans_right_and_moves_content_left(device, dtype):
    rate, duration = 0.4, 0.05
    trace = _trace(duration, gyro=(0.0, rate, 0.0), dtype=dtype, device=device)
    k = _intrinsics(dtype, device)
    h = imu_to_homographies(**trace, intrinsics=k, num_poses=11)
    path = project_points(h, k[:, :2, 2])[0]
    times = torch.linspace(0, duration, 11, dtype=torch.float64)
    expected_x = k[0, 0, 2].item() - FOCAL * torch.tan(rate * times)
    torch.testing.assert_close(path[:, 0].double().cpu(), expected_x, atol=2e-3, rtol=0)
    # The row stays put up to rounding (float32: ~2e-5 px on some CPUs, above assert_close's float64 default).
    centre_row = torch.full((11,), k[0, 1, 2].item(), dtype=torch.float64)
    torch.testing.assert_close(path[:, 1].double().cpu(), centre_row, atol=tolerance(dtype), rtol=0)


def test_pitch_moves_content_down():
    # Positive rate about +x (x right, y down, z forward) tilts the camera up: content moves down.
    trace = _trace(0.05, gyro=(0.3, 0.0, 0.0))
    k = _intrinsics()
    end = project_points(imu_to_homographies(**trace, intrinsics=k), k[:, :2, 2])[0, -1]
    assert end[1].item() == pytest.approx(k[0, 1, 2].item() + FOCAL * math.tan(0.3 * 0.05), abs=2e-3)


def test_roll_keeps_principal_point_and_turns_the_rest():
    rate, duration = 0.5, 0.1
    trace = _trace(duration, gyro=(0.0, 0.0, rate))
    k = _intrinsics()
    h = imu_to_homographies(**trace, intrinsics=k)
    centre = k[:, :2, 2]
    torch.testing.assert_close(project_points(h, centre)[0], centre.expand(30, 2), atol=1e-4, rtol=0)
    # A point 100 px right of the centre turns about it by -rate·T (content moves up).
    end = project_points(h, centre + torch.tensor([[100.0, 0.0]]))[0, -1] - centre[0]
    angle = rate * duration
    torch.testing.assert_close(end, torch.tensor([100 * math.cos(angle), -100 * math.sin(angle)]), atol=1e-3, rtol=0)


def test_linearly_varying_rate_is_integrated_exactly():
    # ω_y(t) = α t over the 200 Hz samples: the yaw angle at the close is α T² / 2 exactly.
    alpha, duration = 20.0, 0.1
    trace = _trace(duration, dtype=torch.float64)
    trace["gyro"][0, :, 1] = alpha * trace["timestamps"][0]
    rotation, _ = imu_to_poses(**trace, num_poses=5)
    yaw = torch.atan2(-rotation[0, -1, 0, 2], rotation[0, -1, 0, 0])  # R = Ry(-θ), R[0, 2] = -sin θ
    assert yaw.item() == pytest.approx(alpha * duration**2 / 2, rel=1e-9)


@pytest.mark.parametrize("depth", [1.0, 2.5])
def test_constant_acceleration_gives_a_line_of_predicted_length(depth):
    acc, duration = 2.0, 0.1
    trace = _trace(duration, accel=(acc, 0.0, 0.0), dtype=torch.float64)
    k = _intrinsics(torch.float64)
    h = imu_to_homographies(**trace, intrinsics=k, depth=depth, num_poses=21)
    path = project_points(h, k[:, :2, 2])[0] - k[0, :2, 2]
    times = torch.linspace(0, duration, 21, dtype=torch.float64)
    torch.testing.assert_close(path[:, 0], -FOCAL * acc * times**2 / (2 * depth), atol=1e-9, rtol=0)
    torch.testing.assert_close(path[:, 1], torch.zeros(21, dtype=torch.float64), atol=1e-12, rtol=0)


def test_depth_tensor_per_item_matches_floats():
    trace = _trace(0.1, accel=(1.0, -0.5, 0.2), batch_size=2, dtype=torch.float64)
    k = _intrinsics(torch.float64, batch_size=2)
    both = imu_to_homographies(**trace, intrinsics=k, depth=torch.tensor([1.0, 3.0], dtype=torch.float64))
    for item, depth in enumerate((1.0, 3.0)):
        single = {name: value[item : item + 1] for name, value in trace.items()}
        alone = imu_to_homographies(**single, intrinsics=k[:1], depth=depth)
        torch.testing.assert_close(both[item : item + 1], alone)


def test_exp_and_first_order_agree_to_second_order():
    gaps = []
    for scale in (1.0, 0.5, 0.25):
        trace = _trace(0.1, gyro=(0.8 * scale, -0.6 * scale, 0.4 * scale), dtype=torch.float64)
        exact, _ = imu_to_poses(**trace, integration="exp", substeps=1)
        first, _ = imu_to_poses(**trace, integration="first_order", substeps=1)
        gaps.append((exact - first).abs().max().item())
        eye = torch.eye(3, dtype=torch.float64)
        torch.testing.assert_close(exact[0, -1] @ exact[0, -1].T, eye, atol=1e-12, rtol=0)
    # Halving the rates quarters the gap: the schemes differ at O(θ²).
    assert 3.5 < gaps[0] / gaps[1] < 4.5 and 3.5 < gaps[1] / gaps[2] < 4.5
    assert gaps[0] < 0.1**2


def test_first_order_has_the_corrected_skew_sign():
    # Eq. (4) prints -dθx at entry (3, 2), making I + [dθ]× symmetric for a pitch; it must be +dθx.
    trace = _trace(0.05, gyro=(1.0, 0.0, 0.0), dtype=torch.float64)
    first, _ = imu_to_poses(**trace, integration="first_order", num_poses=2, substeps=1)
    a = 0.05
    update = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, -a], [0.0, a, 1.0]], dtype=torch.float64)
    torch.testing.assert_close(first[0, -1], update.T)  # R = Qᵀ with Q = I + [dθ]×


def test_batch_with_different_exposures_matches_items_alone():
    trace = _trace(0.2, gyro=(0.3, -0.4, 0.2), accel=(0.3, 0.1, 0.0), batch_size=3, dtype=torch.float64)
    trace["gyro"] = trace["gyro"] + 0.2 * torch.randn_like(trace["gyro"])
    trace["exposure"] = torch.tensor([[0.0, 0.2], [0.05, 0.1], [0.01, 0.03]], dtype=torch.float64)
    k = _intrinsics(torch.float64, batch_size=3)
    batched = imu_to_homographies(**trace, intrinsics=k)
    for item in range(3):
        single = {name: value[item : item + 1] for name, value in trace.items()}
        torch.testing.assert_close(batched[item : item + 1], imu_to_homographies(**single, intrinsics=k[:1]))


def test_large_clock_values_keep_precision():
    trace = _trace(0.05, gyro=(0.0, 0.4, 0.0))
    shifted = dict(trace, timestamps=trace["timestamps"] + 1.0e5, exposure=trace["exposure"] + 1.0e5)
    k = _intrinsics()
    torch.testing.assert_close(
        imu_to_homographies(**shifted, intrinsics=k), imu_to_homographies(**trace, intrinsics=k), atol=1e-5, rtol=0
    )


def _poses_by_matrix_exp(timestamps, gyro, accel, exposure, num_poses, substeps=8):
    """The poses as they were computed first: matrix_exp of every increment, products in order, every
    substep's orientation in full applied to the acceleration held at its nearest sample."""
    steps = (num_poses - 1) * substeps
    times = timestamps - exposure[:, :1]
    grid = (exposure[:, 1:] - exposure[:, :1]) * torch.linspace(0, 1, steps + 1, dtype=gyro.dtype)
    angle = _rate_integral(times, gyro, grid).transpose(1, 2)
    factors = torch.linalg.matrix_exp(skew(angle[:, 1:] - angle[:, :-1]))
    orientation = [torch.eye(3, dtype=gyro.dtype).expand(gyro.shape[0], 3, 3)]
    for j in range(steps):
        orientation.append(orientation[-1] @ factors[:, j])
    orientation = torch.stack(orientation, dim=1)
    nearest = (grid[..., None] - times[:, None, :]).abs().argmin(-1)  # ties: the earlier sample, as the library
    accel_world = (orientation @ torch.gather(accel, 1, nearest[..., None].expand(-1, -1, 3))[..., None])[..., 0]
    dt = (grid[:, 1] - grid[:, 0])[:, None, None]
    velocity = torch.cat((0 * accel_world[:, :1], 0.5 * (accel_world[:, 1:] + accel_world[:, :-1]) * dt), 1).cumsum(1)
    position = torch.cat((0 * velocity[:, :1], 0.5 * (velocity[:, 1:] + velocity[:, :-1]) * dt), 1).cumsum(1)
    rotation = orientation[:, ::substeps].transpose(-1, -2)
    return rotation, -(rotation @ position[:, ::substeps, :, None])[..., 0]


@pytest.mark.parametrize("substeps", [1, 3, 8])
def test_poses_equal_the_matrix_exponential_route_in_float64(substeps):
    # Random shake and acceleration with a zero-rate stretch (zero increments), float64: closed-form
    # exponentials, blocked products and the block-wise rotated acceleration give the poses of
    # matrix_exp, sequential products and every orientation in full, to rounding.
    torch.manual_seed(substeps)
    trace = constant_motion_trace(0.1, batch_size=3, dtype=torch.float64)
    trace["gyro"] = 0.5 * torch.randn(trace["gyro"].shape, dtype=torch.float64)
    trace["gyro"][0] = 0.0
    trace["accel"] = 2.0 * torch.randn(trace["accel"].shape, dtype=torch.float64)
    trace["exposure"] = torch.tensor([[0.0, 0.03], [0.01, 0.09], [0.0, 0.1]], dtype=torch.float64)
    rotation, translation = imu_to_poses(**trace, num_poses=30, substeps=substeps)
    expected_rotation, expected_translation = _poses_by_matrix_exp(**trace, num_poses=30, substeps=substeps)
    torch.testing.assert_close(rotation, expected_rotation, rtol=0, atol=1e-13)
    assert float(expected_translation.abs().max()) > 1e-4  # the acceleration moves the camera
    torch.testing.assert_close(translation, expected_translation, rtol=0, atol=1e-15)
    torch.testing.assert_close(rotation[0], torch.eye(3, dtype=torch.float64).expand(30, 3, 3), rtol=0, atol=0)


@pytest.mark.parametrize("batch", [2, _SCAN_BATCH + 1])  # the scan over blocks, and the loop
@pytest.mark.parametrize(("block", "blocks"), [(1, 5), (3, 1), (3, 4), (8, 29), (1, 300)])
def test_blocked_prefix_products_equal_the_sequential_ones_in_float64(block, blocks, batch):
    torch.manual_seed(block * blocks)
    factors = torch.linalg.matrix_exp(skew(0.3 * torch.randn(batch, block * blocks, 3, dtype=torch.float64)))
    expected = [factors[:, 0]]
    for j in range(1, block * blocks):
        expected.append(expected[-1] @ factors[:, j])
    expected = torch.stack(expected, dim=1)
    within, leading = _block_prefix_products(factors.view(batch, blocks, block, 3, 3).permute(2, 0, 1, 3, 4))
    assert within.shape == (block, batch, blocks, 3, 3) and leading.shape == (batch, blocks + 1, 3, 3)
    prefixes = (leading[:, :-1, None] @ within.permute(1, 2, 0, 3, 4)).reshape(batch, block * blocks, 3, 3)
    torch.testing.assert_close(prefixes, expected, rtol=0, atol=1e-13)
    torch.testing.assert_close(leading[:, 1:], expected[:, block - 1 :: block], rtol=0, atol=1e-13)
    eye = torch.eye(3, dtype=torch.float64).expand(batch, 3, 3)
    torch.testing.assert_close(leading[:, 0], eye, rtol=0, atol=0)


def test_rotations_equal_the_matrix_exponential_with_its_gradient_in_float64():
    # Angles from 1e-12 rad (the Taylor branch) through the switch at θ² = √eps to 5 rad, and 0 itself.
    torch.manual_seed(0)
    vectors = torch.randn(400, 3, dtype=torch.float64) * torch.logspace(-12, 0.7, 400, dtype=torch.float64)[:, None]
    vectors = torch.cat((vectors, torch.zeros(1, 3, dtype=torch.float64))).requires_grad_()
    weights = torch.randn(401, 3, 3, dtype=torch.float64)
    rotations = _rotations(*vectors.unbind(-1))
    expected = torch.linalg.matrix_exp(skew(vectors))
    torch.testing.assert_close(rotations, expected, rtol=0, atol=1e-14)
    (gradient,) = torch.autograd.grad((rotations * weights).sum(), vectors)
    (expected_gradient,) = torch.autograd.grad((expected * weights).sum(), vectors)
    assert torch.isfinite(gradient).all()
    torch.testing.assert_close(gradient, expected_gradient, rtol=0, atol=1e-12)
    first_order = _rotations(*vectors.detach().unbind(-1), exact=False)
    torch.testing.assert_close(first_order, torch.eye(3, dtype=torch.float64) + skew(vectors.detach()), rtol=0, atol=0)


@pytest.mark.parametrize("scale", [0.0, 1e-5, 1.0])
def test_rotations_gradcheck_at_zero_small_and_large_angles(scale):
    vectors = (scale * torch.randn(6, 3, dtype=torch.float64)).requires_grad_()
    assert torch.autograd.gradcheck(lambda v: _rotations(*v.unbind(-1)), (vectors,))


def test_gradcheck_wrt_gyro_and_accel():
    trace = _trace(0.05, gyro=(0.2, 0.3, 0.1), accel=(0.5, 0.1, 0.2), dtype=torch.float64, rate_hz=100)
    k = _intrinsics(torch.float64)

    def fn(gyro, accel):
        return imu_to_homographies(trace["timestamps"], gyro, accel, k, trace["exposure"], num_poses=4, substeps=2)

    gyro = trace["gyro"].clone().requires_grad_()
    accel = trace["accel"].clone().requires_grad_()
    assert torch.autograd.gradcheck(fn, (gyro, accel))


def _good():
    trace = _trace(0.1, gyro=(0.1, 0.1, 0.1))
    return dict(trace, intrinsics=_intrinsics())


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        (lambda a: a["gyro"].__setitem__((0, 3, 1), float("nan")), ValueError, "gyro must be finite"),
        (lambda a: a["accel"].__setitem__((0, 2, 0), float("inf")), ValueError, "accel must be finite"),
        (lambda a: a["timestamps"].__setitem__((0, 5), 0.0), ValueError, "timestamps must be strictly increasing"),
        (
            lambda a: a.__setitem__("exposure", torch.tensor([[0.0, 5.0]], dtype=torch.float64)),
            ValueError,
            "not covered",
        ),
        (
            lambda a: a.__setitem__("exposure", torch.tensor([[0.05, 0.01]], dtype=torch.float64)),
            ValueError,
            "open < close",
        ),
        (lambda a: a.__setitem__("gyro", a["gyro"][..., :2]), ValueError, "gyro must have shape"),
        (lambda a: a.__setitem__("accel", a["accel"][:, :-1]), ValueError, "one sample per timestamp"),
        (lambda a: a.__setitem__("accel", a["accel"].double()), TypeError, "accel has dtype"),
        (lambda a: a.__setitem__("intrinsics", a["intrinsics"].double()), TypeError, "intrinsics has dtype"),
        (lambda a: a.__setitem__("gyro", a["gyro"].long()), TypeError, "gyro must be a floating-point"),
        (lambda a: a.__setitem__("gyro", a["gyro"].tolist()), TypeError, "gyro must be a torch.Tensor"),
        (lambda a: a.__setitem__("depth", 0.0), ValueError, "depth must be"),
        (lambda a: a.__setitem__("depth", torch.tensor([-1.0])), ValueError, "depth must be > 0"),
        (lambda a: a.__setitem__("depth", "far"), TypeError, "depth must be a float"),
        (lambda a: a.__setitem__("num_poses", 1), ValueError, "num_poses must be >= 2"),
        (lambda a: a.__setitem__("integration", "euler"), ValueError, "integration must be one of"),
        (lambda a: a["intrinsics"].__setitem__((0, 2, 0), 1.0), ValueError, "last row"),
        (lambda a: a.__setitem__("exposure", torch.zeros(2, 2, dtype=torch.float64)), ValueError, "batch sizes"),
    ],
)
def test_bad_input_names_the_argument(change, error, match):
    args = _good()
    change(args)
    with pytest.raises(error, match=match):
        imu_to_homographies(**args)


def test_check_shape_matches_repeated_size_names():
    from imuedge._checks import check_shape

    check_shape("kernel", torch.zeros(2, 1, 5, 5), ("B", 1, "k", "k"))
    with pytest.raises(ValueError, match=r"kernel must have shape \(B, 1, k, k\), got \(2, 1, 5, 3\)"):
        check_shape("kernel", torch.zeros(2, 1, 5, 3), ("B", 1, "k", "k"))
