"""Deblurring one real frame: a restorer per method, the gyro's tile kernels, tiles blended without seams."""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F
from kornia.color import rgb_to_ycbcr, ycbcr_to_rgb

from imuedge.imu.io import IMULog
from imuedge.kernel_fit import fit_kernels, halve_kernel, kernel_support, resample_kernel
from imuedge.kernels import KernelSupportError
from imuedge.real.echoes import echo_score
from imuedge.real.rolling import (
    RotationTrack,
    blend_tiles,
    frame_span,
    line_poses,
    map_tile_kernels,
    rectify_lines,
    tile_kernels,
)


def deblur_frame(
    image: torch.Tensor,
    kernels: torch.Tensor,
    restore: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    chroma_restore: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
    margin: int | None = None,
    clipped: torch.Tensor | None = None,
) -> torch.Tensor:
    """Deblur an RGB frame ``(1, 3, H, W)`` tile by tile, every tile with its own kernel.

    ``restore`` deblurs the luminance (Y of YCbCr); the two colour-difference channels, which
    carry little detail, go through ``chroma_restore`` (``None``: ``restore``, channel by channel).
    A learned method thus runs once per tile instead of three times, with a Wiener filter on the
    chroma.

    Args:
        image: ``(1, 3, H, W)`` in [0, 1].
        kernels: ``(rows, cols, 1, k, k)``.
        restore: ``(B, 1, h, w), (B, 1, k, k) → (B, 1, h, w)`` (:func:`imuedge.methods.make_restorer`);
            the tiles of one crop size come as one batch.
        chroma_restore: ``(B, 2, h, w), (B, 1, k, k) → (B, 2, h, w)``: both colour differences of
            each tile with its kernel, e.g. a Wiener restorer (which filters channels alike, so each
            tile's kernel spectrum and taper are computed once for the two).
        margin: context pixels around each tile; ``None`` = ``k // 2 + 16``.
        clipped: ``(1, 1, H, W)`` bool, the clipped pixels (:func:`imuedge.real.clipping.clipped_mask`),
            given to a ``restore`` that takes them (``restore.takes_clipped``: HL's one-sided data
            term there) as its ``clipped=`` argument, tile by tile.
    """
    size = kernels.shape[-1]
    margin = size // 2 + 16 if margin is None else margin
    ycbcr = rgb_to_ycbcr(image)

    def channel_by_channel(crops: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
        count, channels, height, width = crops.shape  # the two channels of every tile as one batch
        stacked = crops.reshape(count * channels, 1, height, width)
        restored = restore(stacked, kernels.repeat_interleave(channels, dim=0))
        return restored.reshape(count, channels, height, width)

    chroma = channel_by_channel if chroma_restore is None else chroma_restore
    kernels = kernels.to(image.dtype)
    if clipped is not None and getattr(restore, "takes_clipped", False):
        # The mask travels with the luminance as a second channel, so each tile gets its own crop.
        def with_clipped(crops: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
            restored = restore(crops[:, :1], kernels, clipped=crops[:, 1:] > 0.5)
            return torch.cat((restored, crops[:, 1:]), dim=1)

        y = blend_tiles(torch.cat((ycbcr[:, :1], clipped.to(ycbcr.dtype)), 1), kernels, with_clipped, margin)[:, :1]
    else:
        y = blend_tiles(ycbcr[:, :1], kernels, restore, margin)

    def about_mean(crops: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
        # A Wiener filter scales a crop's mean by 1 / (1 + nsr): the colour differences pulled
        # towards 0, a green cast (all over with the photo-size nsr). Filtered about their mean instead.
        mean = crops.mean(dim=(-2, -1), keepdim=True)
        return chroma(crops - mean, kernels) + mean

    cbcr = blend_tiles(ycbcr[:, 1:], kernels, about_mean, margin)
    return ycbcr_to_rgb(torch.cat((y, cbcr), dim=1)).clamp(0, 1)


#: A kernel window (:func:`fit_window`) over this many working pixels is fitted (and chosen) on the frame brought down
#: 2 × and the change carried back (:func:`carry_kernel_fit`): on the full-size SHIELD twin 21.36 dB
#: and edge F 0.191 / 0.410 against the working-size fit's 21.21 and 0.179 / 0.366 (the gyro's: 21.53,
#: 0.180 / 0.403), with a quarter of the pixels and half the kernel; on the real MARS burst (supports
#: of 51) its command takes 91 s against 177 s at the working size (86 s without the fit).
COARSE_FIT_ABOVE = 31


def fit_frame_kernels(
    image: torch.Tensor,
    kernels: torch.Tensor,
    restore: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    margin: int | None = None,
    choose: bool = True,
    **options,
) -> torch.Tensor:
    """Each tile's kernel of ``kernels`` ``(rows, cols, 1, k, k)`` refitted to the blur of ``image``
    ``(1, 3, H, W)`` (its luminance, on the crops :func:`deblur_frame` deconvolves), seeded and held
    by the gyro's: :func:`imuedge.kernel_fit.fit_kernels` with ``restore`` as its latent step and
    ``options``, on the centred window that holds the kernels (:func:`fit_window`); a window over
    :data:`COARSE_FIT_ABOVE` px is fitted and chosen at half the size.

    ``choose``: a tile keeps its fitted kernel only where the tile deblurred with it echoes less
    (:func:`imuedge.real.echoes.echo_score`, reach half the kernel support) than with the gyro's;
    where the gyro kernel is right the fit only adds its own noise (0.4 dB on the full-size twins).
    """
    full = kernels.shape[-1]
    luminance = rgb_to_ycbcr(image)[:, :1]
    # The fit works on the smallest centred window that holds the kernels with room to grow: a
    # support sized for the largest blur of a burst costs a short blur's fit several times over.
    size = fit_window(kernels)
    trim = (full - size) // 2
    kernels = kernels[..., trim : full - trim, trim : full - trim].to(image.dtype)
    # The crops keep the context of the whole support (a smaller one brought SHIELD's bars back).
    margin = full // 2 + 16 if margin is None else margin

    def fit_and_choose(crops: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
        gyro_latent = restore(crops, prior)  # the fit's first latent and the choice's reference
        fitted = fit_kernels(crops, prior, restore, latent=gyro_latent, **options)
        if not choose:
            return fitted
        reach = max(4, prior.shape[-1] // 2)
        fewer = echo_score(restore(crops, fitted), reach) < echo_score(gyro_latent, reach)
        return torch.where(fewer.view(-1, 1, 1, 1).to(fitted.device), fitted, prior)

    if size <= COARSE_FIT_ABOVE:
        return F.pad(map_tile_kernels(luminance, kernels, fit_and_choose, margin), (trim, trim, trim, trim))
    height, width = luminance.shape[-2:]
    small = F.interpolate(luminance, size=(height // 2, width // 2), mode="area")
    rows, cols = kernels.shape[:2]
    coarse = halve_kernel(kernels.reshape(rows * cols, 1, size, size))
    coarse = coarse.reshape(rows, cols, 1, *coarse.shape[-2:])
    # Context as deblur_frame gives the whole support at the coarse size (half the working margin
    # lost bars' fits); the choice is made there too (a quarter of the working size's pixels).
    context = full // 4 + 16
    carried = carry_kernel_fit(kernels, coarse, map_tile_kernels(small, coarse, fit_and_choose, context), 2.0)
    return F.pad(carried, (trim, trim, trim, trim))


def fit_window(kernels: torch.Tensor, room: float = 0.4) -> int:
    """The odd side of the centred window that holds every tile's kernel of ``kernels``
    ``(rows, cols, 1, K, K)`` (its mass over 2 % of its peak) plus ``room`` × the longest kernel's
    extent on each side (the fit's support grows by a fifth of it a round), at most ``K``."""
    size = kernels.shape[-1]
    on = kernel_support(kernels.reshape(-1, 1, size, size), 0)[:, 0].any(0)
    rows, cols = on.any(1).nonzero().flatten(), on.any(0).nonzero().flatten()
    if rows.numel() == 0:
        return size
    centre = size // 2
    reach = max(int((rows - centre).abs().max()), int((cols - centre).abs().max()))
    extent = max(int(rows.max() - rows.min()), int(cols.max() - cols.min())) + 1
    return min(size, 2 * (reach + max(2, math.ceil(room * extent))) + 1)


def carry_kernel_fit(kernels: torch.Tensor, gyro: torch.Tensor, fitted: torch.Tensor, factor: float) -> torch.Tensor:
    """The gyro's kernels at a size ``factor`` × the working one (``kernels``, ``(rows, cols, 1, K, K)``)
    corrected by what the fit changed at the working size (``fitted − gyro``, drawn ``factor`` × finer):
    the gyro's sharp line stays where the fit kept it, the fit's change is added; ``≥ 0``, summing to 1."""
    rows, cols, _, size, _ = kernels.shape
    change = (fitted - gyro).to(kernels.dtype).reshape(rows * cols, 1, *gyro.shape[-2:])
    corrected = kernels.reshape(rows * cols, 1, size, size) + resample_kernel(change, factor, size)
    corrected = corrected.clamp_min(0)
    return (corrected / corrected.flatten(1).sum(1).clamp_min(1e-12).view(-1, 1, 1, 1)).view(kernels.shape)


def frame_kernels(
    log: IMULog,
    capture_frames,
    index: int,
    intrinsics: torch.Tensor,
    size: tuple[int, int],
    grid: tuple[int, int],
    kernel_size: int,
    time_offset: float,
    rectified: bool = False,
) -> torch.Tensor:
    """:func:`imuedge.real.rolling.tile_kernels`, with a message that says what to change when they do not fit."""
    try:
        return tile_kernels(
            log, capture_frames, index, intrinsics, size, grid, kernel_size, time_offset, rectified=rectified
        )
    except KernelSupportError as error:
        raise ValueError(
            f"frame {index}: the blur does not fit kernel_size={kernel_size} at this working scale "
            f"({error}); use a smaller scale= or a larger odd kernel_size="
        ) from None


def rectified_frame(
    image: torch.Tensor,
    log: IMULog,
    capture_frames,
    index: int,
    intrinsics: torch.Tensor,
    time_offset: float,
    padding: str = "border",
) -> torch.Tensor:
    """Frame ``index`` moved line by line to its reference time (:func:`imuedge.real.rolling.rectify_lines`,
    ``padding`` past its edges), at the size of ``image`` with ``intrinsics`` for that size."""
    lines = capture_frames.lines(tuple(image.shape[-2:]))
    track = RotationTrack(log, frame_span(capture_frames, index, lines, time_offset))
    poses = line_poses(track, intrinsics, capture_frames, index, lines, time_offset)
    return rectify_lines(image, poses, capture_frames, padding)


def fitting_kernel_size(
    log: IMULog,
    capture_frames,
    indices,
    intrinsics: torch.Tensor,
    size: tuple[int, int],
    grid: tuple[int, int],
    offsets,
    margin: float = 1.2,
) -> int:
    """The smallest odd kernel support, × ``margin``, that holds every tile's blur of ``indices``.

    Over every candidate in ``offsets`` at which a frame lies inside the log (pass the largest
    gyro scale that will be used in ``log``); at least 15 px.
    """
    needed = 3
    for index in indices:
        for offset in offsets:
            try:
                tile_kernels(log, capture_frames, index, intrinsics, size, grid, 3, float(offset))
            except KernelSupportError as error:
                needed = max(needed, error.needed)
            except ValueError:
                continue  # outside the log at this offset
    size_px = max(15, math.ceil(needed * margin))
    return size_px + 1 - size_px % 2
