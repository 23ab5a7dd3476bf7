"""FFT tools and the eq. (9) f-step: OTF centring, FFT convolution, optimality, limits, boundaries, bad input."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F
from helpers import textured_image, tolerance
from scipy.fft import next_fast_len

import imuedge.deconv.fft as fft_module
from imuedge import imu_to_kernel, kernel_blur, pinhole_intrinsics
from imuedge.deconv import FFTDeconv, edgetaper, fft_convolve, fft_deconv, framelet_filters, fstep_plan, kernel_to_otf
from imuedge.imu import constant_motion_trace

pytestmark = pytest.mark.usefixtures("one_thread")


def _psnr(a: torch.Tensor, b: torch.Tensor) -> float:
    return 10 * math.log10(1.0 / (a - b).pow(2).mean().item())


def _skewed_kernel(dtype=torch.float64, device="cpu") -> torch.Tensor:
    """A 5 × 5 asymmetric kernel whose spectrum stays ≥ 0.2 in modulus: well conditioned."""
    kernel = torch.zeros(1, 1, 5, 5, dtype=dtype, device=device)
    kernel[0, 0, 2, 2], kernel[0, 0, 2, 3], kernel[0, 0, 1, 2] = 0.6, 0.25, 0.15
    return kernel


def _motion_kernel(size: int = 15) -> torch.Tensor:
    trace = constant_motion_trace(0.05, gyro=(0.05, 0.2, 0.0), dtype=torch.float64)
    return imu_to_kernel(
        **trace, intrinsics=pinhole_intrinsics(500.0, (160, 160), dtype=torch.float64), kernel_size=size
    )


def _circular_filter(image: torch.Tensor, filters: torch.Tensor) -> torch.Tensor:
    """Correlate every channel with every filter on a periodic grid, by direct convolution."""
    radius = filters.shape[-1] // 2
    padded = F.pad(image, (radius,) * 4, mode="circular")
    return F.conv2d(padded, filters[:, None])


def test_otf_puts_the_kernel_centre_at_zero_offset(device, dtype):
    image = torch.rand(2, 3, 12, 10, dtype=dtype, device=device)
    kernel = torch.rand(2, 1, 5, 5, dtype=dtype, device=device)
    via_otf = torch.fft.irfft2(torch.fft.rfft2(image) * kernel_to_otf(kernel, (12, 10)), s=(12, 10))
    direct = kernel_blur(image, kernel, border_type="circular")
    torch.testing.assert_close(via_otf, direct, atol=tolerance(dtype) * 10, rtol=0)


def test_otf_of_centred_delta_is_one_and_off_centre_delta_shifts():
    delta = torch.zeros(1, 1, 5, 5, dtype=torch.float64)
    delta[0, 0, 2, 2] = 1.0
    torch.testing.assert_close(kernel_to_otf(delta, (8, 9)), torch.ones(1, 1, 8, 5, dtype=torch.complex128))
    shifted = torch.zeros_like(delta)
    shifted[0, 0, 2, 4] = 1.0  # offset (+2, 0): g = f ⊛ k moves the content right by 2
    image = torch.rand(1, 1, 8, 9, dtype=torch.float64)
    moved = torch.fft.irfft2(torch.fft.rfft2(image) * kernel_to_otf(shifted, (8, 9)), s=(8, 9))
    torch.testing.assert_close(moved, torch.roll(image, 2, dims=-1))


@pytest.mark.parametrize("border_type", ["replicate", "reflect", "circular"])
def test_fft_convolve_equals_kernel_blur(border_type, dtype):
    image = torch.rand(3, 1, 20, 17, dtype=dtype)
    kernel = torch.rand(3, 1, 7, 7, dtype=dtype)
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    torch.testing.assert_close(
        fft_convolve(image, kernel, border_type), kernel_blur(image, kernel, border_type), atol=tolerance(dtype), rtol=0
    )


def test_f_step_recovers_the_image_as_lambda_goes_to_zero(dtype):
    sharp = textured_image(64, seed=1, dtype=dtype)
    kernel = _skewed_kernel(dtype)
    assert kernel_to_otf(kernel, (64, 64)).abs().min().item() > 0.19  # well conditioned
    blurred = kernel_blur(sharp, kernel, border_type="circular")
    psnr = _psnr(fft_deconv(blurred, kernel, lam=1e-8, boundary="circular"), sharp)
    assert psnr > 50.0
    # A finite λ with z = 0 pulls the high frequencies towards 0: the same solve is far worse.
    assert _psnr(fft_deconv(blurred, kernel, lam=1.0, boundary="circular"), sharp) < psnr - 20


def _objective(f, g, kernel, u, z, lam, filters):
    """Eq. (9) on a periodic grid, with every convolution done directly (not by the FFT)."""
    data = (kernel_blur(f, kernel, border_type="circular") - (g - u)).square().sum()
    weights = lam / filters.abs().sum(dim=(-2, -1))
    prior = (_circular_filter(f - z, filters).square().sum(dim=(0, 2, 3)) * weights).sum()
    return data + prior


@pytest.mark.parametrize("seed", [0, 1])
def test_f_step_solution_has_zero_gradient_of_its_objective(seed):
    gen = torch.Generator().manual_seed(seed)
    shape = (2, 1, 24, 20)
    g, u, z = (torch.rand(shape, generator=gen, dtype=torch.float64) for _ in range(3))
    kernel = torch.rand(2, 1, 7, 7, generator=gen, dtype=torch.float64)
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    filters = framelet_filters(include_lowpass=False, dtype=torch.float64)
    lam = 0.05
    solution = fft_deconv(g, kernel, u, z, lam, boundary="circular")

    def gradient(f):
        f = f.clone().requires_grad_(True)
        _objective(f, g, kernel, u, z, lam, filters).backward()
        return f.grad

    at_solution = gradient(solution).abs().max().item()
    away = gradient(solution + 0.01 * torch.randn(shape, generator=gen, dtype=torch.float64)).abs().max().item()
    assert at_solution < 1e-10
    assert away > 1e-4  # the check can fail: off the minimiser the gradient is not small


def test_f_step_tends_to_z_as_lambda_grows():
    gen = torch.Generator().manual_seed(3)
    g, u, z = (torch.rand(1, 1, 32, 32, generator=gen, dtype=torch.float64) for _ in range(3))
    kernel = _skewed_kernel()
    # The high-pass prior leaves the mean to the data term: give z the mean of g − u.
    z_matched = z - z.mean() + (g - u).mean()
    f = fft_deconv(g, kernel, u, z_matched, lam=1e10, boundary="circular")
    torch.testing.assert_close(f, z_matched, atol=1e-6, rtol=0)
    # With padding the mean is that of the padded data: f − z is still a constant.
    f = fft_deconv(g, kernel, u, z, lam=1e10, boundary="taper")
    assert (f - z).std().item() < 1e-6
    offset = fft_deconv(g, kernel, u, z, lam=1e10, boundary="circular") - z
    torch.testing.assert_close(offset, torch.full_like(z, ((g - u).mean() - z.mean()).item()), atol=1e-6, rtol=0)


def test_default_filters_are_the_eight_framelets_and_u_z_none_mean_zero():
    g = torch.rand(1, 1, 24, 24, dtype=torch.float64)
    kernel = _skewed_kernel()
    filters = framelet_filters(include_lowpass=False, dtype=torch.float64)
    zero = torch.zeros_like(g)
    torch.testing.assert_close(fft_deconv(g, kernel, lam=0.1), fft_deconv(g, kernel, zero, zero, 0.1, filters))


def test_per_item_lambda_tensor_matches_separate_solves_and_is_differentiable():
    g = torch.rand(2, 1, 20, 20, dtype=torch.float64)
    kernel = _skewed_kernel().expand(2, 1, 5, 5)
    z = torch.rand_like(g)
    lam = torch.tensor([0.01, 0.3], dtype=torch.float64, requires_grad=True)
    both = fft_deconv(g, kernel, z=z, lam=lam)
    for i in range(2):
        single = fft_deconv(g[i : i + 1], kernel[i : i + 1], z=z[i : i + 1], lam=float(lam.detach()[i]))
        torch.testing.assert_close(both[i : i + 1], single)
    both.sum().backward()
    assert lam.grad is not None and bool((lam.grad != 0).all())


def test_edgetaper_keeps_the_interior_and_makes_the_image_periodic():
    image = textured_image(64, seed=2, dtype=torch.float64)
    image[..., :, -8:] = 1.0  # a hard mismatch between the left and right borders
    kernel = _motion_kernel(15)
    tapered = edgetaper(image, kernel)
    inner = (..., slice(16, -16), slice(16, -16))
    torch.testing.assert_close(tapered[inner], image[inner])
    # On the border the taper weight is 0: the pixel is the circular blur of the previous pass.
    jump_before = (image[..., :, 0] - image[..., :, -1]).abs().mean()
    jump_after = (tapered[..., :, 0] - tapered[..., :, -1]).abs().mean()
    assert jump_after < 0.3 * jump_before


def _boundary_errors(boundary: str) -> tuple[float, float]:
    """RMSE against the sharp crop: in a 15 px border band, and in the interior."""
    scene = textured_image(160, seed=3, dtype=torch.float64)
    kernel = _motion_kernel(15)
    window = (..., slice(32, 128), slice(32, 128))  # a crop of a larger blurred scene: not periodic
    blurred, sharp = kernel_blur(scene, kernel)[window], scene[window]
    error = fft_deconv(blurred, kernel, lam=0.005, boundary=boundary) - sharp
    band = torch.ones_like(error, dtype=torch.bool)
    band[..., 15:-15, 15:-15] = False
    return error[band].square().mean().sqrt().item(), error[~band].square().mean().sqrt().item()


def test_padding_and_edgetaper_reduce_the_boundary_error_of_circular_deconvolution():
    circular_band, circular_inner = _boundary_errors("circular")
    pad_band, _ = _boundary_errors("pad")
    taper_band, taper_inner = _boundary_errors("taper")
    # Measured: band RMSE 0.137 (circular), 0.048 (pad), 0.037 (pad + taper).
    assert taper_band < 0.4 * circular_band
    assert taper_band < 0.9 * pad_band
    assert taper_inner < circular_inner  # the wrap-around ringing reaches the interior too


def test_padded_solve_accepts_a_kernel_larger_than_the_image():
    sharp = textured_image(12, seed=6, dtype=torch.float64)
    kernel = _motion_kernel(15)
    blurred = kernel_blur(sharp, kernel, border_type="replicate")
    out = fft_deconv(blurred, kernel, lam=0.005)
    assert out.shape == sharp.shape and bool(torch.isfinite(out).all())
    with pytest.raises(ValueError, match="^kernel of size"):
        fft_deconv(blurred, kernel, lam=0.005, boundary="circular")


def test_module_equals_functional():
    g, z = torch.rand(2, 1, 20, 20), torch.rand(2, 1, 20, 20)
    kernel = torch.full((1, 1, 3, 3), 1 / 9)
    module = FFTDeconv(lam=0.2, boundary="pad", padding=4)
    torch.testing.assert_close(module(g, kernel, z=z), fft_deconv(g, kernel, z=z, lam=0.2, boundary="pad", padding=4))
    assert "boundary='pad'" in repr(module)


def test_f_step_gradcheck():
    gen = torch.Generator().manual_seed(0)
    g, u, z = (torch.rand(1, 1, 10, 9, generator=gen, dtype=torch.float64, requires_grad=True) for _ in range(3))
    kernel = torch.rand(1, 1, 3, 3, generator=gen, dtype=torch.float64)
    kernel = (kernel / kernel.sum()).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda *a: fft_deconv(*a, lam=0.1, boundary="taper", padding=3), (g, kernel, u, z))


def test_runs_on_device_and_dtype(device, dtype):
    g = torch.rand(2, 1, 24, 24, dtype=dtype, device=device)
    kernel = torch.full((2, 1, 5, 5), 1 / 25, dtype=dtype, device=device)
    out = fft_deconv(g, kernel, z=g, lam=0.5)
    assert out.shape == g.shape and out.dtype == dtype and out.device.type == device.type
    assert bool(torch.isfinite(out).all())


@pytest.mark.parametrize(
    ("kwargs", "error", "pattern"),
    [
        ({"kernel": torch.full((1, 1, 4, 4), 1 / 16)}, ValueError, "^kernel must have odd"),
        ({"kernel": torch.full((1, 1, 3, 5), 1 / 15)}, ValueError, "^kernel must have shape"),
        ({"kernel": torch.full((3, 1, 3, 3), 1 / 9)}, ValueError, "^kernel must have batch size"),
        ({"kernel": torch.full((1, 1, 3, 3), 1 / 9, dtype=torch.float64)}, TypeError, "^kernel has dtype"),
        ({"lam": 0.0}, ValueError, "^lam must be finite and > 0"),
        ({"lam": float("inf")}, ValueError, "^lam must be finite"),
        ({"lam": "big"}, TypeError, "^lam must be a float"),
        ({"lam": torch.tensor([-1.0])}, ValueError, "^lam must be > 0"),
        ({"lam": torch.ones(3)}, ValueError, "^lam must hold 1 or 2"),
        ({"u": torch.zeros(2, 1, 16, 15)}, ValueError, "^u must have shape"),
        ({"z": torch.zeros(2, 1, 16, 16).long()}, TypeError, "^z must be a floating-point"),
        ({"boundary": "wrap"}, ValueError, r"^boundary must be one of \['taper', 'pad', 'circular'\]"),
        ({"padding": 0}, ValueError, "^padding must be >= 1"),
        ({"filters": torch.ones(3, 3)}, ValueError, "^filters must have shape"),
        ({"g": torch.zeros(16, 16)}, ValueError, "^g must have shape"),
    ],
)
def test_bad_input_names_the_argument(kwargs, error, pattern):
    args = {"g": torch.rand(2, 1, 16, 16), "kernel": torch.full((1, 1, 3, 3), 1 / 9), "lam": 0.1}
    args.update(kwargs)
    with pytest.raises(error, match=pattern):
        fft_deconv(**args)


def test_bad_input_of_the_helpers():
    with pytest.raises(ValueError, match="^kernel of size"):
        kernel_to_otf(torch.ones(1, 1, 5, 5), (4, 8))
    with pytest.raises(ValueError, match="^image of size"):
        edgetaper(torch.rand(1, 1, 5, 5), torch.full((1, 1, 5, 5), 1 / 25))
    with pytest.raises(ValueError, match="^border_type must be one of"):
        fft_convolve(torch.rand(1, 1, 8, 8), torch.full((1, 1, 3, 3), 1 / 9), "zeros")
    with pytest.raises(ValueError, match="^lam must be a float > 0"):
        FFTDeconv(lam=-1.0)


@pytest.mark.parametrize("boundary", ["taper", "pad", "circular"])
def test_shared_plan_gives_the_solve_of_its_own_spectra_in_float64(boundary):
    torch.manual_seed(0)
    g, u, z = (torch.rand(2, 1, 20, 24, dtype=torch.float64) for _ in range(3))
    kernel = torch.rand(2, 1, 5, 5, dtype=torch.float64)
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    plan = fstep_plan(g, kernel, boundary=boundary, padding=6)
    for lam in (0.005, 0.5, torch.tensor([0.1, 2.0], dtype=torch.float64)):
        alone = fft_deconv(g, kernel, u, z, lam, boundary=boundary, padding=6)
        torch.testing.assert_close(fft_deconv(g, kernel, u, z, lam, plan=plan), alone, atol=1e-12, rtol=0)


def test_fast_fft_pads_to_a_fast_size_and_changes_little():
    torch.manual_seed(0)
    sharp = torch.rand(1, 1, 61, 83, dtype=torch.float64)
    kernel = torch.zeros(1, 1, 7, 7, dtype=torch.float64)
    kernel[0, 0, 3, :4] = 0.25
    blurred = kernel_blur(sharp, kernel, border_type="replicate")
    plan = fstep_plan(blurred, kernel, padding=7, fast_fft=True)
    rows, cols = next_fast_len(75, real=True), next_fast_len(97, real=True)
    assert plan.otf.shape[-2:] == ((cols, rows // 2 + 1) if plan.transposed else (rows, cols // 2 + 1))
    exact = fft_deconv(blurred, kernel, lam=0.01, padding=7)
    fast = fft_deconv(blurred, kernel, lam=0.01, padding=7, fast_fft=True)
    inner = (..., slice(10, -10), slice(10, -10))
    error = lambda estimate: (estimate - sharp)[inner].square().mean().sqrt()  # noqa: E731
    assert (fast - exact)[inner].abs().max() < 0.05 and abs(error(fast) / error(exact) - 1) < 0.05
    assert (fast - exact).abs().max() > 0  # 75 = 3 × 5², 97 is prime: it did pad
    # A grid that is already a fast size (128 + 2 × 64 = 256) is solved exactly as before.
    g = torch.rand(1, 1, 128, 128, dtype=torch.float64)
    torch.testing.assert_close(
        fft_deconv(g, kernel, lam=0.1, padding=64, fast_fft=True),
        fft_deconv(g, kernel, lam=0.1, padding=64),
        atol=0,
        rtol=0,
    )


@pytest.mark.parametrize("fast_fft", [False, True])
@pytest.mark.parametrize("boundary", ["taper", "pad", "circular"])
def test_the_transposed_grid_gives_the_same_solve_and_blur_in_float64(monkeypatch, boundary, fast_fft):
    # An asymmetric kernel on a non-square grid with prime sides: solved transposed (the layout that
    # transposed_is_faster may pick), the f-step, its plan and the FFT blur are the same to rounding.
    torch.manual_seed(1)
    g, u, z = (torch.rand(2, 1, 23, 37, dtype=torch.float64) for _ in range(3))
    kernel = torch.rand(2, 1, 5, 5, dtype=torch.float64)
    kernel[..., :2, :] = 0  # no symmetry between rows and columns
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    lam = torch.tensor([0.05, 0.7], dtype=torch.float64)
    results = {}
    for transposed in (False, True):
        monkeypatch.setattr(fft_module, "transposed_is_faster", lambda size, reference, t=transposed: t)
        plan = fstep_plan(g, kernel, boundary=boundary, padding=6, fast_fft=fast_fft)
        assert plan.transposed is transposed
        solve = fft_deconv(g, kernel, u, z, lam, plan=plan)
        assert solve.stride(-1) == 1 and solve.shape == g.shape  # back in the image's layout
        blurs = [fft_convolve(g, kernel, border) for border in ("replicate", "circular")]
        results[transposed] = (solve, *blurs)
    for natural, flipped in zip(results[False], results[True], strict=True):
        torch.testing.assert_close(flipped, natural, atol=1e-12, rtol=0)
    torch.testing.assert_close(results[False][1], kernel_blur(g, kernel, "replicate"), atol=1e-12, rtol=0)


def test_a_one_pixel_kernel_scales_the_image():
    image = torch.rand(2, 1, 9, 13, dtype=torch.float64)
    for border in ("replicate", "reflect", "circular"):
        torch.testing.assert_close(
            fft_convolve(image, torch.full((1, 1, 1, 1), 0.5, dtype=torch.float64), border),
            0.5 * image,
            atol=1e-15,
            rtol=0,
        )


def test_the_layout_is_timed_once_for_non_square_cpu_grids_and_only_when_asked():
    image = torch.rand(1, 1, 8, 8)
    fft_module._time_layouts.cache_clear()
    assert not fft_module.transposed_is_faster((398, 493), image)  # off by default: reproducible runs
    with fft_module.timed_fft_layouts():
        assert not fft_module.transposed_is_faster((398, 398), image)  # square: nothing to choose
        assert fft_module._time_layouts.cache_info().currsize == 0  # neither was timed
        choice = fft_module.transposed_is_faster((398, 493), image)  # 2 x 199 by 17 x 29: timed once
        assert isinstance(choice, bool) and fft_module._time_layouts.cache_info().currsize == 1
        assert fft_module.transposed_is_faster((398, 493), image) is choice  # cached, not timed again
        assert fft_module._time_layouts.cache_info().hits == 1
        state = torch.get_rng_state()
        fft_module.transposed_is_faster((97, 61), image)  # timing leaves the global random stream alone
        assert torch.equal(torch.get_rng_state(), state)
        with fft_module.timed_fft_layouts(False):
            assert not fft_module.transposed_is_faster((398, 493), image)
    assert not fft_module.transposed_is_faster((398, 493), image)


def test_a_plan_for_other_images_is_refused():
    g, kernel = torch.rand(1, 1, 16, 16), torch.full((1, 1, 3, 3), 1 / 9)
    plan = fstep_plan(g, kernel)
    with pytest.raises(ValueError, match=r"^plan was made for images of size \(16, 16\), got g of size \(16, 20\)"):
        fft_deconv(torch.rand(1, 1, 16, 20), kernel, plan=plan)
    with pytest.raises(ValueError, match="^plan was made for torch.float32"):
        fft_deconv(g.double(), kernel.double(), plan=plan)
    with pytest.raises(ValueError, match="^padding must be >= 1"):
        fstep_plan(g, kernel, padding=0)
