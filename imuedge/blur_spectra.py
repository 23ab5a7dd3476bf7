"""How well a blur kernel explains the blur of an image, from the image's tiles alone.

The core that the synthetic delay (:mod:`imuedge.delay`) and the real photos' time offset and gyro
scale (:mod:`imuedge.real.time_offset`) both stand on, and the residual-blur score of a deblurred
frame (:func:`residual_blur`).

Score. A blurred tile's power spectrum is the sharp tile's times the kernel's,
``|G|² = |F|² |K|²``, and natural images have spectra that depend (on average) on the radius
only. So after removing the mean over each frequency ring, ``log |G|²`` keeps the anisotropic
part of ``log |K|²``: the stripes and zeros of a motion blur. :func:`blur_consistency` is the
correlation of the two ring-whitened log spectra over a mid-frequency band (Hann-windowed tiles),
near 0 for an unrelated kernel and larger the better the kernel explains the blur.

Residual blur. The same correlation on a *deblurred* frame says how much of its kernel's signature
is left: about the blurred frame's value when nothing was removed, near 0 after an exact deblur
(and below 0 when a deconvolution overshoots and imprints the kernel's inverse).
"""

from __future__ import annotations

import dataclasses

import torch
from torch.nn import functional as F

from imuedge._checks import check_image, check_int
from imuedge.deconv.fft import spectral_power


def tile_centres(height: int, width: int, rows: int, cols: int) -> torch.Tensor:
    """``(rows, cols, 2)`` pixel centres ``(x, y)`` of a regular ``rows × cols`` tiling."""
    check_int("rows", rows, 1)
    check_int("cols", cols, 1)
    ys = (torch.arange(rows, dtype=torch.float64) + 0.5) * height / rows - 0.5
    xs = (torch.arange(cols, dtype=torch.float64) + 0.5) * width / cols - 0.5
    grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack((grid_x, grid_y), dim=-1)


