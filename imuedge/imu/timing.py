"""When each frame and each of its lines was exposed: :class:`FrameTimes`, :class:`Capture`, exposure windows.

Clock convention (issue 12): ``camera_time = imu_time + time_offset``. Line ``r`` of the ``L``
lines of frame ``i`` (``L = H`` rows for a vertical readout, ``W`` columns for a horizontal one,
:meth:`FrameTimes.lines`) is exposed on the IMU clock from ``start[i] + r · readout[i] / L −
time_offset`` for ``exposure[i]`` seconds (:func:`exposure_window`); :func:`check_coverage` says
whether a log covers a window. The readers of :mod:`imuedge.imu.io` build these.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from imuedge.imu.log import IMULog

#: Directions a rolling-shutter readout can run in the stored frame: the first line read is the
#: top row, the bottom row, the left column or the right column.
READOUT_DIRECTIONS = ("top_to_bottom", "bottom_to_top", "left_to_right", "right_to_left")
#: Fewest gyroscope samples that must fall inside (or bracket) an exposure window.
MIN_SAMPLES_PER_EXPOSURE = 2
#: Longest step between two samples inside (or bracketing) a window, in the log's median sample
#: periods: beyond it the motion there is not measured, and interpolating across it is a guess.
GAP_TOLERANCE = 4.0


class CoverageError(ValueError):
    """A log does not cover a window: it lies outside the log, or the log has a gap inside it."""


@dataclasses.dataclass(frozen=True)
class FrameTimes:
    """Exposure timing of a sequence of frames, camera clock, seconds.

    Attributes:
        start: ``(F,)`` exposure start of the first line.
        exposure: ``(F,)`` exposure time of each line.
        readout: ``(F,)`` rolling-shutter readout, first line to last line (0 = global shutter).
        direction: how the readout runs in the stored frame, one of :data:`READOUT_DIRECTIONS`
            (module docstring).
    """

    start: np.ndarray
    exposure: np.ndarray
    readout: np.ndarray
    direction: str = "top_to_bottom"

    def __post_init__(self) -> None:
        start = np.asarray(self.start, dtype=np.float64).reshape(-1)
        count = start.size
        for name in ("exposure", "readout"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=np.float64).reshape(-1), (count,)).copy()
            object.__setattr__(self, name, value)
        object.__setattr__(self, "start", start)
        if count == 0:
            raise ValueError("frame times must describe at least one frame")
        for name in ("start", "exposure", "readout"):
            if not np.isfinite(getattr(self, name)).all():
                raise ValueError(f"frame {name} times contain NaN or Inf")
        if not (self.exposure > 0).all():
            frame = int(np.flatnonzero(self.exposure <= 0)[0])
            raise ValueError(f"exposure of frame {frame} must be > 0 s, got {self.exposure[frame]}")
        if not (self.readout >= 0).all():
            frame = int(np.flatnonzero(self.readout < 0)[0])
            raise ValueError(f"readout of frame {frame} must be >= 0 s, got {self.readout[frame]}")
        if self.direction not in READOUT_DIRECTIONS:
            choices = ", ".join(READOUT_DIRECTIONS)
            raise ValueError(f"readout direction must be one of {choices}, got {self.direction!r}")

    def __len__(self) -> int:
        return int(self.start.size)

    def with_readout(self, readout: float | None = None, direction: str | None = None) -> FrameTimes:
        """The same frames with another readout time and/or direction (``None`` keeps the current one)."""
        return FrameTimes(
            self.start,
            self.exposure,
            self.readout if readout is None else readout,
            self.direction if direction is None else direction,
        )

    def lines(self, image_size: tuple[int, int]) -> int:
        """How many lines the readout runs over in a frame of ``image_size = (H, W)``: H or W."""
        return int(image_size[0] if self.direction in ("top_to_bottom", "bottom_to_top") else image_size[1])

    def line_of(self, points: torch.Tensor, image_size: tuple[int, int]) -> torch.Tensor:
        """The (fractional) readout line of pixels ``points = (..., 2)`` ``(x, y)``: 0 is read first."""
        height, width = image_size
        x, y = points[..., 0], points[..., 1]
        return {
            "top_to_bottom": y,
            "bottom_to_top": height - 1 - y,
            "left_to_right": x,
            "right_to_left": width - 1 - x,
        }[self.direction]


@dataclasses.dataclass(frozen=True)
class Capture:
    """Frames with their timing and the IMU log that covers them."""

    images: tuple[Path, ...]
    frames: FrameTimes
    imu: IMULog
    layout: str

    def __post_init__(self) -> None:
        if len(self.images) != len(self.frames):
            raise ValueError(
                f"{self.layout} capture: {len(self.images)} image file(s) but timing for {len(self.frames)} frame(s)"
            )


def exposure_window(
    frames: FrameTimes, index: int, rows: tuple[float, float] | None = None, height: int = 1, time_offset: float = 0.0
) -> tuple[float, float]:
    """``(open, close)`` on the IMU clock of frame ``index``'s lines ``rows`` (the whole frame by default).

    Line ``r`` of ``height`` lines opens at ``start + r · readout / height − time_offset`` and stays
    open ``exposure`` seconds; a band of lines ``(r0, r1)`` spans from ``r0``'s open to ``r1``'s
    close. ``rows=None`` is ``(0, height − 1)``, the window that every line's exposure lies in.
    ``height`` is the number of readout lines, :meth:`FrameTimes.lines` (the frame's height for a
    vertical readout, its width for a horizontal one).
    """
    if not 0 <= index < len(frames):
        raise IndexError(f"frame index {index} out of range for {len(frames)} frame(s)")
    first, last = (0.0, height - 1.0) if rows is None else rows
    line_time = frames.readout[index] / max(height, 1)
    opened = frames.start[index] + first * line_time - time_offset
    closed = frames.start[index] + last * line_time + frames.exposure[index] - time_offset
    return float(opened), float(closed)


def check_coverage(
    log: IMULog, window: tuple[float, float], what: str = "exposure", max_gap: float | None = GAP_TOLERANCE
) -> None:
    """Raise :class:`CoverageError` unless the log spans ``window`` with enough samples to integrate it.

    Enough: two samples inside or bracketing it, none of their steps over ``max_gap`` median sample
    periods (a gap of missing samples; ``None``: not checked, for a span that holds many exposures).
    """
    opened, closed = window
    if opened < log.time[0] or closed > log.time[-1]:
        raise CoverageError(
            f"{what} [{opened:.6f}, {closed:.6f}] s (IMU clock) lies outside the IMU log {log.source}, which spans "
            f"[{log.time[0]:.6f}, {log.time[-1]:.6f}] s; check time_offset or drop the frame"
        )
    # Samples inside the window plus the two that bracket it.
    inside = int(((log.time > opened) & (log.time < closed)).sum()) + 2
    if inside < MIN_SAMPLES_PER_EXPOSURE:
        raise CoverageError(f"{what} [{opened:.6f}, {closed:.6f}] s has only {inside} IMU sample(s) around it")
    first = max(int(np.searchsorted(log.time, opened, side="right")) - 1, 0)
    last = min(int(np.searchsorted(log.time, closed, side="left")), log.time.size - 1)
    steps = np.diff(log.time[first : last + 1])
    if max_gap is not None and steps.size and steps.max() > max_gap * log.period:
        where = first + int(np.argmax(steps))
        raise CoverageError(
            f"{what} [{opened:.6f}, {closed:.6f}] s: the IMU log {log.source} has a gap of {steps.max() * 1000:.0f} ms "
            f"(no sample from {log.time[where]:.6f} to {log.time[where + 1]:.6f} s; one every "
            f"{log.period * 1000:.1f} ms elsewhere, {max_gap:g} periods tolerated)"
        )
