"""Echoes in a frame: how much of its edges repeat at a distance, the signature of blur, ghosts and ringing.

A sharp photo's gradients are sparse and uncorrelated a few pixels away from each other. A blur
spreads each edge along its path, a deconvolution with a kernel of the wrong length leaves copies
of it (ghost contours, dark copies on the other side when the kernel is too long), and ringing
repeats it with alternating sign: each puts gradient energy at a distance from every edge. So the
score is the autocorrelation of the frame's gradients (both directions, the frame smoothed by a
Gaussian of ``sigma`` px first so that pixel noise does not count as detail), normalised by its
value at zero lag, summed in absolute value over the lags between ``core`` and ``reach`` pixels:
lower is fewer echoes. It needs no kernel, so outputs of different kernels are compared on one
scale (the residual blur of :mod:`imuedge.blur_spectra` compares each output with its own kernel).

Checked where the truth is known (``experiments/real/echo_criterion.py``): on a twin of the MARS
capture (exact kernels at gyro scale 1.0) the default method's output scores lowest at 1.0 (0.85
and 1.15 score higher), and on the real MARS frame 5 it ranks the gyro scales 0.7 / 1.0 / 1.3 /
1.7 as a look does (1.3 best). With a Wiener filter instead of the hyper-Laplacian the twin's best
moved to 0.85: a filter's white noise lowers the normalised echoes, so score a regularised output.
"""

from __future__ import annotations

import math

import torch
from kornia.filters import gaussian_blur2d

from imuedge._checks import check_image, check_int
from imuedge.blur_spectra import square_tiles, tile_centres


def echo_score(images: torch.Tensor, reach: int, core: int = 3, sigma: float = 1.0) -> torch.Tensor:
    """How much of each image's gradient structure repeats between ``core`` and ``reach`` px (module docstring).

    Args:
        images: ``(N, 1, H, W)`` grey images, ``H, W > 2``.
        reach: the largest lag counted, pixels (about half the largest blur that could be present).
        core: lags up to this are an edge's own profile, not an echo.
        sigma: Gaussian smoothing before the gradients, pixels (0: none).

    Returns:
        ``(N,)`` float64 scores ≥ 0, invariant to the images' brightness and contrast.

    Examples:
        >>> edge = torch.zeros(1, 1, 64, 64); edge[..., 32:] = 1.0
        >>> ghost = edge.clone(); ghost[..., 40:] += 0.5  # the edge again, 8 px away
        >>> bool(echo_score(ghost, 12) > echo_score(edge, 12))
        True
    """
    check_image("images", images)
    check_int("reach", reach, core + 1)
    check_int("core", core, 0)
    x = images.to(torch.float64)
    if images.shape[1] != 1:
        raise ValueError(f"images must be grey (N, 1, H, W), got {tuple(images.shape)}")
    if not bool(torch.isfinite(images).all()):
        raise ValueError("images must be finite (a NaN or inf would make every lag NaN)")
    if sigma > 0:
        side = 2 * math.ceil(3 * sigma) + 1
        x = gaussian_blur2d(x, (side, side), (sigma, sigma), border_type="reflect")
    gradients = (x[..., 1:-1, 2:] - x[..., 1:-1, :-2], x[..., 2:, 1:-1] - x[..., :-2, 1:-1])
    height, width = gradients[0].shape[-2:]
    grid = (height + reach, width + reach)  # zero padding: no wrap-around between lags up to reach
    total = 0.0
    for gradient in gradients:
        centred = gradient - gradient.mean((-2, -1), keepdim=True)
        spectrum = torch.fft.rfft2(centred, s=grid)
        correlation = torch.fft.irfft2(spectrum.real.square() + spectrum.imag.square(), s=grid)
        total = total + torch.fft.fftshift(correlation, (-2, -1))
    cy, cx = grid[0] // 2, grid[1] // 2
    window = total[..., cy - reach : cy + reach + 1, cx - reach : cx + reach + 1]
    window = window / window[..., reach : reach + 1, reach : reach + 1].clamp_min(1e-30)
    lags = torch.arange(-reach, reach + 1, dtype=torch.float64)
    radius = (lags[:, None].square() + lags[None, :].square()).sqrt()
    ring = (radius > core) & (radius <= reach)
    return (window.abs() * ring).sum((-2, -1)).flatten()


def tile_echoes(image: torch.Tensor, reach: int, grid: tuple[int, int] = (3, 3), tile_size: int = 256) -> torch.Tensor:
    """:func:`echo_score` of square tiles of a grey frame ``(1, 1, H, W)`` around a ``rows × cols`` grid: ``(tiles,)``.

    Tiles are paired across candidates (the same crops of every output), so a search reads the
    difference tile by tile (:func:`imuedge.score_curve.read_score_curve`).
    """
    check_image("image", image)
    size = min(tile_size, *image.shape[-2:])
    tiles, _ = square_tiles(image, tile_centres(*image.shape[-2:], *grid), size)
    return echo_score(tiles, reach)
