"""Camera–IMU time-offset self-calibration from the blurred frames themselves.

Convention: ``camera_time = imu_time + time_offset`` (:mod:`imuedge.imu.io`). A wrong offset
integrates the wrong stretch of the gyroscope log, so the kernels it predicts have the wrong
shape: the offset is observable wherever the shake changes within a few exposures.

Score: :func:`imuedge.blur_spectra.blur_consistency`, how well a kernel explains the blur of a tile.
:func:`estimate_time_offset` scores every tile of every frame of a capture at each offset of a
coarse grid, reads the curve, refines around the best offset on a grid five times finer and fits
a parabola through the best three points.

Which frames. A frame is scored at every offset at which its exposure lies inside the IMU log, so
frames near the ends of the log count where they can; each tile's scores are centred on its own
mean before the tiles are averaged, and candidates are compared tile by tile over the tiles scored
at both (:func:`imuedge.score_curve.read_score_curve`).

Uncertainty. The offset is only observable when the shake *changes*: under a constant rotation
rate every offset predicts the same kernels and the score is flat. The curve is read like the
delay of :mod:`imuedge.delay`: the interval holds every offset within two paired standard errors
(over tiles) of the best. When it reaches an end of the search *and excludes the prior* (the
calibration's offset, by default the search's centre), the search widens on that side (by its
first width, ``widen`` times at most, as far as the log allows): a flat curve that holds the prior
is no evidence for looking elsewhere. An optimum still at an end, or an interval over half the
search, is reported as **not observable**, with its reason, and the offset used is then the
prior, never the best point of a flat curve (``source``: ``prior``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch

from imuedge._checks import check_image, check_int
from imuedge.blur_spectra import (
    TileSpectra,
    spectra_consistency,
    square_tiles,
    tile_centres,
    tile_spectra,
)
from imuedge.imu.io import CoverageError, FrameTimes, IMULog, check_coverage, exposure_window, scale_rates
from imuedge.kernels import KernelSupportError
from imuedge.real.rolling import RotationTrack, tile_kernels
from imuedge.score_curve import parabola_peak, read_score_curve


@dataclasses.dataclass(frozen=True)
class OffsetEstimate:
    """Result of :func:`estimate_time_offset` (seconds).

    ``time_offset`` is the offset to use: the best one when ``observable``, else ``prior``
    (``source`` says which, ``best`` is the curve's best either way); ``interval`` the offsets as
    good as the best (module docstring); ``observable`` is false, with ``reason``, when the curve
    does not pin the offset down. ``search`` is the range finally scored (after
    widening); ``frames`` the frames scored at one offset at least; ``per_frame`` each frame's own
    reading (``frame``, ``time_offset``, ``interval``, ``observable``, ``reason``), for offsets
    that may drift over a burst; ``offsets`` and ``scores`` the curve (sorted), with
    ``frame_counts`` frames scored at each offset. ``best_score`` is the tiles' mean consistency at
    the coarse grid's best offset, not centred: a point kernel (no blur) scores 0, so a best no
    higher says that the blur the log predicts fits the frames at no offset.
    """

    time_offset: float
    interval: tuple[float, float]
    observable: bool
    reason: str
    search: tuple[float, float]
    frames: tuple[int, ...]
    per_frame: tuple[dict, ...]
    offsets: tuple[float, ...]
    scores: tuple[float, ...]
    frame_counts: tuple[int, ...]
    prior: float = 0.0
    best: float = 0.0
    source: str = "estimated"
    best_score: float = float("nan")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _offset_range(log: IMULog, frames: FrameTimes, index: int, lines: int) -> tuple[float, float]:
    # Offsets at which frame `index`'s exposure lies inside the log: its window moves by −offset.
    opened, closed = exposure_window(frames, index, None, lines, 0.0)
    return float(closed - log.time[-1]), float(opened - log.time[0])


def _frame_spectra(images, grid: tuple[int, int], tile_size: int) -> list[TileSpectra]:
    # The tiles' spectra of every frame: they depend on neither the offset nor the gyro scale.
    return [tile_spectra(square_tiles(image, tile_centres(*image.shape[-2:], *grid), tile_size)[0]) for image in images]


class _Scorer:
    """Per-tile consistency of the frames at any offset, each (frame, offset) computed once."""

    def __init__(self, spectra, sizes, log, frames, indices, intrinsics, grid, kernel_size, limits, reach):
        self.log, self.frames, self.indices, self.intrinsics = log, frames, list(indices), intrinsics
        self.grid, self.kernel_size, self.limits = grid, kernel_size, limits
        self.spectra, self.sizes = spectra, sizes
        self.tracks = []
        for index, size, (low, high) in zip(self.indices, self.sizes, limits, strict=True):
            lines = frames.lines(size)
            low, high = max(low, reach[0]), min(high, reach[1])
            span = (
                exposure_window(frames, index, None, lines, high)[0],
                exposure_window(frames, index, None, lines, low)[1],
            )
            # Over every offset searched: a gap of the log is checked per exposure (scores), not here.
            # Clipped to the log: at the offset where the exposure opens on the log's first sample,
            # opened − (opened − t0) can round to a hair before t0.
            span = (max(span[0], float(log.time[0])), min(span[1], float(log.time[-1])))
            self.tracks.append(RotationTrack(log, span, max_gap=None) if high >= low else None)
        self.cache: dict[tuple[int, float], np.ndarray | None] = {}

    def covers(self, offsets: np.ndarray) -> np.ndarray:
        """``(frames, D)``: which frame lies inside the log at which offset."""
        return np.array([(offsets >= low) & (offsets <= high) for low, high in self.limits])

    def scores(self, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(frames · tiles, D)`` scores (0 where not scored) and the matching validity mask."""
        covered = self.covers(offsets)
        tiles = self.grid[0] * self.grid[1]
        values = np.zeros((len(self.indices), tiles, offsets.size))
        for row, (index, size) in enumerate(zip(self.indices, self.sizes, strict=True)):
            for column, offset in enumerate(offsets):
                if not covered[row, column]:
                    continue
                key = (row, round(float(offset), 9))
                if key not in self.cache:
                    try:
                        check_coverage(
                            self.log, exposure_window(self.frames, index, None, self.frames.lines(size), float(offset))
                        )
                        kernels = tile_kernels(
                            self.log,
                            self.frames,
                            index,
                            self.intrinsics,
                            size,
                            self.grid,
                            self.kernel_size,
                            float(offset),
                            track=self.tracks[row],
                        )
                    except (KernelSupportError, CoverageError):
                        # its blur leaves the support here, or a gap of the log lies in its exposure: not scored
                        self.cache[key] = None
                    else:
                        flat = kernels.reshape(-1, 1, self.kernel_size, self.kernel_size)
                        consistency = spectra_consistency(self.spectra[row], flat).numpy()
                        # A blur the homographies cannot draw (a focal length far too short) scores NaN: not scored.
                        self.cache[key] = consistency if np.isfinite(consistency).all() else None
                if self.cache[key] is None:
                    covered[row, column] = False
                else:
                    values[row, :, column] = self.cache[key]
        valid = np.repeat(covered, tiles, axis=0)
        return values.reshape(-1, offsets.size), valid


def tile_blur_consistency(
    images: Sequence[torch.Tensor],
    logs: Sequence[IMULog],
    frames: FrameTimes,
    intrinsics: torch.Tensor,
    time_offset: float,
    indices: Sequence[int] | None = None,
    grid: tuple[int, int] = (3, 4),
    tile_size: int = 128,
    kernel_size: int = 65,
) -> tuple[np.ndarray, np.ndarray]:
    """How well each log's kernels at ``time_offset`` explain each tile's blur, every tile of every
    frame (:func:`spectra_consistency`, the offset search's score; the tiles' spectra computed once
    for all the logs): ``(scores, scored)``, ``(frames · tiles, logs)`` each, in the order of
    ``images``; a frame outside a log, or a tile whose blur leaves ``kernel_size``, is not scored
    (0, ``False``)."""
    indices = frame_indices(images, indices)
    sizes, spectra = [tuple(image.shape[-2:]) for image in images], _frame_spectra(images, grid, tile_size)
    offset, columns = float(time_offset), []
    for log in logs:
        limits = [_offset_range(log, frames, i, frames.lines(size)) for size, i in zip(sizes, indices, strict=True)]
        at = [(offset, offset) if low <= offset <= high else (1.0, 0.0) for low, high in limits]  # (1, 0): none
        scorer = _Scorer(spectra, sizes, log, frames, indices, intrinsics, grid, kernel_size, at, (offset, offset))
        columns.append(scorer.scores(np.array([offset])))
    return np.concatenate([c[0] for c in columns], axis=1), np.concatenate([c[1] for c in columns], axis=1)


def frame_indices(images: Sequence[torch.Tensor], indices: Sequence[int] | None) -> list[int]:
    """Which frame of the capture each image is (``0, 1, …`` by default), checked: one per image."""
    indices = list(range(len(images))) if indices is None else list(indices)
    if len(indices) != len(images) or not images:
        raise ValueError(f"indices must name one frame per image: {len(images)} image(s), {len(indices)} index(es)")
    return indices


def _span(grid: np.ndarray, reading, step: float) -> tuple[float, float]:
    # The candidates as good as the best, widened by half a grid step on each side.
    return float(grid[reading.first]) - step / 2, float(grid[reading.last]) + step / 2


def _tile_means(scores: np.ndarray, valid: np.ndarray) -> np.ndarray:
    # Each tile's mean score over the offsets it was scored at, (tiles, 1): what centring removes.
    return np.where(valid, scores, 0.0).sum(1, keepdims=True) / np.maximum(valid.sum(1, keepdims=True), 1)


def _curve(scores: np.ndarray, valid: np.ndarray) -> np.ndarray:
    counts = valid.sum(0)
    return np.where(counts > 0, np.where(valid, scores, 0.0).sum(0) / np.maximum(counts, 1), -np.inf)


def _check_search(images, log, frames, indices, search, step, tile_size, kernel_size, widen):
    # The offsets at which each frame lies inside the log, and their union; a search none reaches
    # is an error that says which offsets the log allows.
    low, high = search
    if not high > low or not step > 0:
        raise ValueError(f"search must be (low, high) with low < high and step > 0, got {search}, step {step}")
    check_int("tile_size", tile_size, kernel_size)
    check_int("widen", widen, 0)
    for image in images:
        check_image("images", image)
    limits = [
        _offset_range(log, frames, index, frames.lines(tuple(image.shape[-2:])))
        for image, index in zip(images, indices, strict=True)
    ]
    allowed = (min(lo for lo, _ in limits), max(hi for _, hi in limits))
    if not any(lo <= high and hi >= low for lo, hi in limits):
        raise ValueError(
            f"no frame lies inside the IMU log {log.source} at any offset in {tuple(search)} s; "
            f"the log allows offsets in [{allowed[0]:.4f}, {allowed[1]:.4f}] s"
        )
    return limits, allowed


def _fine_estimate(scorer: _Scorer, best: float, step: float, search, means, interval):
    # A grid five times finer over ±1 step around the best, centred with the coarse tile means (so
    # the two grids share one curve), and the parabola's vertex on it, kept inside the interval.
    fine = np.unique(np.clip(np.arange(best - step, best + step + 1e-12, step / 5), *search))
    fine_raw, fine_valid = scorer.scores(fine)
    fine_scores = np.where(fine_valid, fine_raw - means, 0.0)
    estimate = float(np.clip(parabola_peak(fine, _curve(fine_scores, fine_valid)), *interval))
    return fine, fine_scores, fine_valid, estimate


def _widening_search(
    scorer: _Scorer, search: tuple[float, float], step: float, reach, z, max_interval, resolution, prior: float
):
    # The coarse curve over `search`, widened by its first width on a side where the optimum
    # touches it, the interval excludes the prior (evidence against it), and the log (and `widen`,
    # through `reach`) leave room. Returns the grid, the raw per-tile scores, their validity, the
    # curve's reading and the range finally searched.
    low, high = search
    width = high - low
    while True:
        coarse = np.arange(low, high + 1e-12, step)
        raw, valid = scorer.scores(coarse)
        if not valid.any():  # every frame's blur leaves the support (or its exposure a gap of the log)
            raise ValueError(
                f"no tile could be scored at any time offset in [{low:.4f}, {high:.4f}] s: the blur the log "
                f"predicts does not fit kernel_size={scorer.kernel_size} px; check fx/fy and image_size in the "
                "calibration, the gyroscope's unit and the exposure"
            )
        scores = np.where(valid, raw - _tile_means(raw, valid), 0.0)
        reading = read_score_curve(scores, valid, z, max_interval, resolution)
        scored = np.flatnonzero(valid.any(0))
        at_low, at_high = reading.first <= scored[0], reading.last >= scored[-1]
        prior_index = int(np.argmin(np.abs(coarse - prior)))
        evidence = bool(reading.reason) and not reading.first <= prior_index <= reading.last
        grow_low = evidence and at_low and low > reach[0] + 1e-12
        grow_high = evidence and at_high and high < reach[1] - 1e-12
        if not (grow_low or grow_high):
            return coarse, raw, valid, reading, (low, high)
        low = max(low - width, reach[0]) if grow_low else low
        high = min(high + width, reach[1]) if grow_high else high


def _reason(reading, valid: np.ndarray, coarse: np.ndarray, prior: float, searched, widen: int) -> str:
    # Why the curve does not pin the offset down ("" when it does), and why the search stopped.
    scored = np.flatnonzero(valid.any(0))
    at_low, at_high = reading.first <= scored[0], reading.last >= scored[-1]
    reason, scored_at_best = reading.reason, int(valid[:, reading.best].sum())
    if not reason and scored_at_best < 3:  # too few tiles for a paired spread
        reason = f"only {scored_at_best} tile(s) scored at the best offset (too few frames inside the log there)"
    text = f"searched [{searched[0] * 1000:.1f}, {searched[1] * 1000:.1f}] ms"
    if reason and (at_low or at_high):
        prior_index = int(np.argmin(np.abs(coarse - prior)))
        if reading.first <= prior_index <= reading.last:
            reason += f"; {text}, no wider: the prior is as good as the best"
        else:
            reason += f"; {text}, as wide as the IMU log and widen={widen} allow"
    return reason


def _per_frame_readings(scores, valid, coarse, step, indices, tiles, z, max_interval, resolution) -> list[dict]:
    # Each frame's own reading of its tiles' coarse curve, refined by its parabola (the fine grid
    # follows the burst's best), for offsets that may drift over a burst.
    per_frame = []
    for row, index in enumerate(indices):
        rows = slice(row * tiles, (row + 1) * tiles)
        if not valid[rows].any():
            continue
        own = read_score_curve(scores[rows], valid[rows], z, max_interval, resolution)
        own_interval = _span(coarse, own, step)
        own_best = float(np.clip(parabola_peak(coarse, _curve(scores[rows], valid[rows])), *own_interval))
        per_frame.append(
            {
                "frame": index,
                "time_offset": own_best,
                "interval": own_interval,
                "observable": not own.reason,
                "reason": own.reason,
            }
        )
    return per_frame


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
    widen: int = 3,
    z: float = 2.0,
    max_interval: float = 0.5,
    resolution: float = 1e-3,
    prior: float | None = None,
) -> OffsetEstimate:
    """The camera–IMU time offset that makes the predicted kernels explain the frames' blur best.

    Args:
        images: grey blurred frames ``(1, 1, H, W)`` at the working scale of ``intrinsics``.
        log: gyroscope log in the camera frame.
        frames: timing of every frame of the capture (camera clock).
        intrinsics: ``(3, 3)`` at the working scale.
        indices: which frame of ``frames`` each image is (default ``0, 1, …``).
        search: ``(low, high)`` offsets to search first, seconds.
        step: coarse grid step, seconds (the refinement uses ``step / 5``).
        grid: ``(rows, cols)`` of tiles per frame.
        tile_size: side of each scored tile (≥ ``kernel_size``).
        kernel_size: odd kernel support at the working scale.
        widen: how many times the search may grow by its first width on a side where the optimum
            sits at the end (0: never).
        z, max_interval, resolution: the curve's reading (:func:`imuedge.score_curve.read_score_curve`;
            consistency differences below ``resolution`` are ties).
        prior: the offset used where the curve does not pin it down (``None``: the search's centre).

    ``ValueError`` when no frame lies inside the IMU log at any offset of ``search`` (it says
    which offsets the log allows). A frame whose blur leaves ``kernel_size`` at some offset is not
    scored there.
    """
    indices = frame_indices(images, indices)
    low, high = float(search[0]), float(search[1])
    prior = (low + high) / 2 if prior is None else float(prior)
    limits, allowed = _check_search(images, log, frames, indices, (low, high), step, tile_size, kernel_size, widen)
    prior = float(np.clip(prior, *allowed))  # a prior the log cannot cover at all would leave no frame
    reach = (max(low - widen * (high - low), allowed[0]), min(high + widen * (high - low), allowed[1]))
    sizes = [tuple(image.shape[-2:]) for image in images]
    spectra = _frame_spectra(images, grid, tile_size)
    scorer = _Scorer(spectra, sizes, log, frames, indices, intrinsics, grid, kernel_size, limits, reach)
    coarse, raw, valid, reading, (low, high) = _widening_search(
        scorer, (low, high), step, reach, z, max_interval, resolution, prior
    )
    means, best_score = _tile_means(raw, valid), float(raw[valid[:, reading.best], reading.best].mean())
    scores = np.where(valid, raw - means, 0.0)
    best, interval = float(coarse[reading.best]), _span(coarse, reading, step)
    reason = _reason(reading, valid, coarse, prior, (low, high), widen)
    fine, fine_scores, fine_valid, estimate = _fine_estimate(scorer, best, step, (low, high), means, interval)
    tiles = grid[0] * grid[1]
    per_frame = _per_frame_readings(scores, valid, coarse, step, indices, tiles, z, max_interval, resolution)
    offsets = np.concatenate((coarse, fine))
    every = np.concatenate((scores, fine_scores), axis=1)
    every_valid = np.concatenate((valid, fine_valid), axis=1)
    order = np.argsort(offsets, kind="stable")
    counts = every_valid[::tiles].sum(0)  # one row per frame
    return OffsetEstimate(
        time_offset=prior if reason else estimate,
        interval=interval,
        observable=not reason,
        reason=reason,
        search=(float(low), float(high)),
        frames=tuple(entry["frame"] for entry in per_frame),
        per_frame=tuple(per_frame),
        offsets=tuple(float(v) for v in offsets[order]),
        scores=tuple(float(v) for v in _curve(every, every_valid)[order]),
        frame_counts=tuple(int(v) for v in counts[order]),
        prior=prior,
        best=estimate,
        source="prior" if reason else "estimated",
        best_score=best_score,
    )


