"""Rolling-shutter blur of real captures: per-row poses, tile kernels, the exact blur, tiled deblurring.

A rolling shutter exposes row ``r`` of an ``H``-row frame from ``t_r = t_0 + r · readout / H`` for
the exposure time ``e``, so every row sees its own stretch of the camera's motion and the blur
varies down the frame (and, for rotation about the optical axis or off-centre pixels, across it).
A frame stored turned by 90° (a phone's portrait video) is read column by column instead: the
capture's :attr:`imuedge.imu.io.FrameTimes.direction` says which, and :func:`tile_kernels` times
each tile by its readout line, whichever way the lines run.

Reference pose. Every kernel here is drawn relative to **one** reference time ``t_ref`` per frame
(by default the middle row's mid-exposure): the homographies are ``H = K R(t) R(t_ref)ᵀ K⁻¹``
(rotation only, :mod:`imuedge.imu.io` on gravity), so a kernel's zero offset is where the pixel
was at ``t_ref``. Deconvolving each tile with its own kernel then recovers the whole frame as seen
at ``t_ref``: neighbouring tiles agree (no seam where the blend hands over), and the rolling-shutter
skew is undone along with the blur. The kernels are off-centre by the motion between ``t_ref``
and the row's exposure, so their support must cover the blur plus that shift.

Tiles. :func:`imuedge.blur_spectra.tile_centres` lays ``rows × cols`` tile centres on the frame; each tile's kernel
is the kernel of its centre pixel. :func:`blend_tiles` deconvolves each tile (with a margin of
context) and blends the results with bilinear weights between neighbouring centres, a partition
of unity, so the output is continuous where the kernels change.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F

from imuedge._checks import check_image, check_int, check_shape, check_tensor
from imuedge.blur_spectra import tile_centres
from imuedge.geometry import imu_to_poses
from imuedge.imu.io import GAP_TOLERANCE, FrameTimes, IMULog, exposure_window, imu_trace
from imuedge.kernels import kernel_from_homographies

#: Spacing of the pose track: poses are looked up at the nearest track time (20 µs: at 3 rad/s
#: and f = 1500 px, 0.09 px of error at most).
TRACK_STEP_S = 2e-5


class RotationTrack:
    """Camera orientation over a time span, from a gyroscope log, on a fine regular grid.

    Args:
        log: gyroscope log with axes in the camera frame (:func:`imuedge.imu.io.remap_axes`).
        span: ``(start, end)`` on the IMU clock, inside the log.
        step: grid spacing in seconds.
        max_gap: longest step between log samples in the span, in sample periods
            (:func:`imuedge.imu.io.check_coverage`; ``None`` for a span that holds many exposures,
            each checked on its own).

    ``rotation(t)`` is ``R_t`` with ``X_t = R_t X_start`` for a static point (the convention of
    :func:`imuedge.imu_to_poses`), at the grid time nearest to ``t``.
    """

    def __init__(
        self, log: IMULog, span: tuple[float, float], step: float = TRACK_STEP_S, max_gap: float | None = GAP_TOLERANCE
    ):
        start, end = span
        if not end > start:
            raise ValueError(f"span must have end > start, got {span}")
        count = max(int(np.ceil((end - start) / step)) + 1, 2)
        trace = imu_trace(log, (start, end), max_gap=max_gap)
        rotation, _ = imu_to_poses(**trace, num_poses=count, substeps=1)
        self.start, self.end = float(start), float(end)
        self.step = (self.end - self.start) / (count - 1)
        self.rotations = rotation[0]  # (N, 3, 3) float64

    def rotation(self, times: torch.Tensor | np.ndarray | float) -> torch.Tensor:
        """``R_t`` at ``times`` (IMU clock, any shape) → ``(*shape, 3, 3)``."""
        times = torch.as_tensor(times, dtype=torch.float64)
        if bool(((times < self.start - 1e-9) | (times > self.end + 1e-9)).any()):
            raise ValueError(
                f"times [{float(times.min()):.6f}, {float(times.max()):.6f}] s lie outside the pose track "
                f"[{self.start:.6f}, {self.end:.6f}] s"
            )
        index = torch.round((times - self.start) / self.step).long().clamp(0, self.rotations.shape[0] - 1)
        return self.rotations[index]


def reference_time(frames: FrameTimes, index: int, height: int, time_offset: float = 0.0) -> float:
    """Mid-exposure of the middle line of frame ``index``, on the IMU clock (the default ``t_ref``).

    ``height`` is the number of readout lines, :meth:`imuedge.imu.io.FrameTimes.lines`.
    """
    opened, closed = exposure_window(frames, index, ((height - 1) / 2, (height - 1) / 2), height, time_offset)
    return 0.5 * (opened + closed)


def frame_span(frames: FrameTimes, index: int, height: int, time_offset: float = 0.0) -> tuple[float, float]:
    """The IMU-clock span that every line of frame ``index`` (and its reference time) lies in (``height``: lines)."""
    return exposure_window(frames, index, None, height, time_offset)


def row_homographies(
    track: RotationTrack,
    intrinsics: torch.Tensor,
    row_open: torch.Tensor,
    exposure: float,
    t_ref: float,
    num_poses: int = 32,
) -> torch.Tensor:
    """Homographies of rows that open at ``row_open`` (IMU clock), relative to the pose at ``t_ref``.

    Args:
        track: the camera's orientation (:class:`RotationTrack`) over every time used.
        intrinsics: ``(3, 3)`` float64, at the working scale.
        row_open: ``(R,)`` exposure start of each row.
        exposure: exposure time, seconds.
        t_ref: reference time (module docstring).
        num_poses: poses spread evenly over each row's exposure.

    Returns:
        ``(R, P, 3, 3)`` float64; ``H`` maps a pixel of the frame at ``t_ref`` to where its scene
        point is seen at each pose (the direction of :mod:`imuedge.geometry`).
    """
    check_int("num_poses", num_poses, 2)
    row_open = torch.as_tensor(row_open, dtype=torch.float64).reshape(-1)
    times = row_open[:, None] + exposure * torch.linspace(0.0, 1.0, num_poses, dtype=torch.float64)
    relative = track.rotation(times) @ track.rotation(t_ref).transpose(-1, -2)  # R_t R_refᵀ
    k = intrinsics.to(torch.float64)
    return k @ relative @ torch.linalg.inv(k)


def _line_map(direction: str, height: int, width: int) -> torch.Tensor:
    # Pixel (x, y) of a frame read in `direction` → (column, line) of the same frame turned or mirrored
    # so that it is read top to bottom: line = the readout line of FrameTimes.line_of.
    return torch.tensor(
        {
            "top_to_bottom": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
            "bottom_to_top": [[1, 0, 0], [0, -1, height - 1], [0, 0, 1]],
            "left_to_right": [[0, 1, 0], [1, 0, 0], [0, 0, 1]],
            "right_to_left": [[0, 1, 0], [-1, 0, width - 1], [0, 0, 1]],
        }[direction],
        dtype=torch.float64,
    )


def _to_lines(image: torch.Tensor, direction: str) -> torch.Tensor:
    # The image indexed as _line_map's frame: rows are readout lines, first line on top.
    return {
        "top_to_bottom": lambda i: i,
        "bottom_to_top": lambda i: i.flip(-2),
        "left_to_right": lambda i: i.transpose(-1, -2),
        "right_to_left": lambda i: i.transpose(-1, -2).flip(-2),
    }[direction](image)


def _from_lines(image: torch.Tensor, direction: str) -> torch.Tensor:
    return {
        "top_to_bottom": lambda i: i,
        "bottom_to_top": lambda i: i.flip(-2),
        "left_to_right": lambda i: i.transpose(-1, -2),
        "right_to_left": lambda i: i.flip(-2).transpose(-1, -2),
    }[direction](image)


def frame_blur(
    sharp: torch.Tensor,
    log: IMULog,
    frames: FrameTimes,
    index: int,
    intrinsics: torch.Tensor,
    time_offset: float = 0.0,
    num_poses: int = 32,
) -> torch.Tensor:
    """Frame ``index`` of a capture as a sharp image would have come out: its exact rolling-shutter blur.

    Every readout line (a row, or a column for a turned frame: ``frames.direction``) is the mean of
    the sharp image over that line's own poses, taken from ``log`` over its exposure, relative to
    the frame's reference time (:func:`reference_time`), the pose its deblurred frame is seen at.
    Synthetic twins of real captures: the log, timing and intrinsics of the capture, a known truth.

    Args:
        sharp: ``(1, C, H, W)`` sharp frame, linear light.
        log: gyroscope log in the camera frame.
        frames: the capture's frame timing (camera clock), with its readout and direction.
        index: which frame.
        intrinsics: ``(3, 3)`` float64 at the size of ``sharp``.
        time_offset: ``camera_time = imu_time + time_offset``.
        num_poses: poses per line.

    Returns:
        ``(1, C, H, W)``, the dtype of ``sharp``.
    """
    check_image("sharp", sharp)
    height, width = sharp.shape[-2:]
    lines = frames.lines((height, width))
    track = RotationTrack(log, frame_span(frames, index, lines, time_offset))
    t_ref = reference_time(frames, index, lines, time_offset)
    opened = _line_open(frames, index, torch.arange(lines, dtype=torch.float64), lines, time_offset)
    per_line = row_homographies(track, intrinsics, opened, float(frames.exposure[index]), t_ref, num_poses)
    to_lines = _line_map(frames.direction, height, width)
    turned = to_lines @ per_line @ torch.linalg.inv(to_lines)  # the same motion, in the turned frame's pixels
    return _from_lines(rolling_shutter_blur(_to_lines(sharp, frames.direction), turned), frames.direction)


def line_poses(
    track: RotationTrack,
    intrinsics: torch.Tensor,
    frames: FrameTimes,
    index: int,
    lines: int,
    time_offset: float = 0.0,
) -> torch.Tensor:
    """``(L, 3, 3)`` homographies from the frame at its reference time to each line's mid-exposure.

    ``M_l = K R(t_l) R(t_ref)ᵀ K⁻¹`` with ``t_l`` the middle of line ``l``'s exposure: where the
    rolling shutter sees the scene of the reference frame on that line, the skew that
    :func:`rectify_lines` undoes.
    """
    opened = _line_open(frames, index, torch.arange(lines, dtype=torch.float64), lines, time_offset)
    return _mid_exposure_poses(
        track, intrinsics, frames, index, opened, reference_time(frames, index, lines, time_offset)
    )


def _line_open(frames: FrameTimes, index: int, line: torch.Tensor, lines: int, time_offset: float) -> torch.Tensor:
    # When (fractional) readout lines of frame `index` open, on the IMU clock (exposure_window's rule).
    return frames.start[index] - time_offset + line * (frames.readout[index] / lines)


def _mid_exposure_poses(track, intrinsics, frames: FrameTimes, index: int, opened: torch.Tensor, t_ref: float):
    # One pose per line, at the middle of its exposure, relative to t_ref: (N, 3, 3).
    middle = opened + 0.5 * float(frames.exposure[index])
    return row_homographies(track, intrinsics, middle, 0.0, t_ref, 2)[:, 0]


def rectify_lines(
    image: torch.Tensor, poses: torch.Tensor, frames: FrameTimes, padding: str = "border"
) -> torch.Tensor:
    """A rolling-shutter frame moved line by line to its reference time: ``b(q) = g(M_{l(q)} q)``.

    Each pixel ``q`` is sampled (bilinearly; past the frame's edges as ``padding`` says) where its
    line's mid-exposure pose ``M_l`` (:func:`line_poses`) saw it, taking the line of ``q`` itself
    for that of its source (the motion along the readout within one exposure is a few lines). What
    is left is each line's blur about its own mid-exposure, which changes slowly down the frame, so
    the tiles' kernels (``tile_kernels(..., rectified=True)``) hold across each tile.

    Args:
        image: ``(1, C, H, W)`` blurred frame.
        poses: ``(L, 3, 3)`` from :func:`line_poses`, ``L`` = ``frames.lines((H, W))``.
        frames: the capture's frame timing (its readout direction).
        padding: :func:`torch.nn.functional.grid_sample`'s ``padding_mode``: ``border`` repeats
            each line's edge pixel (smooth, the best PSNR on the twins: the frames the deblur works
            on); ``reflection`` mirrors the frame (for a photo shown: a repeated edge pixel draws
            its noise as horizontal lines down the border).
    """
    check_image("image", image)
    height, width = image.shape[-2:]
    lines = frames.lines((height, width))
    check_shape("poses", poses, (lines, 3, 3))
    ys, xs = torch.meshgrid(
        torch.arange(height, dtype=torch.float64), torch.arange(width, dtype=torch.float64), indexing="ij"
    )
    points = torch.stack((xs, ys, torch.ones_like(xs)), dim=-1)  # (H, W, 3)
    line = frames.line_of(points[..., :2], (height, width)).round().long().clamp(0, lines - 1)
    mapped = torch.einsum("hwij,hwj->hwi", poses[line], points)
    source = mapped[..., :2] / mapped[..., 2:]
    scale = torch.tensor([2.0 / max(width - 1, 1), 2.0 / max(height - 1, 1)], dtype=torch.float64)
    grid = (source * scale - 1.0).to(image.dtype)[None]
    return F.grid_sample(image, grid, mode="bilinear", padding_mode=padding, align_corners=True)


def tile_kernels(
    log: IMULog,
    frames: FrameTimes,
    index: int,
    intrinsics: torch.Tensor,
    image_size: tuple[int, int],
    grid: tuple[int, int],
    kernel_size: int,
    time_offset: float = 0.0,
    num_poses: int = 32,
    track: RotationTrack | None = None,
    rectified: bool = False,
) -> torch.Tensor:
    """Kernels of the tile centres of frame ``index``, relative to its reference time.

    Args:
        log: gyroscope log in the camera frame.
        frames: frame timing (camera clock); ``time_offset`` maps it onto the IMU clock.
        index: the frame.
        intrinsics: ``(3, 3)`` at the working scale (the image's size ``image_size = (H, W)``).
        grid: ``(rows, cols)`` of tiles.
        kernel_size: odd support; a trajectory that leaves it raises ``ValueError``.
        time_offset: ``camera_time = imu_time + time_offset``.
        num_poses: poses over each row's exposure.
        track: a precomputed :class:`RotationTrack` covering the frame (else built here).
        rectified: the kernels of the frame after :func:`rectify_lines`: each tile's blur about
            its own line's mid-exposure, ``M⁻¹ H_t`` (``M``: :func:`line_poses` of that line), so
            they are nearly centred and alike down the frame, where the plain ones drift with the
            skew (by 14 px over a third of a SHIELD frame at scale 0.25).

    Returns:
        ``(rows, cols, 1, k, k)`` float64 kernels, each summing to 1.
    """
    rows, cols = grid
    centres, homographies = _tile_homographies(
        log, frames, index, intrinsics, image_size, grid, time_offset, num_poses, track, rectified
    )
    kernels = kernel_from_homographies(homographies, centres.reshape(-1, 2), kernel_size=kernel_size)
    return kernels.view(rows, cols, 1, kernel_size, kernel_size)


def _tile_homographies(log, frames, index, intrinsics, image_size, grid, time_offset, num_poses, track, rectified):
    # The tile centres (rows, cols, 2) and each one's poses over its exposure (tiles, num_poses, 3, 3).
    height, width = image_size
    centres = tile_centres(height, width, *grid)
    lines = frames.lines(image_size)
    t_ref = reference_time(frames, index, lines, time_offset)
    if track is None:
        track = RotationTrack(log, frame_span(frames, index, lines, time_offset))
    tile_open = _line_open(frames, index, frames.line_of(centres, image_size).reshape(-1), lines, time_offset)
    homographies = row_homographies(track, intrinsics, tile_open, float(frames.exposure[index]), t_ref, num_poses)
    if rectified:
        middle = _mid_exposure_poses(track, intrinsics, frames, index, tile_open, t_ref)
        homographies = torch.linalg.inv(middle[:, None]) @ homographies
    return centres, homographies


def blur_lengths(
    log: IMULog,
    frames: FrameTimes,
    index: int,
    intrinsics: torch.Tensor,
    image_size: tuple[int, int],
    grid: tuple[int, int],
    time_offset: float = 0.0,
    num_poses: int = 32,
) -> torch.Tensor:
    """How far each tile centre of frame ``index`` travels during its exposure: ``(rows, cols)`` pixels.

    The largest distance between two of its positions over the exposure (the blur path's extent,
    before any kernel is drawn: a drawn kernel spreads even a still point over two pixels), at the
    size of ``intrinsics``. A frame whose lengths are all under about a pixel has no blur to remove.

    Examples:
        >>> from imuedge import pinhole_intrinsics
        >>> log = IMULog(np.arange(0.0, 0.5, 0.005), np.tile([0.1, 0.0, 0.0], (100, 1)))
        >>> lengths = blur_lengths(log, FrameTimes([0.1], 0.03, 0.0), 0,
        ...     pinhole_intrinsics(400.0, (256, 256), dtype=torch.float64)[0], (256, 256), (1, 1))
        >>> round(lengths.item(), 2)  # 0.1 rad/s x 30 ms x 400 px
        1.2
    """
    centres, homographies = _tile_homographies(
        log, frames, index, intrinsics, image_size, grid, time_offset, num_poses, None, False
    )
    points = torch.cat((centres.reshape(-1, 1, 2), torch.ones_like(centres.reshape(-1, 1, 2)[..., :1])), -1)
    moved = (homographies @ points.to(homographies.dtype)[..., None])[..., 0]
    moved = moved[..., :2] / moved[..., 2:]
    return torch.cdist(moved, moved).amax((-2, -1)).view(*grid)


def rolling_shutter_blur(
    image: torch.Tensor, homographies: torch.Tensor, padding_mode: str = "reflection"
) -> torch.Tensor:
    """The exact rolling-shutter blur: row ``r`` is the mean over its own poses of the warped image.

    ``g(x, r) = (1 / P) Σ_t f(H_{r,t}⁻¹ (x, r))``, the rolling-shutter form of eq. (1), sampled
    bilinearly (Kornia's convention, ``align_corners=True``). For tests and synthetic captures.

    Args:
        image: ``(1, C, H, W)`` sharp frame (at the reference time of ``homographies``).
        homographies: ``(H, P, 3, 3)``, one pose sequence per row (:func:`row_homographies`).
        padding_mode: of :func:`torch.nn.functional.grid_sample`.

    Returns:
        ``(1, C, H, W)``.
    """
    check_image("image", image)
    check_tensor("homographies", homographies)
    _, channels, height, width = image.shape
    if image.shape[0] != 1:
        raise ValueError(f"image must hold one frame, got batch {image.shape[0]}")
    check_shape("homographies", homographies, (height, "P", 3, 3))
    poses = homographies.shape[1]
    inverse = torch.linalg.inv(homographies.to(torch.float64))  # destination → source
    xs = torch.arange(width, dtype=torch.float64)
    ys = torch.arange(height, dtype=torch.float64)
    points = torch.stack(
        (xs.expand(height, width), ys[:, None].expand(height, width), torch.ones(height, width, dtype=torch.float64)),
        dim=-1,
    )
    mapped = torch.einsum("rpij,rwj->prwi", inverse, points)
    source = mapped[..., :2] / mapped[..., 2:]
    scale = torch.tensor([2.0 / max(width - 1, 1), 2.0 / max(height - 1, 1)], dtype=torch.float64)
    grid = (source * scale - 1.0).to(image.dtype)  # (P, H, W, 2)
    warped = F.grid_sample(
        image.expand(poses, channels, height, width),
        grid,
        mode="bilinear",
        padding_mode=padding_mode,
        align_corners=True,
    )
    return warped.mean(0, keepdim=True)


def _hat_weights(count: int, size: int, centres: torch.Tensor) -> torch.Tensor:
    # (count, size) piecewise-linear interpolation weights between tile centres (clamped beyond
    # the outer ones): they sum to 1 at every pixel.
    position = torch.arange(size, dtype=torch.float64)
    if count == 1:
        return torch.ones(1, size, dtype=torch.float64)
    spacing = centres[1] - centres[0]
    weights = (1.0 - (position[None, :] - centres[:, None]).abs() / spacing).clamp_min(0.0)
    weights[0, position <= centres[0]] = 1.0
    weights[-1, position >= centres[-1]] = 1.0
    return weights


def _support(weights: torch.Tensor, margin: int, size: int) -> tuple[int, int]:
    # [start, stop) of a tile's non-zero blend weights, widened by the context margin, inside the frame.
    nonzero = torch.nonzero(weights).flatten()
    return max(int(nonzero[0]) - margin, 0), min(int(nonzero[-1]) + 1 + margin, size)


def blend_tiles(
    image: torch.Tensor,
    kernels: torch.Tensor,
    operation: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    margin: int | None = None,
) -> torch.Tensor:
    """Apply ``operation`` (a deblur, or a blur) tile by tile, each with its kernel; blend without seams.

    Tile ``(i, j)`` owns the pixels between its neighbours' centres (:func:`imuedge.blur_spectra.tile_centres`); it
    is deconvolved on that region plus ``margin`` pixels of context on each side, and the
    results are blended with bilinear weights that sum to 1 (module docstring).

    Args:
        image: ``(1, C, H, W)`` blurred frame.
        kernels: ``(rows, cols, 1, k, k)`` (:func:`tile_kernels`).
        operation: ``operation(crops (B, C, h, w), kernels (B, 1, k, k)) → (B, C, h, w)``, e.g. a
            deconvolution, or :func:`imuedge.kernel_blur` to synthesise the tiled blur. Tiles
            whose crops have the same size go through it as one batch (a network runs once for
            them, not once per tile).
        margin: context pixels; ``None`` = the kernel size.

    Returns:
        ``(1, C, H, W)``.
    """
    layout = _TileLayout(image, kernels, margin)
    output = torch.zeros_like(image)
    for members, crops, group_kernels in layout.groups():
        restored = operation(crops, group_kernels)
        for (i, j), tile in zip(members, restored, strict=True):
            (y0, y1), (x0, x1) = layout.y_spans[i], layout.x_spans[j]
            weight = (layout.weight_y[i, y0:y1, None] * layout.weight_x[j, None, x0:x1]).to(image.dtype)
            output[..., y0:y1, x0:x1] += weight * tile
    return output


def map_tile_kernels(
    image: torch.Tensor,
    kernels: torch.Tensor,
    operation: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    margin: int | None = None,
) -> torch.Tensor:
    """New kernels ``(rows, cols, 1, k, k)``: ``operation(crops, kernels) → kernels`` on the crops
    :func:`blend_tiles` deconvolves (each tile's region and ``margin`` pixels of context), e.g. a
    kernel fit (:func:`imuedge.kernel_fit.fit_kernels`)."""
    layout = _TileLayout(image, kernels, margin)
    output = kernels.clone()
    for members, crops, group_kernels in layout.groups():
        for (i, j), kernel in zip(members, operation(crops, group_kernels), strict=True):
            output[i, j] = kernel.to(kernels.dtype)
    return output


class _TileLayout:
    # The tiles of blend_tiles: each one's crop span (rows, columns) with its margin, its blending
    # weights, and the tiles grouped by crop size (one batch each).
    def __init__(self, image: torch.Tensor, kernels: torch.Tensor, margin: int | None):
        check_image("image", image)
        check_tensor("kernels", kernels)
        check_shape("kernels", kernels, ("rows", "cols", 1, "k", "k"))
        _, _, height, width = image.shape
        rows, cols, _, size, _ = kernels.shape
        margin = size if margin is None else check_int("margin", margin, 0)
        centres = tile_centres(height, width, rows, cols)
        self.weight_y = _hat_weights(rows, height, centres[:, 0, 1])
        self.weight_x = _hat_weights(cols, width, centres[0, :, 0])
        self.y_spans = [_support(weights, margin, height) for weights in self.weight_y]
        self.x_spans = [_support(weights, margin, width) for weights in self.weight_x]
        self.image, self.kernels = image, kernels

    def groups(self):
        # (members [(i, j)], their crops (B, C, h, w), their kernels (B, 1, k, k)) per crop size.
        sizes: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for i, (y0, y1) in enumerate(self.y_spans):
            for j, (x0, x1) in enumerate(self.x_spans):
                sizes.setdefault((y1 - y0, x1 - x0), []).append((i, j))
        for members in sizes.values():
            crops = torch.cat([self.image[..., slice(*self.y_spans[i]), slice(*self.x_spans[j])] for i, j in members])
            yield members, crops, torch.stack([self.kernels[i, j] for i, j in members]).to(self.image.dtype)
