"""Classical baselines: Wiener and hyper-Laplacian deconvolution with the true kernel.

PSNR gain on an IMU-blurred image, the w-step against a brute-force search, the inverse-filter
limits, the HL objective, batching, modules and bad input.
"""

from __future__ import annotations

import math

import pytest
import torch
from helpers import textured_image

import imuedge.baselines.hl as hl_module
from imuedge import imu_to_kernel, kernel_blur, pinhole_intrinsics
from imuedge.baselines import (
    HyperLaplacianDeconv,
    WienerDeconv,
    hyper_laplacian_deconv,
    hyper_laplacian_prox,
    wiener_deconv,
)
from imuedge.imu import constant_motion_trace

pytestmark = pytest.mark.usefixtures("one_thread")


def _psnr(a: torch.Tensor, b: torch.Tensor) -> float:
    return 10 * math.log10(1.0 / (a - b).pow(2).mean().item())


def _imu_kernel(gyro=(0.1, 0.25, 0.0), dtype=torch.float64, device="cpu", size: int = 17) -> torch.Tensor:
    """A motion kernel of a constant rotation over 50 ms, seen by a 500 px focal length camera."""
    trace = constant_motion_trace(0.05, gyro=gyro, dtype=dtype, device=device)
    intrinsics = pinhole_intrinsics(500.0, (128, 128), dtype=dtype, device=device)
    return imu_to_kernel(**trace, intrinsics=intrinsics, kernel_size=size)


def _skewed_kernel(dtype=torch.float64) -> torch.Tensor:
    """A 5 × 5 asymmetric kernel whose spectrum stays ≥ 0.2 in modulus: well conditioned."""
    kernel = torch.zeros(1, 1, 5, 5, dtype=dtype)
    kernel[0, 0, 2, 2], kernel[0, 0, 2, 3], kernel[0, 0, 1, 2] = 0.6, 0.25, 0.15
    return kernel


def test_hl_and_wiener_improve_psnr_over_the_blurred_input(device, dtype):
    # 128 × 128 textured image, IMU kernel (about 13 px long), replicate-border blur, noise σ = 0.01.
    # Measured (CPU, float32 ≈ float64 within 0.06 dB): blurred 16.34 dB, Wiener (nsr 1e-2) 24.93 dB,
    # HL (λ 2000, α 2/3) 29.29 dB.
    sharp = textured_image(128, dtype=dtype, device=device)
    kernel = _imu_kernel(dtype=dtype, device=device)
    gen = torch.Generator().manual_seed(1)
    noise = 0.01 * torch.randn(sharp.shape, generator=gen, dtype=torch.float64)
    blurred = kernel_blur(sharp, kernel, "replicate") + noise.to(dtype=dtype, device=device)
    base = _psnr(blurred, sharp)
    wiener = _psnr(wiener_deconv(blurred, kernel), sharp)
    hl = _psnr(hyper_laplacian_deconv(blurred, kernel), sharp)
    assert base < 17.0
    assert wiener > base + 7.0
    assert hl > base + 11.0
    assert hl > wiener + 3.0


def _scalar_cost(w: torch.Tensor, v: torch.Tensor, beta: float, alpha: float) -> torch.Tensor:
    return w.abs().pow(alpha) + 0.5 * beta * (w - v).square()


@pytest.mark.parametrize("alpha", [2 / 3, 0.5, 0.8, 1.0])
@pytest.mark.parametrize("beta", [1.0, 8.0, 181.0])
def test_w_step_is_the_minimiser_of_its_scalar_objective(alpha, beta):
    # Brute force: the cost of every v on a grid of w with step 1e-4.
    v = torch.linspace(-3.0, 3.0, 301, dtype=torch.float64)
    grid = torch.linspace(-3.1, 3.1, 62001, dtype=torch.float64)
    costs = _scalar_cost(grid[None, :], v[:, None], beta, alpha)
    best, where = costs.min(dim=1)
    grid_argmin = grid[where]
    w = hyper_laplacian_prox(v, beta, alpha)
    cost = _scalar_cost(w, v, beta, alpha)
    # Never worse than the grid (which is within ~β·step² of the true minimum) ...
    assert bool((cost <= best + 1e-12).all())
    # ... and at the grid's argmin, unless the two minima (0 and the root) tie at the threshold.
    tie = (cost - _scalar_cost(grid_argmin, v, beta, alpha)).abs() < 1e-7
    assert bool(((w - grid_argmin).abs() <= 2e-4).logical_or(tie).all())
    assert bool((w == 0).any()) and bool((w != 0).any())  # both regimes are exercised


