"""Checks that a capture, its log and its calibration describe a camera, made before any work starts.

A log in the wrong unit reads as a valid log: rates in deg/s read as rad/s predict blurs 57 x too
long (kernels of hundreds of pixels, an image smeared), frame times in ms on a log in s leave no
frame inside the log. Each check here names what looks wrong and the unit it looks like.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from imuedge.imu.io import Capture, IMULog, axis_matrix, exposure_window, orientation_string
from imuedge.real.consistency import AxisCheck
from imuedge.real.rolling import blur_lengths

#: Factors between two clocks that a unit mix-up gives, nearest first.
_UNIT_FACTORS = (1e-3, 1e3, 1e-6, 1e6, 1e-9, 1e9)
_SECONDS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def _misread(factor: float) -> str:
    # The unit mix-up that makes a clock `factor` x what it is read as ("ms read as s" for 1e-3),
    # read in s or ns first: the units the settings and the frame files use.
    pairs = [(true, read) for read in ("s", "ns", "ms", "us") for true in _SECONDS]
    true, read = next((t, r) for t, r in pairs if np.isclose(_SECONDS[t] / _SECONDS[r], factor))
    return f"{true} read as {read}"


def _overlaps(capture: Capture, log: IMULog, indices: Sequence[int], lines: int, reach: tuple[float, float]) -> bool:
    # Whether a frame's exposure lies inside the log at some offset of `reach` (its window moves by −offset).
    for index in indices:
        opened, closed = exposure_window(capture.frames, index, None, lines, 0.0)
        # Inside at offset o: opened - o >= the log's start and closed - o <= its end.
        if max(reach[0], closed - log.time[-1]) <= min(reach[1], opened - log.time[0]):
            return True
    return False


def check_clocks(capture: Capture, log: IMULog, indices: Sequence[int], size: tuple[int, int], reach) -> None:
    """``ValueError`` when no frame of ``indices`` lies inside the log at any offset of ``reach``.

    The message gives both clocks' spans and, where a factor of 1000ⁿ puts the frames inside the
    log, the unit the frame times look like in the log's seconds.
    """
    lines = capture.frames.lines(size)
    if _overlaps(capture, log, indices, lines, reach):
        return
    starts = capture.frames.start[list(indices)]
    text = (
        f"no frame lies inside the IMU log {log.source} at any time offset in [{reach[0]:g}, {reach[1]:g}] s: "
        f"the frames start at {starts.min():.6g} to {starts.max():.6g} s, the log spans "
        f"{log.time[0]:.6g} to {log.time[-1]:.6g} s"
    )
    if ((starts >= log.time[0]) & (starts <= log.time[-1])).any():
        raise ValueError(text + "; the frames lie inside it at offset 0: check time_offset or offset_search")
    for factor in _UNIT_FACTORS:
        scaled = starts * factor
        if ((scaled >= log.time[0]) & (scaled <= log.time[-1])).any():
            text += (
                f"; x {factor:g} puts the frame times inside it: they look like {_misread(factor)}, or the "
                f"log's like {_misread(1 / factor)} (check imu_units.time or the frame times' unit)"
            )
            break
    raise ValueError(text)


def _turned(log: IMULog, window: tuple[float, float]) -> float:
    # The angle the camera turns over `window` (the integral of |rate|), radians.
    times = np.linspace(*window, 64)
    rates = np.stack([np.interp(times, log.time, log.gyro[:, axis]) for axis in range(3)], 1)
    return float(np.trapezoid(np.linalg.norm(rates, axis=1), times))


#: A camera turning more than this while exposed (radians, 14 degrees) is rates in deg/s read as rad/s.
TURN_LIMIT = 0.25


def predicted_blurs(log: IMULog, frames, indices, intrinsics, size, grid, time_offset: float) -> dict[int, float]:
    """Per frame of ``indices`` the longest blur (pixels at ``size``) the log predicts over its
    ``grid`` of tiles (:func:`imuedge.real.rolling.blur_lengths`); frames outside the log left out."""
    blurs = {}
    for index in indices:
        try:
            blurs[index] = float(blur_lengths(log, frames, index, intrinsics, size, grid, time_offset).max())
        except ValueError:
            continue  # outside the log at this offset: frames_in_log skips it, with its reason
    return blurs


def check_predicted_blur(
    log: IMULog, capture: Capture, indices: Sequence[int], intrinsics: torch.Tensor, size, time_offset: float
) -> None:
    """``ValueError`` when the blur the log predicts is longer than half the frame's diagonal (median over frames).

    No photo worth deblurring moves that far while exposed; rates 57 x too large (deg/s read as
    rad/s) do. The message says which unit the rates then look like.
    """
    blurs = predicted_blurs(log, capture.frames, indices, intrinsics, size, (2, 2), time_offset)
    if not blurs:
        return
    lines = capture.frames.lines(size)
    lengths = list(blurs.values())
    angles = [_turned(log, exposure_window(capture.frames, index, None, lines, time_offset)) for index in blurs]
    blur, half_diagonal = float(np.median(lengths)), 0.5 * float(np.hypot(*size))
    if not blur > half_diagonal:
        return
    angle = float(np.median(angles))
    likely = (
        f"turning {np.degrees(angle):.0f} degrees while exposed, the rates look like deg/s read as rad/s "
        "(set imu_units.gyro=deg/s for a CSV log, gyro_scale: 0.017453 in the calibration otherwise)"
        if angle > TURN_LIMIT
        else "check the gyroscope's unit, the exposure and fx/fy"
    )
    raise ValueError(
        f"the IMU log {log.source} predicts a blur of {blur:.0f} px (median over the frames) in frames of "
        f"{size[1]}x{size[0]} px, more than half their diagonal: {likely}"
    )


#: What a point kernel (no blur) scores in :func:`imuedge.blur_spectra.spectra_consistency`, and the
#: margin a log's kernels must beat it by: on the twins of the shared captures the offset search's
#: best scored 0.16 (MARS) and 0.50 (SHIELD), on the synthetic capture 0.62, and -0.22 with its
#: x and y axes swapped.
NO_BLUR_SCORE, BLUR_FIT_MARGIN = 0.0, 0.05
#: Below this predicted blur (working pixels, the longest of the frames scored) the kernels are
#: points at the working scale: no score tells them from no blur (the GoPro clip: 0.66 px at most).
CHECKABLE_BLUR_PX = 2.0


def blur_fit(score: float | None, measured_by: str, longest_px: float | None = None) -> dict:
    """Whether the blur the log predicts fits the frames: its kernels' score beats no blur's.

    ``score``: the tiles' mean consistency of the kernels with the frames' blur (the offset
    search's best, or the frames' residual blur when the offset is given). Not fitting is a
    warning, not an error: the axes, fx/fy or image_size are likely wrong (each of them leaves
    every other check satisfied), but a scene without texture scores low too. ``longest_px``:
    the longest blur the log predicts on the frames scored, working pixels; under
    :data:`CHECKABLE_BLUR_PX` nothing is checked (``fits`` ``None``, the ``reason`` says why).
    """
    fits = None if score is None or not np.isfinite(score) else bool(score > NO_BLUR_SCORE + BLUR_FIT_MARGIN)
    reason = ""
    if longest_px is not None and longest_px < CHECKABLE_BLUR_PX:
        fits = None
        reason = f"the blur the log predicts (at most {longest_px:.2f} px) is too short to tell from no blur"
    warning = None
    if fits is False:
        warning = (
            f"warning: the blur the IMU log predicts fits the frames no better than no blur ({measured_by} "
            f"{score:.3f}, no blur {NO_BLUR_SCORE:g}): check the calibration's axes, fx/fy and image_size"
        )
    return {
        "score": score,
        "measured_by": measured_by,
        "no_blur_score": NO_BLUR_SCORE,
        "fits": fits,
        "reason": reason,
        "warning": warning,
    }


def check_axes(check: AxisCheck | None, axes, source: str, blur: tuple | None = None) -> None:
    """Refuse a run whose IMU → camera axes register consecutive frames worse than another signed
    permutation of them does (:func:`imuedge.real.consistency.check_axes_against_frames`), or, where
    the frames register alike under both, whose kernels explain the frames' blur worse (``blur``:
    the tiles' mean consistency as given and changed, the tiles, whether the change is better):
    its kernels would be mirrored or turned. ``axes``: the mapping used, ``source`` where it came from."""
    if check is None or not (check.better or (blur is not None and blur[3])):
        return
    given, change = axis_matrix(axes if isinstance(axes, str) else np.asarray(axes)), np.asarray(check.change)
    fixed = orientation_string(change @ given)
    if np.array_equal(np.abs(change), np.eye(3)):
        turned = [axis for axis, sign in zip("xyz", np.diag(change), strict=True) if sign < 0]
        what = f"the camera's {' and '.join(turned)} axis reversed"
    else:
        what = f"the axes mapped as {fixed!r}"
    if check.better:
        evidence = (
            f"consecutive frames register better with {what} (NCC {check.best:.3f} against {check.given:.3f} "
            f"as given, {check.pairs} pairs)"
        )
    else:
        evidence = (
            f"the frames' blur fits {what} better (consistency {blur[1]:.3f} against {blur[0]:.3f} as given, "
            f"{blur[2]} tiles; consecutive frames register alike: NCC {check.best:.3f} against {check.given:.3f})"
        )
    raise ValueError(
        f"axes {axes if isinstance(axes, str) else orientation_string(given)!r} ({source}): {evidence}: "
        f"try axes: {fixed} in the calibration (check_axes=false runs as given)"
    )
