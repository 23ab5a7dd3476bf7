"""A video clip as a capture: each frame timed by its timestamp, the gyro from the clip's telemetry.

Frame timing. Frame ``i``'s exposure of its first line starts at its presentation time on the
clip's clock, ``start[i] = pts[i] · time_base`` (:func:`imuedge.real.video.probe_clip`), the
``time_offset`` convention of :mod:`imuedge.imu.timing` then relating that clock to the gyro's.
Why the start: a camera stamps a frame when its capture begins (Android's ``SENSOR_TIMESTAMP``,
which its encoders carry into the presentation times, is the start of the first row's exposure),
and Gyroflow's ``.gcsv`` logs count from the clip's first frame on the same clock. Whatever a
camera does instead is a constant shift of every frame (the pts are evenly spaced by the frame
interval either way), which is exactly what ``time_offset=auto`` estimates; only the differences
between frames' pts must be right, and they are the container's own.

Each frame's exposure: ``exposure_s=`` on the command line where given, else the camera's
per-frame value from the telemetry (:func:`imuedge.imu.telemetry.read_clip_telemetry`), else the
run refuses to start. The readout: the calibration's ``readout_s``, else the telemetry's (a
``.gcsv``'s ``frame_readout_time``), else refused. The gyro: ``imu_log=`` where given, else the
clip's telemetry (a ``.gcsv`` with the clip's name beside it first, as Gyroflow does, else the
one the camera embedded), on the clip's clock in seconds and rad/s.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from imuedge.imu.io import Capture, FrameTimes, read_log_file
from imuedge.real.video import ClipInfo, probe_clip


@dataclasses.dataclass(frozen=True)
class ClipFrame:
    """Frame ``index`` of a clip, where a capture folder has an image file: its ``name`` and ``stem``."""

    clip: Path
    index: int
    pts: int

    @property
    def name(self) -> str:
        return f"{self.clip.name}[{self.index}]"

    @property
    def stem(self) -> str:
        return f"{self.clip.stem}_{self.index:06d}"


@dataclasses.dataclass(frozen=True)
class Clip:
    """A clip read as a capture: its stream (:class:`ClipInfo`), the capture, and where each fact came from.

    ``axes``: the telemetry's or the log's IMU → camera mapping (``None``: it gives none);
    ``sources``: ``{"gyro", "exposure", "readout"}`` in words, with ``camera`` and ``model`` where known.
    """

    info: ClipInfo
    capture: Capture
    axes: str | None
    sources: dict


def _gyro(path: Path, imu_log: Path | None, units: dict):
    # (log, axes, readout, per-frame exposure function or None, sources)
    if imu_log is not None:
        log, facts = read_log_file(imu_log, units)
        return log, facts.axes, facts.readout_s, None, {"gyro": f"imu_log={imu_log}"}
    from imuedge.imu.telemetry import read_clip_telemetry

    telemetry = read_clip_telemetry(path)
    sources = {"gyro": telemetry.source, "camera": telemetry.camera, "model": telemetry.model}
    if telemetry.stabilisation:
        sources["stabilisation"] = telemetry.stabilisation
    return telemetry.imu, telemetry.axes, telemetry.readout_s, telemetry.exposure_s, sources


def _exposure(path: Path, times: np.ndarray, given: float | None, per_frame) -> tuple[np.ndarray, str]:
    if given is not None:
        return np.full(times.shape, float(given)), "exposure_s= (command line)"
    measured = None if per_frame is None else per_frame(times)
    if measured is None:
        raise ValueError(f"input={path}: the clip's metadata gives no exposure time; give exposure_s= (seconds)")
    measured = np.asarray(measured, dtype=np.float64).reshape(-1)
    if measured.shape != times.shape:
        raise ValueError(f"input={path}: the telemetry gives {measured.size} exposure(s) for {times.size} frame(s)")
    return measured, "telemetry (per frame)"


def load_clip(
    path: str | Path,
    readout_s: float | None = None,
    direction: str = "top_to_bottom",
    imu_log: str | Path | None = None,
    units: dict | None = None,
    exposure_s: float | None = None,
) -> Clip:
    """The clip ``path`` as a :class:`Clip` (module docstring): timing from its pts, its gyro and exposure.

    Args:
        path: the video file (anything FFmpeg reads).
        readout_s: the calibration's rolling-shutter readout (``None``: the telemetry's).
        direction: how the readout runs in the stored frames.
        imu_log: a log file that overrides the clip's telemetry.
        units: of a plain CSV ``imu_log`` (:data:`imuedge.imu.io.DEFAULT_UNITS`).
        exposure_s: one exposure for every frame, overriding the telemetry's.
    """
    path = Path(path)
    info = probe_clip(path, f"input={path}")
    log, axes, log_readout, per_frame, sources = _gyro(path, None if imu_log is None else Path(imu_log), units or {})
    exposure, sources["exposure"] = _exposure(path, info.times, exposure_s, per_frame)
    readout = readout_s if readout_s is not None else log_readout
    if readout is None:
        raise ValueError(
            f"input={path}: neither the calibration (readout_s) nor the clip's metadata gives the "
            "rolling-shutter readout time; set readout_s in the calibration file (0 for a global shutter)"
        )
    sources["readout"] = "calibration" if readout_s is not None else "telemetry"
    frames = FrameTimes(info.times, exposure, float(readout), direction)
    images = tuple(ClipFrame(path, index, int(pts)) for index, pts in enumerate(info.pts))
    return Clip(info, Capture(images, frames, log, "video"), axes, sources)
