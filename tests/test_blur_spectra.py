"""The blur score's core (imuedge.blur_spectra): the residual blur of a frame against its own kernels."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from imuedge import kernel_blur
from imuedge.baselines import wiener_deconv
from imuedge.blur_spectra import blur_consistency, residual_blur
from imuedge.data.deadleaves import dead_leaves


def _motion_kernels(rows: int, cols: int, size: int = 21) -> torch.Tensor:
    # A diagonal streak, the same in every tile, as (rows, cols, 1, k, k).
    kernel = torch.zeros(size, size, dtype=torch.float64)
    for step in range(size - 6):
        kernel[3 + step, 3 + (step * 2) // 3] = 1.0
    kernel = kernel / kernel.sum()
    return kernel.expand(rows, cols, 1, size, size).clone()


@pytest.fixture(scope="module")
def frames():
    sharp = torch.from_numpy(dead_leaves(192, np.random.default_rng(3))[0]).double()[None, None]
    kernels = _motion_kernels(2, 2)
    kernel = kernels[0, 0][None]
    blurred = kernel_blur(sharp, kernel, border_type="circular")
    return sharp, kernels, kernel, blurred


def test_residual_blur_separates_blurred_from_exactly_deblurred_frames(frames):
    sharp, kernels, kernel, blurred = frames
    score = {name: residual_blur(image, kernels, 96) for name, image in (("sharp", sharp), ("blurred", blurred))}
    # Exact deblur: the circular blur inverted with a tiny noise-to-signal ratio.
    exact = wiener_deconv(blurred, kernel, nsr=1e-8, boundary="circular")
    assert torch.allclose(exact, sharp, atol=1e-3)
    score["exact"] = residual_blur(exact, kernels, 96)
    # A partial deblur (a strong regulariser leaves the kernel's zeros unfilled) lies between.
    score["partial"] = residual_blur(wiener_deconv(blurred, kernel, nsr=0.05, boundary="circular"), kernels, 96)
    assert score["blurred"].shape == (2, 2) and score["blurred"].dtype == torch.float64
    assert (score["blurred"] > 0.5).all()
    assert score["exact"].abs().max() < 0.2 and score["sharp"].abs().max() < 0.2
    assert (score["exact"] < score["partial"]).all() and (score["partial"] < score["blurred"]).all()


def test_residual_blur_is_the_blur_consistency_of_the_tiles_at_the_tile_centres(frames):
    _, kernels, kernel, blurred = frames
    # A 2 × 2 tiling of 192²: centres at 47.5 and 143.5, so 96² tiles are the four quadrants.
    quadrants = blurred.unfold(2, 96, 96).unfold(3, 96, 96).reshape(4, 1, 96, 96)
    expected = blur_consistency(quadrants, kernel.expand(4, 1, -1, -1))
    assert torch.allclose(residual_blur(blurred, kernels, 96).flatten(), expected)


@pytest.mark.parametrize(
    ("image", "kernels", "tile", "message"),
    [
        (torch.rand(1, 3, 64, 64), torch.rand(1, 1, 1, 9, 9), 32, r"one grey frame \(1, 1, H, W\)"),
        (torch.rand(1, 1, 64, 64), torch.rand(1, 1, 9, 9), 32, r"kernels must be \(rows, cols, 1, k, k\)"),
        (torch.rand(1, 1, 64, 64), torch.rand(1, 1, 1, 9, 9), 80, r"tile_size \(80\) must not exceed"),
        (torch.rand(1, 1, 64, 64), torch.rand(1, 1, 1, 41, 41), 32, "tile_size"),
    ],
)
def test_residual_blur_bad_input(image, kernels, tile, message):
    with pytest.raises(ValueError, match=message):
        residual_blur(image, kernels, tile)
