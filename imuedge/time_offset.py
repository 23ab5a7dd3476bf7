"""Camera–IMU time-offset self-calibration from the blurred frames themselves.

Convention: ``camera_time = imu_time + time_offset`` (:mod:`imuedge.imu.io`). A wrong offset
integrates the wrong stretch of the gyroscope log, so the kernels it predicts have the wrong
shape: the offset is observable wherever the shake changes within a few exposures.

Score. A blurred tile's power spectrum is the sharp tile's times the kernel's,
``|G|² = |F|² |K|²``, and natural images have spectra that depend (on average) on the radius
only. So after removing the mean over each frequency ring, ``log |G|²`` keeps the anisotropic
part of ``log |K|²``: the stripes and zeros of a motion blur. :func:`blur_consistency` is the
correlation of the two ring-whitened log spectra over a mid-frequency band (Hann-windowed tiles),
near 0 for an unrelated kernel and larger the better the kernel explains the blur.
:func:`estimate_time_offset` averages it over the tiles and frames of a capture, searches a
coarse grid of offsets, refines around the best one on a grid five times finer and fits a
parabola through the best three points.

Uncertainty. The offset is only observable when the shake *changes*: under a constant rotation
rate every offset predicts the same kernels and the score is flat. The uncertainty is therefore
read off the score curve itself, by a bootstrap over the scored tiles (all frames): the standard
deviation of the best offset over 200 resamples. A flat curve gives an uncertainty as wide as the
search; a sharp peak one near the fine step (floored at a quarter of it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch
from torch.nn import functional as F

from imuedge._checks import check_image, check_int
from imuedge.imu.io import FrameTimes, IMULog, check_coverage, exposure_window
from imuedge.rolling import RotationTrack, tile_centres, tile_kernels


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
    power = torch.fft.rfft2(centred * (window[:, None] * window[None, :])).abs().square()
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
    return torch.fft.rfft2(kernels.to(torch.float64), s=(size, size)).abs().square()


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


@dataclasses.dataclass(frozen=True)
class OffsetEstimate:
    """Result of :func:`estimate_time_offset` (seconds)."""

    time_offset: float
    uncertainty: float
    frames: tuple[int, ...]
    per_frame: tuple[float, ...]
    offsets: tuple[float, ...]  # every offset scored, in search order
    scores: tuple[float, ...]  # their mean consistency

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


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


def _frame_scores(
    spectra: Sequence[TileSpectra],
    sizes: Sequence[tuple[int, int]],
    log: IMULog,
    frames: FrameTimes,
    indices: Sequence[int],
    intrinsics: torch.Tensor,
    offsets: Sequence[float],
    grid: tuple[int, int],
    kernel_size: int,
    tracks: dict[int, RotationTrack],
) -> np.ndarray:
    # (frames, tiles, offsets) consistency of every tile at every offset.
    scores = np.zeros((len(indices), grid[0] * grid[1], len(offsets)))
    for row, (frame_spectra, size, index) in enumerate(zip(spectra, sizes, indices, strict=True)):
        for column, offset in enumerate(offsets):
            kernels = tile_kernels(
                log, frames, index, intrinsics, size, grid, kernel_size, float(offset), track=tracks[index]
            )
            flat = kernels.reshape(-1, 1, kernel_size, kernel_size)
            scores[row, :, column] = spectra_consistency(frame_spectra, flat).numpy()
    return scores


def parabola_peak(offsets: np.ndarray, scores: np.ndarray) -> float:
    """The vertex of the parabola through the best score and its two neighbours (evenly spaced ``offsets``).

    The best grid point itself when it lies on the edge of the grid, a neighbour's score is not
    finite, or the three points do not bend down.
    """
    best = int(np.argmax(scores))
    if best == 0 or best == len(scores) - 1:
        return float(offsets[best])
    x, y = offsets[best - 1 : best + 2], scores[best - 1 : best + 2]
    denominator = y[0] - 2 * y[1] + y[2]
    if not np.isfinite(y).all() or denominator >= 0:  # a neighbour that was not scored (-inf) bends nothing
        return float(x[1])
    step = x[1] - x[0]
    return float(x[1] + 0.5 * step * (y[0] - y[2]) / denominator)


def estimate_time_offset(
    images: Sequence[torch.Tensor],
    log: IMULog,
    frames: FrameTimes,
    intrinsics: torch.Tensor,
    indices: Sequence[int] | None = None,
    search: tuple[float, float] = (-0.03, 0.03),
    step: float = 0.002,
    grid: tuple[int, int] = (3, 4),
    tile_size: int = 128,
    kernel_size: int = 65,
    bootstrap: int = 200,
) -> OffsetEstimate:
    """The camera–IMU time offset that makes the predicted kernels explain the frames' blur best.

    Args:
        images: grey blurred frames ``(1, 1, H, W)`` at the working scale of ``intrinsics``.
        log: gyroscope log in the camera frame.
        frames: timing of every frame of the capture (camera clock).
        intrinsics: ``(3, 3)`` at the working scale.
        indices: which frame of ``frames`` each image is (default ``0, 1, …``).
        search: ``(low, high)`` offsets to search, seconds.
        step: coarse grid step, seconds (the refinement uses ``step / 5``).
        grid: ``(rows, cols)`` of tiles per frame.
        tile_size: side of each scored tile (≥ ``kernel_size``).
        kernel_size: odd kernel support at the working scale.
        bootstrap: resamples of the tiles for the uncertainty (module docstring).

    Frames that leave the IMU log anywhere in the search range are left out; if none is left,
    ``ValueError`` says which range the log allows.
    """
    indices = list(range(len(images))) if indices is None else list(indices)
    if len(indices) != len(images) or not images:
        raise ValueError(f"indices must name one frame per image: {len(images)} image(s), {len(indices)} index(es)")
    low, high = search
    if not high > low or not step > 0:
        raise ValueError(f"search must be (low, high) with low < high and step > 0, got {search}, step {step}")
    check_int("tile_size", tile_size, kernel_size)
    usable, kept, tracks = [], [], {}
    for image, index in zip(images, indices, strict=True):
        check_image("images", image)
        lines = frames.lines(tuple(image.shape[-2:]))
        span = (
            exposure_window(frames, index, None, lines, high)[0],
            exposure_window(frames, index, None, lines, low)[1],
        )
        try:
            check_coverage(log, span, what=f"frame {index} over the offset search")
        except ValueError:
            continue
        usable.append(image)
        kept.append(index)
        tracks[index] = RotationTrack(log, span)
    if not usable:
        raise ValueError(
            f"no frame stays inside the IMU log {log.source} for every offset in {search} s; narrow the search"
        )
    # The tiles' spectra do not depend on the offset: once per frame for the whole search.
    sizes = [tuple(image.shape[-2:]) for image in usable]
    spectra = [tile_spectra(square_tiles(image, tile_centres(*size, *grid), tile_size)[0]) for image, size in
               zip(usable, sizes, strict=True)]  # fmt: skip
    common = (spectra, sizes, log, frames, kept, intrinsics)
    coarse = np.arange(low, high + 1e-12, step)
    coarse_scores = _frame_scores(*common, coarse, grid, kernel_size, tracks)
    best = coarse[int(np.argmax(coarse_scores.mean((0, 1))))]
    fine_step = step / 5
    fine = np.unique(np.clip(np.arange(best - step, best + step + 1e-12, fine_step), low, high))
    fine_scores = _frame_scores(*common, fine, grid, kernel_size, tracks)
    estimate = parabola_peak(fine, fine_scores.mean((0, 1)))
    per_frame = [parabola_peak(fine, fine_scores[i].mean(0)) for i in range(len(kept))]
    offsets = np.concatenate((coarse, fine))
    every = np.concatenate((coarse_scores, fine_scores), axis=2).reshape(-1, offsets.size)  # (tiles, offsets)
    order = np.argsort(offsets, kind="stable")
    rng = np.random.default_rng(0)
    resampled = every[rng.integers(0, every.shape[0], size=(bootstrap, every.shape[0]))].mean(1)[:, order]
    spread = float(np.std(offsets[order][np.argmax(resampled, axis=1)]))
    return OffsetEstimate(
        time_offset=estimate,
        uncertainty=max(spread, fine_step / 4),
        frames=tuple(kept),
        per_frame=tuple(per_frame),
        offsets=tuple(float(v) for v in offsets),
        scores=tuple(float(v) for v in every.mean(0)),
    )