#: The factors on the rates :func:`estimate_kernel_scale` tries by default (0.6 … 1.6, steps of 0.05).
KERNEL_SCALES = tuple(round(0.6 + 0.05 * i, 2) for i in range(21))


@dataclasses.dataclass(frozen=True)
class KernelScaleEstimate:
    """Result of :func:`estimate_kernel_scale`: the factor on the rates whose kernels explain the blur best.

    ``interval`` holds the factors as good as the best (paired over tiles); ``observable`` is false,
    with ``reason``, when the curve does not pin it down. ``scales`` and ``scores`` are the curve.
    """

    gyro_scale: float
    interval: tuple[float, float]
    observable: bool
    reason: str
    scales: tuple[float, ...]
    scores: tuple[float, ...]


def estimate_kernel_scale(
    images: Sequence[torch.Tensor],
    log: IMULog,
    frames: FrameTimes,
    intrinsics: torch.Tensor,
    time_offset: float,
    indices: Sequence[int] | None = None,
    scales: Sequence[float] | None = None,
    grid: tuple[int, int] = (3, 4),
    tile_size: int = 128,
    kernel_size: int = 65,
    z: float = 2.0,
    resolution: float = 1e-3,
) -> KernelScaleEstimate:
    """The gyro scale (a gain or focal-length error) whose kernels best explain the frames' blur.

    The same score as the time offset (:func:`spectra_consistency` of every tile of every frame),
    over a grid of factors on the angular rates at a fixed ``time_offset``. A blur's length is seen
    in its spectrum's stripes even when the rotation rate hardly changes, so this factor is
    observable where the offset is not; it can differ from the factor that registers consecutive
    frames best (:func:`imuedge.real.estimate_gyro_scale`), e.g. when the exposure time is off.

    Args:
        images, log, frames, intrinsics, indices, grid, tile_size, kernel_size: as
            :func:`estimate_time_offset`; frames outside the log at ``time_offset`` are left out.
        time_offset: ``camera_time = imu_time + time_offset``.
        scales: candidate factors (default :data:`KERNEL_SCALES`).
        z, resolution: the curve's reading (:func:`imuedge.score_curve.read_score_curve`).
    """
    indices = frame_indices(images, indices)
    candidates = np.asarray(KERNEL_SCALES if scales is None else scales, dtype=float)
    if candidates.size < 3 or not (np.diff(candidates) > 0).all() or not (candidates > 0).all():
        raise ValueError(f"scales must be ≥ 3 increasing positive factors, got {list(candidates)}")
    offset = np.array([float(time_offset)])
    pairs = list(zip(images, indices, strict=True))
    ranges = [_offset_range(log, frames, i, frames.lines(tuple(im.shape[-2:]))) for im, i in pairs]
    kept = [pair for pair, (low, high) in zip(pairs, ranges, strict=True) if low <= offset[0] <= high]
    if not kept:
        raise ValueError(f"no frame lies inside the IMU log {log.source} at time_offset={time_offset:.4f} s")
    images, indices = [image for image, _ in kept], [index for _, index in kept]
    logs = [scale_rates(log, float(scale)) for scale in candidates]  # the tiles' spectra are the same for all
    tiles = {"grid": grid, "tile_size": tile_size, "kernel_size": kernel_size}
    scores, valid = tile_blur_consistency(images, logs, frames, intrinsics, offset[0], indices, **tiles)
    if not valid.any():
        raise ValueError(f"no tile's blur fits kernel_size={kernel_size} at any of the scales; raise kernel_size")
    reading = read_score_curve(scores, valid, z, 0.5, resolution)
    steps = np.diff(candidates)
    low = candidates[reading.first] - (steps[reading.first - 1] if reading.first else steps[0]) / 2
    high = candidates[reading.last] + (steps[reading.last] if reading.last < steps.size else steps[-1]) / 2
    curve = _curve(scores, valid)
    best = parabola_peak(candidates, curve) if np.allclose(steps, steps[0]) else float(candidates[reading.best])
    return KernelScaleEstimate(
        gyro_scale=float(np.clip(best, low, high)),
        interval=(float(low), float(high)),
        observable=reading.observable,
        reason=reading.reason,
        scales=tuple(float(v) for v in candidates),
        scores=tuple(float(v) for v in curve),
    )