def square_tiles(image: torch.Tensor, centres: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Square crops of side ``size`` around each centre ``(..., 2)`` (x, y), shifted inside the frame.

    Returns the tiles ``(N, C, size, size)`` of ``image (1, C, H, W)`` and the pixel centres
    ``(N, 2)`` they actually have (a tile moved inside the frame has its own centre).
    """
    height, width = image.shape[-2:]
    crops, actual = [], []
    for x, y in centres.reshape(-1, 2).tolist():
        top = int(min(max(round(y) - size // 2, 0), height - size))
        left = int(min(max(round(x) - size // 2, 0), width - size))
        crops.append(image[..., top : top + size, left : left + size])
        actual.append((left + (size - 1) / 2, top + (size - 1) / 2))
    return torch.cat(crops, dim=0), torch.tensor(actual, dtype=torch.float64)


def _ring_whiten(values: torch.Tensor, rings: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    # Subtract the mean of each frequency ring (over the masked band), per item: (N, R) → (N, M).
    selected, ring = values[:, mask], rings[mask]
    count = torch.bincount(ring).clamp_min(1).to(values.dtype)
    sums = torch.zeros(values.shape[0], count.numel(), dtype=values.dtype).index_add_(1, ring, selected)
    return selected - (sums / count)[:, ring]


@dataclasses.dataclass(frozen=True)
class TileSpectra:
    """Ring-whitened log power spectra of blurred tiles, over a frequency band (see :func:`tile_spectra`).

    They do not depend on the kernels, so a search over kernels computes them once.
    """

    whitened: torch.Tensor  # (N, M): the band's frequencies
    size: int
    rings: torch.Tensor
    mask: torch.Tensor


def tile_spectra(tiles: torch.Tensor, band: tuple[float, float] = (0.04, 0.3)) -> TileSpectra:
    """The Hann-windowed, ring-whitened log power spectra of grey tiles ``(N, 1, S, S)`` in ``band``."""
    check_image("tiles", tiles)
    size = tiles.shape[-1]
    if tiles.shape[-2] != size or tiles.shape[1] != 1:
        raise ValueError(f"tiles must be square grey (N, 1, S, S), got {tuple(tiles.shape)}")
    dtype = torch.float64
    window = torch.hann_window(size, periodic=False, dtype=dtype)
    centred = tiles.to(dtype) - tiles.to(dtype).mean(dim=(-2, -1), keepdim=True)
    power = spectral_power(torch.fft.rfft2(centred * (window[:, None] * window[None, :])))
    log_g = (power + 1e-6 * power.mean(dim=(-2, -1), keepdim=True)).log().flatten(1)
    fy = torch.fft.fftfreq(size, dtype=dtype)[:, None]
    fx = torch.fft.rfftfreq(size, dtype=dtype)[None, :]
    radius = (fy.square() + fx.square()).sqrt().flatten()
    mask = (radius >= band[0]) & (radius <= band[1])
    rings = torch.round(radius * size).long()
    return TileSpectra(_ring_whiten(log_g, rings, mask), size, rings, mask)


def kernel_power(kernels: torch.Tensor, size: int) -> torch.Tensor:
    """``|K|²`` of kernels ``(..., k, k)`` on an ``size × size`` grid (half spectrum, float64).

    The power does not depend on where the kernel sits on the grid, so no centring roll is needed.
    """
    return spectral_power(torch.fft.rfft2(kernels.to(torch.float64), s=(size, size)))


def spectra_consistency(spectra: TileSpectra, kernels: torch.Tensor, eps: float = 1e-3) -> torch.Tensor:
    """:func:`blur_consistency` of tiles whose spectra are already computed."""
    if kernels.shape[-1] > spectra.size:
        raise ValueError(f"kernels ({kernels.shape[-1]} px) must not be larger than the tiles ({spectra.size} px)")
    log_k = (kernel_power(kernels, spectra.size) + eps).log().flatten(1)
    a, b = spectra.whitened, _ring_whiten(log_k, spectra.rings, spectra.mask)
    return F.cosine_similarity(a - a.mean(1, keepdim=True), b - b.mean(1, keepdim=True), dim=1)


def blur_consistency(
    tiles: torch.Tensor, kernels: torch.Tensor, band: tuple[float, float] = (0.04, 0.3), eps: float = 1e-3
) -> torch.Tensor:
    """How well each kernel explains the blur of its tile: correlation of ring-whitened log spectra.

    Args:
        tiles: ``(N, 1, S, S)`` grey blurred tiles.
        kernels: ``(N, 1, k, k)``, ``k ≤ S``.
        band: frequency band in cycles per pixel (radius), where blur stripes are visible and
            noise does not yet dominate.
        eps: floor of ``|K|²`` (its zeros would dominate the log).

    Returns:
        ``(N,)`` correlations in [−1, 1].
    """
    return spectra_consistency(tile_spectra(tiles, band), kernels, eps)


def residual_blur(
    image: torch.Tensor, kernels: torch.Tensor, tile_size: int, band: tuple[float, float] = (0.04, 0.3)
) -> torch.Tensor:
    """How much of its blur's signature a frame still holds, per tile (module docstring).

    :func:`blur_consistency` of square tiles of ``image`` around the centres of a ``rows × cols``
    tiling with each tile's kernel: the blurred frame scores high, an exactly deblurred one near 0.
    A number for "sharper" without ground truth: a deblur removes blur where it lowers the score.

    Args:
        image: ``(1, 1, H, W)`` grey frame (the blurred one, or a deblurred one), ``H, W ≥ tile_size``.
        kernels: ``(rows, cols, 1, k, k)`` kernels of the frame's blur at the tile centres
            (:func:`imuedge.real.rolling.tile_kernels`), ``k ≤ tile_size``.
        tile_size: side of each scored tile.
        band: frequency band of the score (cycles per pixel).

    Returns:
        ``(rows, cols)`` correlations in [−1, 1] (float64).

    Examples:
        >>> from imuedge import kernel_blur
        >>> sharp = torch.rand(1, 1, 96, 96).cumsum(-1).cumsum(-2)  # a 1/f²-like spectrum
        >>> sharp = sharp / sharp.max()
        >>> kernel = torch.zeros(1, 1, 1, 15, 15)
        >>> kernel[..., 7, :] = 1 / 15  # a horizontal motion blur
        >>> blurred = kernel_blur(sharp, kernel[0], border_type="circular")
        >>> residual_blur(blurred, kernel, 64).item() > 0.5 > abs(residual_blur(sharp, kernel, 64).item())
        True
    """
    check_image("image", image)
    if image.shape[:2] != (1, 1):
        raise ValueError(f"image must be one grey frame (1, 1, H, W), got {tuple(image.shape)}")
    if kernels.ndim != 5 or kernels.shape[2] != 1:
        raise ValueError(f"kernels must be (rows, cols, 1, k, k), got {tuple(kernels.shape)}")
    height, width = image.shape[-2:]
    check_int("tile_size", tile_size, kernels.shape[-1])
    if tile_size > min(height, width):
        raise ValueError(f"tile_size ({tile_size}) must not exceed the frame's sides ({height} × {width})")
    rows, cols = kernels.shape[:2]
    tiles, _ = square_tiles(image, tile_centres(height, width, rows, cols), tile_size)
    return blur_consistency(tiles, kernels.reshape(rows * cols, 1, *kernels.shape[-2:]), band).view(rows, cols)
