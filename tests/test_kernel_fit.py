"""The gyro-seeded kernel fit (imuedge.kernel_fit): its operator, its projection, and what it recovers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from imuedge.blur import kernel_blur
from imuedge.data.deadleaves import dead_leaves
from imuedge.kernel_fit import _Convolution, fit_kernels, kernel_support, resample_kernel, strong_gradients
from imuedge.kernels import kernel_ncc
from imuedge.methods import make_restorer
from imuedge.real.deblur import carry_kernel_fit, fit_window

SIZE = 31


def arc(start: float, duration: float, gain: float = 1.0, size: int = SIZE) -> torch.Tensor:
    """The kernel of a curved motion seen from ``start`` for ``duration`` (the path's own time, 0–1
    its whole length), its speed × ``gain``: an offset moves the window, an exposure stretches
    it, a gyro gain scales the path. Centred on the window's mean position, as the gyro's are."""
    t = np.linspace(start, start + duration, 400)
    x, y = gain * 20 * (t - 0.5), gain * 6 * np.sin(2.5 * t)
    x, y = x - x.mean(), y - y.mean()
    kernel = torch.zeros(1, 1, size, size, dtype=torch.float64)
    for u, v in zip(x, y, strict=True):  # bilinear splats
        column, row = u + size // 2, v + size // 2
        c0, r0 = math.floor(column), math.floor(row)
        for dr, dc in ((0, 0), (0, 1), (1, 0), (1, 1)):
            weight = (1 - abs(column - c0 - dc)) * (1 - abs(row - r0 - dr))
            kernel[0, 0, r0 + dr, c0 + dc] += weight
    return kernel / kernel.sum()


@pytest.fixture(scope="module")
def scene() -> torch.Tensor:
    return torch.from_numpy(dead_leaves(224, np.random.default_rng(5), num_shapes=120)[0]).double()[None, None]


def _psnr(a: torch.Tensor, b: torch.Tensor) -> float:
    crop = (..., slice(SIZE, -SIZE), slice(SIZE, -SIZE))
    return float(10 * torch.log10(1 / (a[crop] - b[crop]).square().mean()))


def test_operator_is_the_convolution_and_its_adjoint():
    generator = torch.Generator().manual_seed(0)
    grads = torch.randn(2, 2, 40, 52, dtype=torch.float64, generator=generator)
    mask = (torch.rand(1, 1, 40, 52, generator=generator) > 0.3).double()
    kernel = torch.rand(2, 1, 11, 11, dtype=torch.float64, generator=generator)
    residual = torch.randn(2, 2, 40, 52, dtype=torch.float64, generator=generator)
    operator = _Convolution(grads, 11, mask)
    assert float((operator.forward(kernel) * residual).sum()) == pytest.approx(
        float((kernel * operator.adjoint(residual)).sum()), rel=1e-10
    )
    # Away from the borders, the true convolution of imuedge.kernel_blur.
    plain = _Convolution(grads, 11, torch.ones_like(mask))
    reference = torch.stack([kernel_blur(grads[i : i + 1], kernel[i : i + 1])[0] for i in range(2)])
    torch.testing.assert_close(plain.forward(kernel)[..., 6:-6, 6:-6], reference[..., 6:-6, 6:-6])


def test_strong_gradients_keep_the_asked_share():
    image = torch.rand(1, 1, 50, 50, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    kept = strong_gradients(image, 0.1)
    assert int(kept.abs().sum(1).gt(0).sum()) == 250
    with pytest.raises(ValueError, match="keep"):
        strong_gradients(image, 0.0)


@pytest.mark.parametrize(
    "error, prior, share",
    [
        ("gain 0.8", arc(0.2, 0.6, gain=0.8), 0.3),
        ("gain 1.2", arc(0.2, 0.6, gain=1.2), 0.5),
        ("exposure 0.75", arc(0.2, 0.45), 0.12),
        ("exposure 1.25", arc(0.2, 0.75), 0.2),
    ],
)
def test_fit_recovers_a_known_kernel_error(scene, error, prior, share):
    # The blur of the path's window [0.2, 0.8]; the gyro kernel errs by a gain or an exposure. (An
    # offset of a fifth of the window is not recovered: 29.1 -> 28.6 dB; the offset search's job.)
    true = arc(0.2, 0.6)
    noise = 0.003 * torch.randn(scene.shape, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    blurred = kernel_blur(scene, true) + noise
    restore = make_restorer("hl", {"lam": 2000}, max_kernel=SIZE)
    fitted = fit_kernels(blurred, prior, restore)
    assert float(kernel_ncc(fitted, true)) > float(kernel_ncc(prior, true)) + 0.03, error
    with_prior, with_fit, with_true = (_psnr(restore(blurred, k), scene) for k in (prior, fitted, true))
    # This share of the way from the gyro kernel's deblur to the true kernel's (measured: 0.41, 0.68,
    # 0.19 and 0.31 of gaps of 6.4, 7.9, 7.5 and 10.5 dB).
    assert with_fit - with_prior > share * (with_true - with_prior), (error, with_prior, with_fit, with_true)


def test_fit_leaves_an_exact_kernel_where_it_is(scene):
    true = arc(0.2, 0.6)
    noise = 0.003 * torch.randn(scene.shape, dtype=torch.float64, generator=torch.Generator().manual_seed(3))
    blurred = kernel_blur(scene, true) + noise
    restore = make_restorer("hl", {"lam": 2000}, max_kernel=SIZE)
    fitted = fit_kernels(blurred, true, restore)
    assert float(kernel_ncc(fitted, true)) > 0.9
    assert _psnr(restore(blurred, fitted), scene) > _psnr(restore(blurred, true), scene) - 0.3


def test_a_tile_without_edges_keeps_the_gyro_kernel():
    flat = torch.full((1, 1, 96, 96), 0.4, dtype=torch.float64)
    prior = arc(0.2, 0.6)
    fitted = fit_kernels(flat, prior, make_restorer("hl", {"lam": 2000}, max_kernel=SIZE), rounds=2)
    torch.testing.assert_close(fitted, prior)


def test_support_grows_by_reach():
    prior = torch.zeros(1, 1, 9, 9, dtype=torch.float64)
    prior[0, 0, 4, 4] = 1
    support = kernel_support(prior, 2)
    assert int(support.sum()) == 25 and bool(support[0, 0, 2:7, 2:7].all())


def test_resample_kernel_draws_the_same_blur_finer():
    line = torch.zeros(1, 1, 11, 11, dtype=torch.float64)
    line[0, 0, 5, 3:8] = 0.2  # 5 px long, centred
    finer = resample_kernel(line, 2.0, 21)
    assert float(finer.sum()) == pytest.approx(1.0)
    columns = torch.arange(21, dtype=torch.float64)
    mean = float((finer[0, 0].sum(0) * columns).sum())
    spread = float((finer[0, 0].sum(0) * (columns - mean) ** 2).sum()) ** 0.5
    assert mean == pytest.approx(10.0)
    # A 5-px box has spread √2 (its 5 points); twice as fine, about twice that (bilinear adds a little).
    assert 2 * math.sqrt(2) < spread < 2 * math.sqrt(2) * 1.15
    assert float(finer[0, 0, :9].abs().sum() + finer[0, 0, 12:].abs().sum()) < 1e-12


def test_carry_kernel_fit_keeps_an_unchanged_kernel_and_moves_a_changed_one():
    native = torch.zeros(1, 1, 1, 21, 21, dtype=torch.float64)
    native[..., 10, 6:15] = 1 / 9
    gyro = torch.zeros(1, 1, 1, 11, 11, dtype=torch.float64)
    gyro[..., 5, 3:8] = 0.2
    torch.testing.assert_close(carry_kernel_fit(native, gyro, gyro, 2.0), native)
    moved = gyro.roll(2, dims=-1)  # the fit moved the blur 2 working px right: 4 at twice the size
    carried = carry_kernel_fit(native, gyro, moved, 2.0)
    assert float(carried.sum()) == pytest.approx(1.0) and float(carried.min()) >= 0
    columns = torch.arange(21, dtype=torch.float64)
    assert float((carried[0, 0, 0].sum(0) * columns).sum()) > 11.5


def test_fit_refuses_bad_input():
    with pytest.raises(ValueError, match="blurred"):
        fit_kernels(torch.rand(3, 3, dtype=torch.float64), arc(0.2, 0.6), make_restorer("wiener"))
    with pytest.raises(ValueError, match="rounds"):
        fit_kernels(torch.rand(1, 1, 64, 64, dtype=torch.float64), arc(0.2, 0.6), make_restorer("wiener"), rounds=-1)


def test_halve_kernel_keeps_the_centre_and_halves_the_spread():
    from imuedge.kernel_fit import halve_kernel

    for size in (135, 137):  # the centre on an even and on an odd index
        line = torch.zeros(1, 1, size, size, dtype=torch.float64)
        line[0, 0, size // 2, size // 2 - 30 : size // 2 + 31] = 1 / 61
        coarse = halve_kernel(line)
        columns = torch.arange(coarse.shape[-1], dtype=torch.float64)
        profile = coarse[0, 0].sum(0)
        mean = float((profile * columns).sum())
        spread = float((profile * (columns - mean) ** 2).sum()) ** 0.5
        assert coarse.shape[-1] % 2 == 1 and mean == pytest.approx(coarse.shape[-1] // 2)
        assert spread == pytest.approx(((61**2 - 1) / 12) ** 0.5 / 2, rel=0.01)
        assert float(coarse.sum()) == pytest.approx(1.0)


def test_a_large_kernel_is_fitted_at_half_the_size_and_kept_without_edges():
    # A support over COARSE_FIT_ABOVE goes through the half-size fit: no edges, no change.
    from imuedge.real.deblur import COARSE_FIT_ABOVE, fit_frame_kernels

    size = COARSE_FIT_ABOVE + 10
    kernels = torch.zeros(1, 2, 1, size, size, dtype=torch.float64)
    kernels[..., size // 2, size // 2 - 20 : size // 2 + 21] = 1 / 41
    flat = torch.full((1, 3, 200, 300), 0.5, dtype=torch.float64)
    fitted = fit_frame_kernels(flat, kernels, make_restorer("wiener", {"nsr": 0.01}), rounds=1)
    torch.testing.assert_close(fitted, kernels)


def test_fit_window_holds_the_kernels_with_room_and_no_more_than_their_support():
    kernels = torch.zeros(1, 2, 1, 41, 41, dtype=torch.float64)
    kernels[0, 0, 0, 20, 16:25] = 1 / 9  # a 9-px line about the centre
    kernels[0, 1, 0, 20, 20] = 1
    # reach 4 from the centre, room ceil(0.4 x 9) = 4 on each side
    assert fit_window(kernels) == 2 * (4 + 4) + 1
    kernels[0, 1, 0, 3, 20] = 0.5  # a tile's kernel reaching 17 px from the centre
    assert fit_window(kernels) == 41