@pytest.mark.parametrize("beta", [1.0, 22.6, 181.0])
def test_w_step_for_two_thirds_is_accurate_in_float32_and_matches_newton(beta):
    v = torch.linspace(-1.0, 1.0, 2001, dtype=torch.float64)
    exact = hyper_laplacian_prox(v, beta)
    single = hyper_laplacian_prox(v.float(), beta).double()
    assert bool((_scalar_cost(single, v, beta, 2 / 3) <= _scalar_cost(exact, v, beta, 2 / 3) + 1e-6).all())
    newton = hl_module._prox_newton(v, beta, 2 / 3)
    far = (_scalar_cost(exact, v, beta, 2 / 3) - 0.5 * beta * v.square()).abs() > 1e-9  # off the threshold
    torch.testing.assert_close(newton[far], exact[far], atol=1e-10, rtol=0)


def test_wiener_with_vanishing_nsr_inverts_circular_blur():
    sharp = textured_image(64, dtype=torch.float64)
    kernel = _skewed_kernel()
    blurred = kernel_blur(sharp, kernel, "circular")
    out = wiener_deconv(blurred, kernel, nsr=1e-12, boundary="circular")
    torch.testing.assert_close(out, sharp, atol=1e-9, rtol=0)
    # The regularised filter does not invert: the limit above is the nsr → 0 one.
    assert (wiener_deconv(blurred, kernel, nsr=1e-1, boundary="circular") - sharp).abs().max() > 1e-2


def test_hl_with_a_huge_data_weight_inverts_circular_blur():
    # λ → ∞ leaves only the data term in the f-step: the inverse filter.
    sharp = textured_image(64, dtype=torch.float64)
    kernel = _skewed_kernel()
    blurred = kernel_blur(sharp, kernel, "circular")
    out = hyper_laplacian_deconv(blurred, kernel, lam=1e14, boundary="circular")
    torch.testing.assert_close(out, sharp, atol=1e-8, rtol=0)


def test_hl_lowers_its_objective_below_the_input_and_wiener():
    # Periodic case, so the objective is exactly the one the splitting approximates.
    sharp = textured_image(64, dtype=torch.float64)
    kernel = _imu_kernel()
    gen = torch.Generator().manual_seed(2)
    blurred = kernel_blur(sharp, kernel, "circular") + 0.01 * torch.randn(sharp.shape, generator=gen, dtype=sharp.dtype)
    lam, alpha = 2e3, 2 / 3

    def objective(f: torch.Tensor) -> float:
        residual = kernel_blur(f, kernel, "circular") - blurred
        gx, gy = f.roll(-1, -1) - f, f.roll(-1, -2) - f
        return (0.5 * lam * residual.square().sum() + gx.abs().pow(alpha).sum() + gy.abs().pow(alpha).sum()).item()

    # Measured: blurred 61176, Wiener 1616, sharp 1237, HL 1154, longer schedule 1076.
    hl = objective(hyper_laplacian_deconv(blurred, kernel, lam, alpha, boundary="circular"))
    assert hl < 0.5 * objective(blurred)
    assert hl < objective(sharp)
    assert hl < objective(wiener_deconv(blurred, kernel, boundary="circular"))
    # A longer schedule goes further down.
    longer = hyper_laplacian_deconv(blurred, kernel, lam, alpha, beta_max=2**12, inner_iters=2, boundary="circular")
    assert objective(longer) < hl


