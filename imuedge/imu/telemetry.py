"""The gyro a video clip carries: a Gyroflow ``.gcsv`` beside it, or the telemetry the camera embedded.

:func:`read_clip_telemetry` looks, in this order (Gyroflow's own order), for

1. ``<clip>.gcsv``, the clip's name with the suffix ``.gcsv`` in the same folder (Gyroflow's
   sidecar convention), read by :func:`imuedge.imu.io.read_gcsv`;
2. the telemetry embedded in the file (GoPro GPMF, Sony, Insta360, DJI, Blackmagic, …, every
   format Gyroflow's ``telemetry-parser`` reads), through ``telemetry_parser.Parser``.

What the parser's output means, and where each fact comes from (telemetry-parser 0.3, the
``bin/python-module`` README and ``src/util.rs::normalized_imu``; Gyroflow's
``src/core/imu_integration`` and ``src/core/stabilization/frame_transform.rs``):

* ``normalized_imu()`` gives per sample ``timestamp_ms`` (milliseconds), ``gyro`` in **deg/s**
  and ``accl`` in **m/s²**: the README says "scaled to deg/s and m/s2", and the source multiplies
  a stream whose stated ``Unit`` is ``rad/s`` by 180/π and one in ``g`` by 9.80665 and leaves
  ``deg/s`` and ``m/s²`` as they are. A stream that states any other unit would pass through
  unconverted, so it is refused here (:data:`GYRO_UNITS_NORMALISED`, :data:`ACCEL_UNITS_NORMALISED`).
* The axes are Gyroflow's standard IMU frame: each camera's own axes turned by the orientation
  the file states (GoPro's ``MTRX``/``ORIN``) or the parser knows for the model (``src/util.rs``
  applies it). Gyroflow's documentation defines that frame (:data:`imuedge.imu.io.GYROFLOW_TO_CAMERA`):
  with the lens forward and level, x points up, y left, z backwards, so the camera frame of
  :mod:`imuedge.geometry` (x right, y down, z forward) is ``(−g_y, −g_x, −g_z)``, the orientation
  ``"yxz"``; Gyroflow's own code agrees (its integrator takes ``(−g_y, g_x, g_z)`` and mirrors x
  into the image). On the shared GoPro MAX clip the accelerometer then points up (−y) while the
  camera walks upright, and the image's horizontal shift between frames follows ``−g_x`` (the pan).
* Timestamps start at 0 with the first gyro sample of the telemetry track, which starts with the
  video (the metadata track and the video share the file's timeline); the gyro's own latency is
  not in the file, which is why ``imuedge-deblur`` searches the offset.
* The rolling-shutter readout where the file states it: GoPro's ``SROT`` ("Sensor Read Out Time
  (in ms)", GoPro's GPMF documentation), which telemetry-parser's GoPro reader takes as the frame
  readout time; its Python module does not expose that, so the tag is read from ``telemetry()``.
* Per-frame exposure comes from the ``Exposure`` stream of ``telemetry()`` where the camera writes
  one (GoPro's ``SHUT``): its ``Data`` in the stated ``Unit``, placed in time by each payload's
  ``TimestampUs`` (microseconds on the gyro's clock: the gyro payloads carry the same stamps).

Everything is on the clip's clock in seconds, rates in rad/s, accelerations in m/s²
(:class:`imuedge.imu.log.IMULog`), the axes still the log's (``axes`` maps them, as a ``.gcsv``'s
``orientation`` does).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from imuedge.imu.io import GYROFLOW_TO_CAMERA, TIME_UNITS, gcsv_facts, read_gcsv
from imuedge.imu.io import orientation_string as orientation_string
from imuedge.imu.log import IMULog

__all__ = ["GYROFLOW_TO_CAMERA", "ClipTelemetry", "orientation_string", "read_clip_telemetry", "sidecar_gcsv"]
#: Gyroscope units a stream may state for ``normalized_imu()`` to return deg/s.
GYRO_UNITS_NORMALISED = ("rad/s", "deg/s", "°/s")
#: Accelerometer units a stream may state for ``normalized_imu()`` to return m/s².
ACCEL_UNITS_NORMALISED = ("g", "m/s²", "m/s^2", "m/s2")
#: Seconds per unit of the exposure units a telemetry stream may state.
EXPOSURE_UNITS = {**TIME_UNITS, "µs": 1e-6, "μs": 1e-6}


@dataclasses.dataclass(frozen=True)
class ClipTelemetry:
    """The motion and exposure record of one clip (:func:`read_clip_telemetry`).

    Attributes:
        imu: the gyro (and accelerometer) log, seconds on the clip's clock, rad/s, m/s².
        axes: IMU → camera orientation (:func:`imuedge.imu.io.axis_matrix`) for :attr:`imu`, or
            ``None`` where the source does not say.
        readout_s: rolling-shutter readout, first to last row, seconds, or ``None``.
        camera, model: the camera's maker and model as the source names them, or ``None``.
        source: what was read (a ``.gcsv`` path, or ``"<clip> (embedded telemetry)"``).
        exposure_times: ``(N,)`` seconds on the clip's clock of the camera's exposure samples, or
            ``None`` where it writes none.
        exposures: ``(N,)`` their exposure times in seconds.
        stabilisation: the camera's own stabilisation where the file says it was on (GoPro's
            ``EISE`` "Y" with ``EISA``, e.g. ``"HS HLevel"``: HyperSmooth), else ``None``. Its frames
            are moved after capture: they move less between frames than the camera turned.
    """

    imu: IMULog
    axes: str | None
    readout_s: float | None
    camera: str | None
    model: str | None
    source: str
    exposure_times: np.ndarray | None = None
    exposures: np.ndarray | None = None
    stabilisation: str | None = None

    def exposure_s(self, frame_times: np.ndarray) -> np.ndarray | None:
        """Per frame the exposure the camera wrote nearest in time to ``frame_times`` (seconds on the
        clip's clock), or ``None`` where it writes none.

        Raises:
            ValueError: a frame lies further than two exposure samples' spacing from any of them
                (the telemetry does not cover it).
        """
        if self.exposures is None or self.exposure_times is None:
            return None
        frame_times = np.asarray(frame_times, dtype=np.float64)
        times = self.exposure_times
        after = np.clip(np.searchsorted(times, frame_times), 1, max(times.size - 1, 1))
        before = after - 1
        nearest = np.where(np.abs(times[after] - frame_times) < np.abs(times[before] - frame_times), after, before)
        spacing = float(np.median(np.diff(times))) if times.size > 1 else np.inf
        distance = np.abs(times[nearest] - frame_times)
        if (distance > 2 * spacing).any():
            worst = int(np.argmax(distance))
            raise ValueError(
                f"{self.source}: no exposure sample near the frame at {frame_times[worst]:.3f} s "
                f"(the exposure record covers {times[0]:.3f}-{times[-1]:.3f} s)"
            )
        return self.exposures[nearest]


def sidecar_gcsv(video_path: str | os.PathLike) -> Path:
    """Where Gyroflow looks for a clip's ``.gcsv``: the clip's path with the suffix ``.gcsv``."""
    return Path(video_path).with_suffix(".gcsv")


def read_clip_telemetry(video_path: str | os.PathLike) -> ClipTelemetry:
    """The gyro, accelerometer and exposures of a clip, from its ``.gcsv`` or its embedded telemetry.

    Raises:
        FileNotFoundError: the clip does not exist.
        ValueError: neither a ``.gcsv`` nor telemetry that ``telemetry-parser`` reads, or telemetry
            whose units or samples are not usable (one line naming the file).
    """
    path = Path(video_path)
    if not path.is_file():
        raise FileNotFoundError(f"video {path} does not exist or is not a file")
    gcsv = sidecar_gcsv(path)
    if gcsv.is_file() and gcsv != path:
        return _from_gcsv(gcsv)
    return _from_embedded(path, gcsv)


def _from_gcsv(path: Path) -> ClipTelemetry:
    log, header = read_gcsv(path)
    facts = gcsv_facts(header)
    return ClipTelemetry(
        imu=log,
        axes=facts.axes,
        readout_s=facts.readout_s,
        camera=header.get("vendor") or None,
        model=header.get("id") or None,
        source=str(path),
    )


def _parser(path: Path, gcsv: Path):
    import telemetry_parser  # the Rust parser is loaded only for a clip

    looked_for = f"no {gcsv.name} beside it and no embedded telemetry that telemetry-parser reads"
    try:
        parser = telemetry_parser.Parser(str(path))
        samples = parser.normalized_imu()
    except (OSError, ValueError, RuntimeError) as error:
        raise ValueError(f"{path}: {looked_for} ({error})") from None
    if not samples:
        raise ValueError(f"{path}: {looked_for} (the telemetry holds no IMU samples)")
    return parser, samples


def _stated_units(streams: list[dict], group: str) -> set[str]:
    return {str(s[group]["Unit"]) for s in streams if isinstance(s.get(group), dict) and "Unit" in s[group]}


def _check_units(path: Path, streams: list[dict]) -> None:
    for group, allowed in (("Gyroscope", GYRO_UNITS_NORMALISED), ("Accelerometer", ACCEL_UNITS_NORMALISED)):
        odd = sorted(_stated_units(streams, group) - set(allowed))
        if odd:
            raise ValueError(
                f"{path}: the telemetry's {group} states unit(s) {odd}, which telemetry-parser does not "
                f"convert (it converts {', '.join(allowed)})"
            )


def _imu(path: Path, samples: list[dict]) -> IMULog:
    gyro_samples = [s for s in samples if s.get("gyro") is not None]
    if len(gyro_samples) < 2:
        raise ValueError(f"{path}: the embedded telemetry holds {len(gyro_samples)} gyroscope samples")
    time = np.array([s["timestamp_ms"] for s in gyro_samples], dtype=np.float64) * 1e-3
    gyro = np.radians(np.array([s["gyro"] for s in gyro_samples], dtype=np.float64))
    accel = None
    if all(s.get("accl") is not None for s in gyro_samples):
        accel = np.array([s["accl"] for s in gyro_samples], dtype=np.float64)
    return IMULog(time, gyro, accel, f"{path} (embedded telemetry)")


def _exposures(path: Path, streams: list[dict], imu: IMULog) -> tuple[np.ndarray, np.ndarray] | None:
    # Each payload's Exposure values, spread from its TimestampUs to the next payload's (the last
    # payload at the previous spacing, a lone one over the gyro's span), on the clock whose zero is
    # the first gyro payload's stamp. None where the camera writes no plain numbers with stamps
    # (then the exposure must come from the command line: nothing is guessed).
    payloads = [s for s in streams if isinstance(s.get("Exposure"), dict) and s["Exposure"].get("Data")]
    if not payloads or any("TimestampUs" not in s["Exposure"] for s in payloads):
        return None
    try:
        values = [np.asarray(s["Exposure"]["Data"], dtype=np.float64) for s in payloads]
    except (TypeError, ValueError):
        return None
    if any(v.ndim != 1 for v in values):
        return None
    units = {str(s["Exposure"].get("Unit", "")) for s in payloads}
    if len(units) != 1 or next(iter(units)) not in EXPOSURE_UNITS:
        raise ValueError(
            f"{path}: the telemetry's exposure unit {sorted(units)} is not one of {sorted(EXPOSURE_UNITS)}"
        )
    values = np.concatenate(values) * EXPOSURE_UNITS[next(iter(units))]
    if not np.isfinite(values).all() or (values <= 0).any():
        raise ValueError(f"{path}: the telemetry's exposure values are not all positive numbers")
    gyro_stamps = [s["Gyroscope"]["TimestampUs"] for s in streams if "TimestampUs" in s.get("Gyroscope", {})]
    zero = gyro_stamps[0] if gyro_stamps else payloads[0]["Exposure"]["TimestampUs"]
    starts = np.array([s["Exposure"]["TimestampUs"] for s in payloads], dtype=np.float64)
    counts = [len(s["Exposure"]["Data"]) for s in payloads]
    spans = list(np.diff(starts))
    last_span = spans[-1] / counts[-2] * counts[-1] if spans else (imu.time[-1] - imu.time[0]) * 1e6
    times = [
        start + np.arange(count) * span / count
        for start, count, span in zip(starts, counts, [*spans, last_span], strict=True)
    ]
    return (np.concatenate(times) - zero) * 1e-6, values


def _payloads(parser) -> list[dict]:
    # telemetry(): per payload of the telemetry track, {group: {tag: value}}.
    try:
        return [payload for payload in parser.telemetry() if isinstance(payload, dict)]
    except (OSError, ValueError, RuntimeError):
        return []


#: GPMF's ``SROT`` tag (sensor readout, ms) as telemetry-parser names an unknown FourCC.
GOPRO_READOUT_TAG = "0x53524f54"
#: GPMF's ``EISE`` (electronic stabilisation on: "Y" / "N") and ``EISA`` (which: "HS HLevel", …).
GOPRO_STABILISATION_TAGS = ("0x45495345", "0x45495341")


def _stabilisation(streams: list[dict]) -> str | None:
    enabled, kind = GOPRO_STABILISATION_TAGS
    for stream in streams:
        tags = stream.get("Default", {})
        if str(tags.get(enabled, "")).strip().upper() == "Y":
            return str(tags.get(kind, "on")).strip() or "on"
    return None


def _readout(path: Path, streams: list[dict]) -> float | None:
    stated = [s["Default"][GOPRO_READOUT_TAG] for s in streams if GOPRO_READOUT_TAG in s.get("Default", {})]
    if not stated:
        return None
    readout_ms = stated[0]
    if isinstance(readout_ms, bool) or not isinstance(readout_ms, int | float) or not 0 <= readout_ms < 1000:
        raise ValueError(f"{path}: the telemetry's sensor readout time (SROT) {readout_ms!r} is not a number of ms")
    return float(readout_ms) * 1e-3 or None


def _from_embedded(path: Path, gcsv: Path) -> ClipTelemetry:
    parser, samples = _parser(path, gcsv)
    streams = _payloads(parser)
    _check_units(path, streams)
    imu = _imu(path, samples)
    exposures = _exposures(path, streams, imu)
    return ClipTelemetry(
        imu=imu,
        axes=GYROFLOW_TO_CAMERA,
        readout_s=_readout(path, streams),
        camera=parser.camera or None,
        model=parser.model or None,
        source=f"{path} (embedded telemetry)",
        exposure_times=None if exposures is None else exposures[0],
        exposures=None if exposures is None else exposures[1],
        stabilisation=_stabilisation(streams),
    )
