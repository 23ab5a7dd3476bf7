"""What the IMU log leaves uncertain, checked against the frames' own blur: offset, gyro scale, bias, exposure.

The kernels of a real frame come from the gyro log through four quantities the log itself does
not pin down: the camera–IMU time offset, a gain on the rates (a gyro gain or a focal-length
error), a small constant bias per axis, and the exposure time the camera reported.
:func:`refine_motion` corrects them by the criterion the offset search uses
(:func:`imuedge.blur_spectra.spectra_consistency` of each tile with its kernel), over the tiles of
one frame or of a whole burst, and says for each how well the frames determine it.

Corrections (:class:`MotionCorrection`), relative to what the run had: the rates become
``scale · ω − bias`` (camera axes, rad/s), the exposure ``exposure_scale · exposure``, the
rolling shutter's readout ``readout_scale · readout`` (a calibration value too) and the offset
``time_offset + offset``.

Search. Coordinate-wise profiles: each parameter in turn is scored on a grid around its current
value with the others held, read like the offset curve (:func:`imuedge.score_curve.read_score_curve`:
paired over tiles, the interval of candidates within two standard errors of the best) and moved
to the parabola's vertex **only when observable**; a parameter the frames do not determine keeps
its prior value. ``rounds`` passes over the parameters. The profiles are derivative-free on purpose:
kernels come from a pose track sampled on a time grid, so the score is piecewise constant in the
offset at fine steps, and a profile gives its interval directly. The intervals are conditional
on the other parameters' values (profiles, not a joint posterior): a parameter traded against
another (exposure against scale, for a blur along a straight line) reads as wide or not observable.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import torch

from imuedge._checks import check_choice, check_image, check_int
from imuedge.blur_spectra import spectra_consistency, square_tiles, tile_centres, tile_spectra
from imuedge.imu.io import FrameTimes, IMULog, check_coverage, exposure_window
from imuedge.kernels import KernelSupportError
from imuedge.real.rolling import tile_kernels
from imuedge.real.time_offset import frame_indices
from imuedge.score_curve import parabola_peak, read_score_curve

#: Each parameter's search around its current value: (half-width, step), in its own unit.
PROFILES: dict[str, tuple[float, float]] = {
    "offset": (0.008, 0.001),  # s
    "scale": (0.3, 0.05),  # factor
    "exposure_scale": (0.4, 0.05),  # factor
    "readout_scale": (0.5, 0.1),  # factor on the rolling shutter's readout time
    "bias_x": (0.2, 0.04),  # rad/s, camera axes
    "bias_y": (0.2, 0.04),
    "bias_z": (0.2, 0.04),
}


@dataclasses.dataclass(frozen=True)
class MotionCorrection:
    """Corrections to a run's motion model (module docstring); the default changes nothing.

    Examples:
        >>> log = IMULog(np.array([0.0, 0.1]), np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
        >>> corrected, timing = MotionCorrection(scale=2.0, bias_x=0.5, exposure_scale=0.5).apply(
        ...     log, FrameTimes([0.0], 0.04, 0.0))
        >>> corrected.gyro[0].tolist(), timing.exposure.tolist()
        ([1.5, 0.0, 0.0], [0.02])
    """

    offset: float = 0.0
    scale: float = 1.0
    exposure_scale: float = 1.0
    readout_scale: float = 1.0
    bias_x: float = 0.0
    bias_y: float = 0.0
    bias_z: float = 0.0

    def apply(self, log: IMULog, frames: FrameTimes) -> tuple[IMULog, FrameTimes]:
        """The log with corrected rates and the frames with corrected exposures (the offset is added by the caller)."""
        bias = np.array([self.bias_x, self.bias_y, self.bias_z])
        corrected = IMULog(log.time, self.scale * log.gyro - bias, log.accel, log.source)
        timing = FrameTimes(
            frames.start, frames.exposure * self.exposure_scale, frames.readout * self.readout_scale, frames.direction
        )
        return corrected, timing

    def replace(self, **values: float) -> MotionCorrection:
        return dataclasses.replace(self, **values)


@dataclasses.dataclass(frozen=True)
class ParameterReading:
    """One parameter's last profile: its value, the interval as good as it, and whether it is observable."""

    value: float
    interval: tuple[float, float]
    observable: bool
    reason: str
    candidates: tuple[float, ...]
    scores: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class MotionRefinement:
    """Result of :func:`refine_motion`: the correction, each parameter's reading, the score before and after."""

    frames: tuple[int, ...]
    correction: MotionCorrection
    readings: dict[str, ParameterReading]
    score_before: float
    score_after: float

    def as_dict(self) -> dict:
        return {
            "frames": list(self.frames),
            "correction": dataclasses.asdict(self.correction),
            "readings": {
                name: {
                    **dataclasses.asdict(r),
                    "interval": list(r.interval),
                    "candidates": list(r.candidates),
                    "scores": list(r.scores),
                }
                for name, r in self.readings.items()
            },
            "score_before": self.score_before,
            "score_after": self.score_after,
        }


class _FrameScorer:
    # Per-tile consistency of the frames under a correction; the tiles' spectra are computed once.
    def __init__(self, images, log, frames, indices, intrinsics, time_offset, grid, tile_size, kernel_size):
        self.log, self.frames, self.indices = log, frames, list(indices)
        self.intrinsics, self.time_offset, self.grid, self.kernel_size = intrinsics, time_offset, grid, kernel_size
        self.sizes = [tuple(image.shape[-2:]) for image in images]
        self.spectra = [
            tile_spectra(square_tiles(image, tile_centres(*size, *grid), tile_size)[0])
            for image, size in zip(images, self.sizes, strict=True)
        ]
        # Each correction is scored once: a widened grid and the second round meet the same candidates again.
        self.cache: dict[MotionCorrection, np.ndarray | None] = {}

    def scores(self, correction: MotionCorrection) -> np.ndarray | None:
        """``(frames · tiles,)`` scores, or ``None`` where a frame leaves the log or the kernel support."""
        if correction not in self.cache:
            self.cache[correction] = self._score(correction)
        return self.cache[correction]

    def _score(self, correction: MotionCorrection) -> np.ndarray | None:
        log, frames = correction.apply(self.log, self.frames)
        offset = self.time_offset + correction.offset
        values = []
        for index, size, spectra in zip(self.indices, self.sizes, self.spectra, strict=True):
            try:
                check_coverage(log, exposure_window(frames, index, None, frames.lines(size), offset))
                kernels = tile_kernels(log, frames, index, self.intrinsics, size, self.grid, self.kernel_size, offset)
            except (KernelSupportError, ValueError):
                return None
            values.append(spectra_consistency(spectra, kernels.reshape(-1, 1, self.kernel_size, self.kernel_size)))
        return torch.cat(values).numpy()


class _EchoScorer:
    # Per-tile echoes (imuedge.real.echoes) of each frame deblurred under a correction, negated so
    # that higher is better: the kernels whose deblurred frames repeat their edges least.
    def __init__(self, images, log, frames, indices, intrinsics, time_offset, grid, tile_size, kernel_size):
        from imuedge.methods import make_restorer  # the default method, regularised (a filter's noise reads as no echo)

        self.images, self.log, self.frames, self.indices = list(images), log, frames, list(indices)
        self.intrinsics, self.time_offset, self.grid, self.kernel_size = intrinsics, time_offset, grid, kernel_size
        self.restore = make_restorer("hl", {})
        self.cache: dict[MotionCorrection, np.ndarray | None] = {}

    def scores(self, correction: MotionCorrection) -> np.ndarray | None:
        if correction not in self.cache:
            self.cache[correction] = self._score(correction)
        return self.cache[correction]

    def _score(self, correction: MotionCorrection) -> np.ndarray | None:
        from imuedge.real.deblur import rectified_frame
        from imuedge.real.echoes import tile_echoes
        from imuedge.real.rolling import blend_tiles

        log, frames = correction.apply(self.log, self.frames)
        offset = self.time_offset + correction.offset
        values = []
        for index, image in zip(self.indices, self.images, strict=True):
            size = tuple(image.shape[-2:])
            try:
                check_coverage(log, exposure_window(frames, index, None, frames.lines(size), offset))
                kernels = tile_kernels(
                    log, frames, index, self.intrinsics, size, self.grid, self.kernel_size, offset, rectified=True
                )
            except (KernelSupportError, ValueError):
                return None
            source = rectified_frame(image.double(), log, frames, index, self.intrinsics, offset).float()
            deblurred = blend_tiles(source, kernels.float(), self.restore, self.kernel_size // 2 + 16)
            values.append(-tile_echoes(deblurred.double(), self.kernel_size // 2))
        return torch.cat(values).numpy()


#: How :func:`refine_motion` scores a correction: the tiles' spectra against the kernels (fast), or
#: the echoes left in the frames deblurred with them (:mod:`imuedge.real.echoes`; a deblur per candidate).
SCORERS = {"spectra": _FrameScorer, "echoes": _EchoScorer}


def _profile(scorer: _FrameScorer, current: MotionCorrection, name: str, z: float, resolution: float, widen: int):
    # Score `name` on its grid around its current value; where the candidates as good as the best
    # reach an end of the grid and exclude the current value (evidence against it, as the offset
    # search asks), extend the grid on that side by its half-width and score again (`widen` times
    # at most). A flat curve that holds the current value does not widen: the value is kept.
    half, step = PROFILES[name]
    start = getattr(current, name)
    low, high = start - half, start + half
    for _ in range(widen + 1):
        candidates = start + step * np.arange(round((low - start) / step), round((high - start) / step) + 1)
        if name.endswith("scale"):
            candidates = candidates[candidates > 0]
        columns = [scorer.scores(current.replace(**{name: float(value)})) for value in candidates]
        valid = np.array([column is not None for column in columns])
        if valid.sum() < 3:
            return None
        tiles = next(column.size for column in columns if column is not None)
        scores = np.stack([column if column is not None else np.zeros(tiles) for column in columns], axis=1)
        reading = read_score_curve(scores, valid, z, 0.5, resolution)
        curve = np.where(valid, scores.mean(0), -np.inf)
        ends = np.flatnonzero(valid)[[0, -1]]
        current_index = int(np.argmin(np.abs(candidates - start)))
        evidence = not reading.first <= current_index <= reading.last
        grow_low, grow_high = evidence and reading.first <= ends[0], evidence and reading.last >= ends[1]
        if not (grow_low or grow_high):
            break
        low, high = low - half * grow_low, high + half * grow_high
    interval = (float(candidates[reading.first] - step / 2), float(candidates[reading.last] + step / 2))
    value = (
        float(np.clip(parabola_peak(candidates, curve), *interval)) if reading.observable else getattr(current, name)
    )
    return ParameterReading(
        value,
        interval,
        reading.observable,
        reading.reason,
        tuple(float(v) for v in candidates),
        tuple(float(v) for v in curve),
    )


def refine_motion(
    images: Sequence[torch.Tensor],
    log: IMULog,
    frames: FrameTimes,
    intrinsics: torch.Tensor,
    time_offset: float,
    indices: Sequence[int] | None = None,
    parameters: Sequence[str] = tuple(PROFILES),
    start: MotionCorrection | None = None,
    rounds: int = 2,
    widen: int = 2,
    grid: tuple[int, int] = (3, 4),
    tile_size: int = 128,
    kernel_size: int = 65,
    z: float = 2.0,
    resolution: float = 1e-3,
    criterion: str = "spectra",
) -> MotionRefinement:
    """The correction of offset, gyro scale, bias and exposure that best explains the frames' blur (module docstring).

    Args:
        images: grey blurred frames ``(1, 1, H, W)`` at the working scale of ``intrinsics``.
        log: gyroscope log in the camera frame (with the run's gyro scale applied).
        frames: the capture's frame timing (camera clock).
        intrinsics: ``(3, 3)`` at the working scale.
        time_offset: the run's offset, ``camera_time = imu_time + time_offset``.
        indices: which frame of ``frames`` each image is (default ``0, 1, …``).
        parameters: which of :data:`PROFILES` to refine, in this order.
        start: the correction to start from (default: none).
        rounds: passes over ``parameters``.
        widen: how many times a profile whose best sits at an end of its grid moves the grid there.
        grid, tile_size, kernel_size: the tiles scored, as :func:`imuedge.real.estimate_time_offset`.
        z, resolution: the profiles' reading (:func:`imuedge.score_curve.read_score_curve`).
        criterion: one of :data:`SCORERS`; ``echoes`` deblurs every frame at every candidate
            (seconds each at 540 × 960), so refine few parameters with it (the gyro scale).

    ``ValueError`` when the frames cannot be scored at the starting correction (outside the log, or a
    blur larger than ``kernel_size``), or for an unknown parameter.

    """
    check_int("rounds", rounds, 1)
    check_int("widen", widen, 0)
    unknown = [name for name in parameters if name not in PROFILES]
    if unknown:
        raise ValueError(f"parameters must be among {', '.join(PROFILES)}, got {', '.join(unknown)}")
    indices = frame_indices(images, indices)
    for image in images:
        check_image("images", image)
    check_choice("criterion", criterion, list(SCORERS))
    scorer = SCORERS[criterion](images, log, frames, indices, intrinsics, time_offset, grid, tile_size, kernel_size)
    current = start or MotionCorrection()
    before = scorer.scores(current)
    if before is None:
        raise ValueError(
            f"frames {indices} cannot be scored at time_offset={time_offset:.4f} s: outside the IMU log, or a blur "
            f"larger than kernel_size={kernel_size}"
        )
    readings: dict[str, ParameterReading] = {}
    for _ in range(rounds):
        for name in parameters:
            reading = _profile(scorer, current, name, z, resolution, widen)
            if reading is None:
                continue
            readings[name] = reading
            current = current.replace(**{name: reading.value})
    after = scorer.scores(current)
    return MotionRefinement(tuple(indices), current, readings, float(before.mean()), float(after.mean()))


#: Each parameter's value when uncorrected, to tell whether a capture needs the correction.
NEUTRAL = dataclasses.asdict(MotionCorrection())
#: ``refine`` settings of ``imuedge-deblur``: none, one correction for the whole burst, or the burst's
#: correction refined again frame by frame.
REFINE_MODES = ("none", "burst", "frame")


def needed(refinement: MotionRefinement) -> dict[str, bool]:
    """Which parameters the frames move away from their uncorrected value: observable, the interval excluding it."""
    return {
        name: bool(r.observable and not r.interval[0] <= NEUTRAL[name] <= r.interval[1])
        for name, r in refinement.readings.items()
    }


def search_support(kernel_size: int, tile_size: int, image_size: tuple[int, int], room: float = 1.5) -> tuple[int, int]:
    """Kernel support and tile side for the profiles: ``room`` × the run's support, so that the longer
    blurs a profile tries still fit (a candidate whose blur leaves the support is not scored, and a
    best value at the last scored candidate is not observable), tiles a multiple of 32 that hold it,
    within the frame."""
    tile = min(max(tile_size, 32 * math.ceil(kernel_size * room / 32)), *image_size)
    kernel = min(math.ceil(kernel_size * room), tile)
    return kernel - 1 + kernel % 2, tile


def refine_burst(
    images: Sequence[torch.Tensor],
    log: IMULog,
    frames: FrameTimes,
    intrinsics: torch.Tensor,
    time_offset: float,
    indices: Sequence[int],
    per_frame: bool = False,
    **settings,
) -> tuple[MotionRefinement, dict[int, MotionRefinement]]:
    """:func:`refine_motion` over every frame of a burst, then (``per_frame``) each frame from there.

    One correction explains the whole burst first: a gain, a bias and the exposure are the same for
    every frame, and twelve tiles of one frame trade the scale against the exposure more freely.
    With ``per_frame`` each frame is refined again from the burst's correction (one round), for an
    offset that drifts; a parameter a frame does not determine keeps the burst's value. Returns the
    burst's refinement and each frame's (``{}`` without ``per_frame``). ``settings``: those of
    :func:`refine_motion`.
    """
    burst = refine_motion(images, log, frames, intrinsics, time_offset, indices, **settings)
    frame_settings = {**settings, "rounds": 1}
    own = {}
    if per_frame:
        for image, index in zip(images, indices, strict=True):
            own[index] = refine_motion(
                [image], log, frames, intrinsics, time_offset, [index], start=burst.correction, **frame_settings
            )
    return burst, own


def describe_refinement(report: dict) -> str:
    """One line on a report's ``motion_refinement``: each parameter of the burst, its interval, * where needed."""
    burst, parts = report["burst"], []
    for name, reading in burst["readings"].items():
        factor, unit = (1000, " ms") if name == "offset" else (1, "")  # the offset in ms, the rest as stored
        text = f"{name} {factor * reading['value']:.3g}{unit}"
        if reading["observable"]:
            text += " [{:.3g}, {:.3g}]".format(*(factor * v for v in reading["interval"]))
        else:
            text += " (not observable)"
        parts.append(text + (" *" if report["needed"].get(name) else ""))
    if report.get("criterion") == "echoes":  # scored as minus the echoes: lower is fewer
        score = f"echoes {-burst['score_before']:.1f} -> {-burst['score_after']:.1f}"
    else:
        score = f"consistency {burst['score_before']:.3f} -> {burst['score_after']:.3f}"
    return f"motion refined ({report['mode']}, * = needed): {', '.join(parts)}; {score}"