def test_hl_with_clipped_pixels_as_lower_bounds_lowers_its_one_sided_objective():
    # A highlight whose blur clips at 1: there the data says "at least 1". With those pixels given,
    # HL minimises the one-sided objective better than HL that takes the clipped values as exact,
    # and its reblur comes nearer to the bound; with no pixel clipped it is plain HL.
    gen = torch.Generator().manual_seed(0)
    sharp = torch.full((1, 1, 64, 64), 0.4, dtype=torch.float64)
    sharp[..., 10:50, 20:24] = 0.15
    sharp[..., 30:33, 40:43] = 8.0
    kernel = torch.zeros(1, 1, 15, 15, dtype=torch.float64)
    kernel[0, 0, 7, 1:14] = 1 / 13
    noise = 0.003 * torch.randn(sharp.shape, generator=gen, dtype=sharp.dtype)
    blurred = (kernel_blur(sharp, kernel, "circular") + noise).clamp(0, 1)
    clipped = blurred >= 0.999
    assert 20 < int(clipped.sum()) < 100

    def objective(f: torch.Tensor) -> float:
        residual = kernel_blur(f, kernel, "circular") - blurred
        residual = torch.where(clipped, (-residual).clamp_min(0), residual)
        gx, gy = f.roll(-1, -1) - f, f.roll(-1, -2) - f
        return (1e3 * residual.square().sum() + gx.abs().pow(2 / 3).sum() + gy.abs().pow(2 / 3).sum()).item()

    exact = hyper_laplacian_deconv(blurred, kernel, boundary="circular", inner_iters=2)
    bound = hyper_laplacian_deconv(blurred, kernel, boundary="circular", inner_iters=2, clipped=clipped)
    # Measured: 523 against 462; the worst shortfall below the bound 0.064 against 0.036.
    assert objective(bound) < 0.95 * objective(exact)
    shortfall = {
        name: float((blurred - kernel_blur(f, kernel, "circular"))[clipped].max())
        for name, f in (("exact", exact), ("bound", bound))
    }
    assert shortfall["bound"] < 0.8 * shortfall["exact"]
    none = hyper_laplacian_deconv(blurred, kernel, boundary="circular", clipped=torch.zeros_like(clipped))
    torch.testing.assert_close(none, hyper_laplacian_deconv(blurred, kernel, boundary="circular"))


@pytest.mark.parametrize("boundary", ["taper", "pad", "circular"])
def test_batched_items_equal_items_alone(boundary):
    images = torch.cat([textured_image(48, seed=s, dtype=torch.float64) for s in (0, 1)]).expand(2, 2, 48, 48)
    images = images * torch.tensor([1.0, 0.7], dtype=torch.float64).reshape(1, 2, 1, 1)
    kernels = torch.cat([_imu_kernel(), _imu_kernel(gyro=(-0.2, 0.1, 0.3))])
    blurred = kernel_blur(images, kernels, "replicate")
    lams, nsrs = torch.tensor([2e3, 500.0], dtype=torch.float64), torch.tensor([1e-2, 3e-3], dtype=torch.float64)
    hl = hyper_laplacian_deconv(blurred, kernels, lams, boundary=boundary)
    wiener = wiener_deconv(blurred, kernels, nsrs, boundary=boundary)
    for i in range(2):
        item, kernel = blurred[i : i + 1], kernels[i : i + 1]
        alone = hyper_laplacian_deconv(item, kernel, float(lams[i]), boundary=boundary)
        torch.testing.assert_close(hl[i : i + 1], alone, atol=1e-10, rtol=0)
        alone = wiener_deconv(item, kernel, float(nsrs[i]), boundary=boundary)
        torch.testing.assert_close(wiener[i : i + 1], alone, atol=1e-10, rtol=0)
    # One kernel broadcasts over the batch.
    shared = hyper_laplacian_deconv(blurred, kernels[:1], boundary=boundary)
    torch.testing.assert_close(shared[1:], hyper_laplacian_deconv(blurred[1:], kernels[:1], boundary=boundary))


def test_modules_match_the_functions():
    blurred = textured_image(40, dtype=torch.float64)
    kernel = _skewed_kernel()
    hl = HyperLaplacianDeconv(lam=800.0, alpha=0.5, beta_max=64.0, inner_iters=2, boundary="pad")
    torch.testing.assert_close(
        hl(blurred, kernel),
        hyper_laplacian_deconv(blurred, kernel, 800.0, 0.5, beta_max=64.0, inner_iters=2, boundary="pad"),
        atol=0,
        rtol=0,
    )
    wiener = WienerDeconv(nsr=3e-3, boundary="circular")
    torch.testing.assert_close(
        wiener(blurred, kernel), wiener_deconv(blurred, kernel, 3e-3, "circular"), atol=0, rtol=0
    )
    assert "nsr=0.003" in repr(wiener) and "alpha=0.5" in repr(hl)


_IMAGE = torch.rand(2, 1, 24, 24)
_KERNEL = torch.full((1, 1, 3, 3), 1 / 9)

_BAD = [
    (wiener_deconv, (_IMAGE[0], _KERNEL), {}, ValueError, "blurred"),
    (wiener_deconv, (_IMAGE.to(torch.int64), _KERNEL), {}, TypeError, "blurred"),
    (wiener_deconv, (_IMAGE, torch.full((1, 1, 4, 4), 1 / 16)), {}, ValueError, "kernel"),
    (wiener_deconv, (_IMAGE, torch.full((3, 1, 3, 3), 1 / 9)), {}, ValueError, "kernel"),
    (wiener_deconv, (_IMAGE, _KERNEL.double()), {}, TypeError, "kernel"),
    (wiener_deconv, (_IMAGE, _KERNEL), {"nsr": 0.0}, ValueError, "nsr"),
    (wiener_deconv, (_IMAGE, _KERNEL), {"nsr": "0.1"}, TypeError, "nsr"),
    (wiener_deconv, (_IMAGE, _KERNEL), {"nsr": torch.ones(3)}, ValueError, "nsr"),
    (wiener_deconv, (_IMAGE, _KERNEL), {"nsr": torch.tensor([0.1, -0.1])}, ValueError, "nsr"),
    (wiener_deconv, (_IMAGE, _KERNEL), {"boundary": "wrap"}, ValueError, "boundary"),
    (hyper_laplacian_deconv, (_IMAGE[0], _KERNEL), {}, ValueError, "blurred"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL[0]), {}, ValueError, "kernel"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"lam": -1.0}, ValueError, "lam"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"lam": torch.ones(3)}, ValueError, "lam"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"alpha": 1.5}, ValueError, "alpha"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"alpha": 0.0}, ValueError, "alpha"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"alpha": None}, TypeError, "alpha"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"beta_init": 0.0}, ValueError, "beta_init"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"beta_rate": 1.0}, ValueError, "beta_rate"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"beta_max": 0.5}, ValueError, "beta_max"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"inner_iters": 0}, ValueError, "inner_iters"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"inner_iters": 1.0}, TypeError, "inner_iters"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"boundary": "same"}, ValueError, "boundary"),
    (hyper_laplacian_deconv, (_IMAGE, _KERNEL), {"clipped": _IMAGE[..., :12, :] > 0.5}, ValueError, "clipped"),
    (hyper_laplacian_prox, (torch.arange(3), 1.0), {}, TypeError, "v"),
    (hyper_laplacian_prox, (torch.rand(3), 0.0), {}, ValueError, "beta"),
    (hyper_laplacian_prox, (torch.rand(3), 1.0), {"alpha": 2.0}, ValueError, "alpha"),
    (WienerDeconv, (), {"nsr": -1.0}, ValueError, "nsr"),
    (WienerDeconv, (), {"boundary": "x"}, ValueError, "boundary"),
    (HyperLaplacianDeconv, (), {"lam": 0.0}, ValueError, "lam"),
    (HyperLaplacianDeconv, (), {"alpha": 2.0}, ValueError, "alpha"),
    (HyperLaplacianDeconv, (), {"inner_iters": 0}, ValueError, "inner_iters"),
]


@pytest.mark.parametrize(("fn", "args", "kwargs", "error", "name"), _BAD, ids=lambda x: getattr(x, "__name__", None))
def test_bad_input_errors_name_the_argument(fn, args, kwargs, error, name):
    with pytest.raises(error, match=rf"^{name}\b"):
        fn(*args, **kwargs)
