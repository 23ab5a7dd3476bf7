"""Real IMU logs and frame timings: readers, axis mapping and exposure windows.

Every reader returns the same two objects, so the rest of the library never sees a file format:

* :class:`IMULog`: gyroscope samples (float64 seconds, rad/s) and, when the log has them,
  accelerometer samples resampled onto the gyroscope's times (m/s², **as recorded**: phones
  include gravity). Axes are the sensor's until :func:`remap_axes` turns them into the camera
  frame of :mod:`imuedge.geometry` (x right, y down, z forward).
* :class:`FrameTimes`: per frame the exposure start of the **first line**, the exposure time and
  the rolling-shutter readout time (first to last line), in seconds on the camera clock, and the
  direction the readout runs in the stored frame (:data:`READOUT_DIRECTIONS`): a sensor reads its
  own rows top to bottom, but a phone that stores a portrait frame has turned the sensor by 90°,
  so there the lines are the frame's columns.

Clock convention (issue 12): ``camera_time = imu_time + time_offset``. Line ``r`` of the ``L``
lines of frame ``i`` (``L = H`` rows for a vertical readout, ``W`` columns for a horizontal one,
:meth:`FrameTimes.lines`) is exposed on the IMU clock from ``start[i] + r · readout[i] / L −
time_offset`` for ``exposure[i]`` seconds (:func:`exposure_window`).

Gravity. An accelerometer that includes gravity must not be integrated as motion: 9.8 m/s² over
a 20 ms exposure is a 2 mm camera translation, an image shift of ~3 px at 1 m and f = 1500 px,
in a direction that has nothing to do with the shake. :func:`imu_trace` therefore passes zero
acceleration unless asked (gyro only), which is what real-data deblurring uses by default: for
hand shake at scene depths beyond ~1 m the rotation dominates the blur (the residual
acceleration after removing gravity is ~0.1–1 m/s², i.e. 0.03–0.3 px of translation blur at 1 m).

Layouts read by :func:`load_capture`:

* ``deepgyro``: ``images/*.jpg`` + ``images/images.txt`` (``t_ns exposure_ns`` per image, in
  file order) + ``imu/imu.txt`` (Android sensor events ``type t_ns x y z``; 4 = gyroscope,
  1 = accelerometer). The readout time is not in the files: it comes from the calibration.
* ``mars``: ``video_frames/frame<i>.jpg`` + ``movie_metadata.csv`` (MARS logger: timestamp,
  exposure and readout in ns per frame) + ``gyro_accel.csv``.

and single logs: :func:`read_gcsv` (Gyroflow's ``.gcsv``) and :func:`read_imu_csv` (a plain
``t, gx, gy, gz[, ax, ay, az]`` CSV with unit options), or either by suffix with :func:`read_log`;
:func:`load_photo` makes a one-frame capture of a photo, its log and its exposure timing.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

#: Seconds per unit of the time units the readers accept.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: rad/s per unit of the angular-rate units.
GYRO_UNITS = {"rad/s": 1.0, "deg/s": np.pi / 180.0}
#: m/s² per unit of the acceleration units.
ACCEL_UNITS = {"m/s^2": 1.0, "g": 9.80665}
#: Folder layouts :func:`load_capture` recognises.
LAYOUTS = ("deepgyro", "mars")
#: Directions a rolling-shutter readout can run in the stored frame: the first line read is the
#: top row, the bottom row, the left column or the right column.
READOUT_DIRECTIONS = ("top_to_bottom", "bottom_to_top", "left_to_right", "right_to_left")
#: Fewest gyroscope samples that must fall inside (or bracket) an exposure window.
MIN_SAMPLES_PER_EXPOSURE = 2


@dataclasses.dataclass(frozen=True)
class IMULog:
    """A gyroscope log (and optional accelerometer) on one clock.

    Attributes:
        time: ``(T,)`` float64 seconds, strictly increasing.
        gyro: ``(T, 3)`` rad/s.
        accel: ``(T, 3)`` m/s² at the same times, or ``None``; gravity included when the sensor
            includes it (phones do).
        source: the file it was read from (for messages).
    """

    time: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray | None = None
    source: str = "<memory>"

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=np.float64)
        gyro = np.asarray(self.gyro, dtype=np.float64)
        if time.ndim != 1 or time.size < 2:
            raise ValueError(f"{self.source}: an IMU log needs at least 2 gyroscope samples, got {time.size}")
        if gyro.shape != (time.size, 3):
            raise ValueError(f"{self.source}: gyro must have shape ({time.size}, 3), got {gyro.shape}")
        if not (np.isfinite(time).all() and np.isfinite(gyro).all()):
            raise ValueError(f"{self.source}: the gyroscope samples contain NaN or Inf")
        steps = np.diff(time)
        if not (steps > 0).all():
            first = int(np.flatnonzero(steps <= 0)[0])
            raise ValueError(
                f"{self.source}: gyroscope times must be strictly increasing; sample {first + 1} "
                f"({float(time[first + 1]):.6f} s) is not after sample {first} ({float(time[first]):.6f} s)"
            )
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "gyro", gyro)
        if self.accel is not None:
            accel = np.asarray(self.accel, dtype=np.float64)
            if accel.shape != (time.size, 3):
                raise ValueError(f"{self.source}: accel must have shape ({time.size}, 3), got {accel.shape}")
            if not np.isfinite(accel).all():
                raise ValueError(f"{self.source}: the accelerometer samples contain NaN or Inf")
            object.__setattr__(self, "accel", accel)

    @property
    def rate_hz(self) -> float:
        """Median gyroscope sample rate."""
        return float(1.0 / np.median(np.diff(self.time)))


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
        return {"top_to_bottom": y, "bottom_to_top": height - 1 - y,
                "left_to_right": x, "right_to_left": width - 1 - x}[self.direction]  # fmt: skip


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


def _path(path: str | os.PathLike, what: str) -> Path:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist or is not a file")
    return path


def _unit(name: str, value: str, table: dict[str, float]) -> float:
    if value not in table:
        raise ValueError(f"{name} must be one of {sorted(table)}, got {value!r}")
    return table[value]


def _numbers(path: Path, line_number: int, fields: Sequence[str]) -> list[float]:
    try:
        return [float(field) for field in fields]
    except ValueError:
        raise ValueError(f"{path}: line {line_number}: expected numbers, got {','.join(fields)!r}") from None


def _spaced_rows(path: Path, layout: str) -> list[list[float]]:
    # The numbers of a whitespace-separated file whose lines read `layout` (e.g. "t_ns exposure_ns");
    # blank lines and # comments are skipped.
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        if len(fields) != len(layout.split()):
            raise ValueError(f"{path}: line {number}: expected '{layout}', got {line.strip()!r}")
        rows.append(_numbers(path, number, fields))
    return rows


def _resample(times: np.ndarray, values: np.ndarray, onto: np.ndarray) -> np.ndarray:
    # Accelerometer events come on their own clock ticks: linear interpolation onto the gyro's.
    order = np.argsort(times, kind="stable")
    return np.stack([np.interp(onto, times[order], values[order, axis]) for axis in range(3)], axis=1)


def read_android_events(path: str | os.PathLike) -> IMULog:
    """Android sensor events ``type t_ns x y z`` (space separated; 4 = gyroscope, 1 = accelerometer).

    Other sensor types (magnetometer, …) are skipped. Events are sorted by time.
    """
    path = _path(path, "IMU log")
    rows: dict[int, list[list[float]]] = {}
    for values in _spaced_rows(path, "type t_ns x y z"):
        rows.setdefault(int(values[0]), []).append(values[1:])
    if 4 not in rows:
        raise ValueError(f"{path}: no gyroscope events (sensor type 4) found")
    gyro = np.array(sorted(rows[4]), dtype=np.float64)
    time = gyro[:, 0] * 1e-9
    accel = None
    if 1 in rows:
        raw = np.array(rows[1], dtype=np.float64)
        accel = _resample(raw[:, 0] * 1e-9, raw[:, 1:], time)
    return IMULog(time, gyro[:, 1:], accel, str(path))


def _csv_rows(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    # (header, numbered data rows); the header is the first row that is not all numbers.
    rows = [(n, [f.strip() for f in r]) for n, r in enumerate(csv.reader(path.read_text().splitlines()), start=1)]
    rows = [(n, r) for n, r in rows if r and any(r) and not r[0].startswith("#")]
    if not rows:
        raise ValueError(f"{path}: the file holds no rows")
    header: list[str] = []
    try:
        [float(field) for field in rows[0][1]]
    except ValueError:
        header = rows[0][1]
        rows = rows[1:]
    return header, rows


def _column_name(label: str) -> str:
    # "Timestamp[nanosec]" → "timestamp", " gx[rad/s]" → "gx"
    return re.sub(r"\[.*?\]|\(.*?\)", "", label).strip().lower()


_TIME_COLUMNS = ("t", "time", "timestamp")
_GYRO_COLUMNS = ("gx", "gy", "gz")
_ACCEL_COLUMNS = ("ax", "ay", "az")


def read_imu_csv(
    path: str | os.PathLike,
    time_unit: str = "s",
    gyro_unit: str = "rad/s",
    accel_unit: str = "m/s^2",
) -> IMULog:
    """A plain CSV log: ``t, gx, gy, gz[, ax, ay, az]``, with or without a header row.

    With a header the columns are found by name (``t``/``time``/``timestamp``, ``gx`` …, ``ax`` …;
    case and bracketed units such as ``gx[rad/s]`` ignored) and any other column raises; without
    one they are taken in that order (4 or 7 columns).

    Args:
        path: the CSV file.
        time_unit: one of :data:`TIME_UNITS`.
        gyro_unit: ``"rad/s"`` or ``"deg/s"``.
        accel_unit: ``"m/s^2"`` or ``"g"``.
    """
    path = _path(path, "IMU log")
    time_scale = _unit("time_unit", time_unit, TIME_UNITS)
    gyro_scale = _unit("gyro_unit", gyro_unit, GYRO_UNITS)
    accel_scale = _unit("accel_unit", accel_unit, ACCEL_UNITS)
    header, rows = _csv_rows(path)
    if header:
        names = [_column_name(label) for label in header]
        known = set(_TIME_COLUMNS + _GYRO_COLUMNS + _ACCEL_COLUMNS)
        unknown = [label for label, name in zip(header, names, strict=True) if name not in known]
        if unknown:
            raise ValueError(
                f"{path}: unknown column(s) {unknown}; expected t (or time/timestamp), gx, gy, gz "
                "and optionally ax, ay, az"
            )
        time_names = [name for name in names if name in _TIME_COLUMNS]
        missing = [name for name in _GYRO_COLUMNS if name not in names]
        if len(time_names) != 1 or missing:
            raise ValueError(f"{path}: needs one time column and gx, gy, gz; header is {header}")
        accel_present = [name for name in _ACCEL_COLUMNS if name in names]
        if accel_present and len(accel_present) != 3:
            raise ValueError(f"{path}: has {accel_present} but not all of ax, ay, az")
        order = [names.index(time_names[0])] + [names.index(n) for n in _GYRO_COLUMNS + tuple(accel_present)]
    else:
        width = len(rows[0][1])
        if width not in (4, 7):
            raise ValueError(f"{path}: a CSV without a header needs 4 (t, gx, gy, gz) or 7 columns, got {width}")
        order = list(range(width))
    data = []
    for number, fields in rows:
        if len(fields) != (len(header) if header else len(order)):
            raise ValueError(f"{path}: line {number}: expected {len(header) or len(order)} columns, got {len(fields)}")
        values = _numbers(path, number, fields)
        data.append([values[i] for i in order])
    table = np.array(data, dtype=np.float64)
    accel = table[:, 4:7] * accel_scale if table.shape[1] == 7 else None
    return IMULog(table[:, 0] * time_scale, table[:, 1:4] * gyro_scale, accel, str(path))


def read_gcsv(path: str | os.PathLike) -> tuple[IMULog, dict[str, str]]:
    """A Gyroflow ``.gcsv`` log: header lines ``key,value``, then ``t,gx,gy,gz[,ax,ay,az]`` rows.

    Raw values are scaled by the header's ``tscale`` (seconds per unit), ``gscale`` (rad/s per
    unit) and ``ascale`` (g per unit). The axes are returned as recorded; the header's
    ``orientation`` string (returned with the rest of the header) maps them, via
    :func:`axis_matrix` and :func:`remap_axes`.

    Returns:
        ``(log, header)``; ``frame_readout_time`` in the header is in milliseconds.
    """
    path = _path(path, "gcsv log")
    lines = path.read_text().splitlines()
    if not lines or lines[0].strip() not in ("GYROFLOW IMU LOG", "CAMERA IMU LOG"):
        raise ValueError(f"{path}: not a gcsv file (the first line must be 'GYROFLOW IMU LOG')")
    header: dict[str, str] = {}
    for number, line in enumerate(lines[1:], start=2):
        key, _, value = line.partition(",")
        if key.strip() == "t":
            columns = [_column_name(c) for c in line.split(",")]
            body = lines[number:]
            break
        header[key.strip()] = value.strip()
    else:
        raise ValueError(f"{path}: no data header line starting with 't,' found")
    scales = {}
    for key in ("tscale", "gscale", "ascale"):
        try:
            scales[key] = float(header.get(key, "1" if key != "tscale" else ""))
        except ValueError:
            raise ValueError(f"{path}: header {key} must be a number, got {header.get(key)!r}") from None
    if header.get("frame_readout_time"):
        value = header["frame_readout_time"]
        try:
            readout_ms = float(value)
        except ValueError:
            readout_ms = float("nan")
        if not readout_ms >= 0:
            raise ValueError(f"{path}: header frame_readout_time must be a number of milliseconds >= 0, got {value!r}")
    if columns[:4] != ["t", "gx", "gy", "gz"] or columns[4:] not in ([], ["ax", "ay", "az"]):
        raise ValueError(f"{path}: data columns must be t,gx,gy,gz[,ax,ay,az], got {','.join(columns)}")
    data = []
    for line_number, line in enumerate(body, start=number + 1):
        fields = [f.strip() for f in line.split(",")]
        if not any(fields):
            continue
        if len(fields) != len(columns):
            raise ValueError(f"{path}: line {line_number}: expected {len(columns)} columns, got {len(fields)}")
        data.append(_numbers(path, line_number, fields))
    if not data:
        raise ValueError(f"{path}: no data rows after the header")
    table = np.array(data, dtype=np.float64)
    accel = table[:, 4:7] * scales["ascale"] * ACCEL_UNITS["g"] if table.shape[1] == 7 else None
    return IMULog(table[:, 0] * scales["tscale"], table[:, 1:4] * scales["gscale"], accel, str(path)), header


def axis_matrix(spec: str | Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
    """The ``3 × 3`` matrix ``M`` with ``camera_vector = M @ sensor_vector``.

    Args:
        spec: a matrix, or an orientation string of three letters as Gyroflow writes them: the
            ``i``-th letter names the sensor axis that becomes camera axis ``i``, upper case for
            the same sign and lower case for the opposite one (``"XYZ"`` is the identity,
            ``"YxZ"`` gives ``camera = (sensor_y, −sensor_x, sensor_z)``).

    A matrix must be a signed permutation or a rotation: orthonormal, determinant ±1. A
    determinant of −1 (a reflection) is accepted, since phone logs are sometimes mirrored, but it
    is usually a sign error: the mapping is checked against the photo's blur direction.
    """
    if isinstance(spec, str):
        if len(spec) != 3 or spec.upper() not in {"".join(p) for p in _PERMUTATIONS}:
            raise ValueError(f"orientation must be three letters using each of x, y, z once (e.g. 'YxZ'), got {spec!r}")
        matrix = np.zeros((3, 3))
        for row, letter in enumerate(spec):
            matrix[row, "XYZ".index(letter.upper())] = 1.0 if letter.isupper() else -1.0
        return matrix
    matrix = np.asarray(spec, dtype=np.float64)
    if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
        raise ValueError(f"axis matrix must be a finite 3x3 matrix, got shape {matrix.shape}")
    if not np.allclose(matrix @ matrix.T, np.eye(3), atol=1e-6):
        raise ValueError(f"axis matrix must be orthonormal (a rotation or signed permutation), got {matrix.tolist()}")
    return matrix


_PERMUTATIONS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def remap_axes(log: IMULog, matrix: str | Sequence[Sequence[float]] | np.ndarray) -> IMULog:
    """The log with its gyroscope (and accelerometer) vectors mapped by :func:`axis_matrix`."""
    m = axis_matrix(matrix)
    accel = None if log.accel is None else log.accel @ m.T
    return IMULog(log.time, log.gyro @ m.T, accel, log.source)


def scale_rates(log: IMULog, scale: float) -> IMULog:
    """The log with its angular rates multiplied by ``scale`` (a gyroscope gain, or a focal error)."""
    return IMULog(log.time, log.gyro * scale, log.accel, log.source)


def read_deepgyro_frames(path: str | os.PathLike, readout: float) -> FrameTimes:
    """``images.txt`` of the DeepGyro layout: one ``t_ns exposure_ns`` line per image, in file order.

    Args:
        path: the file.
        readout: rolling-shutter readout time in seconds (from the calibration; not in the file).
    """
    path = _path(path, "frame list")
    rows = _spaced_rows(path, "t_ns exposure_ns")
    if not rows:
        raise ValueError(f"{path}: no frames listed")
    table = np.array(rows) * 1e-9
    return FrameTimes(table[:, 0], table[:, 1], readout)


def read_mars_frames(path: str | os.PathLike) -> FrameTimes:
    """``movie_metadata.csv`` of the MARS logger: timestamp, exposure and readout (ns) per frame."""
    path = _path(path, "frame metadata")
    header, rows = _csv_rows(path)
    names = [_column_name(label) for label in header]
    wanted = {"timestamp": "Timestamp[nanosec]", "exposure time": "Exposure time[nanosec]",
              "frame readout time": "Frame readout time[nanosec]"}  # fmt: skip
    missing = [label for name, label in wanted.items() if name not in names]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}")
    columns = [names.index(name) for name in wanted]
    table = np.array([_numbers(path, n, [fields[c] for c in columns]) for n, fields in rows]) * 1e-9
    if table.size == 0:
        raise ValueError(f"{path}: no frames listed")
    return FrameTimes(table[:, 0], table[:, 1], table[:, 2])


def _natural_key(path: Path) -> tuple:
    # frame10 after frame9
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name))


def _images(folder: Path) -> tuple[Path, ...]:
    images = sorted((p for p in folder.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png")), key=_natural_key)
    if not images:
        raise ValueError(f"{folder}: no .jpg/.jpeg/.png images found")
    return tuple(images)


def detect_layout(folder: str | os.PathLike) -> str:
    """``"deepgyro"`` or ``"mars"`` (module docstring), from the files the folder holds."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"input folder {folder} does not exist or is not a folder")
    if (folder / "images" / "images.txt").is_file() and (folder / "imu" / "imu.txt").is_file():
        return "deepgyro"
    if (folder / "movie_metadata.csv").is_file() and (folder / "gyro_accel.csv").is_file():
        return "mars"
    raise ValueError(
        f"{folder}: unknown layout; expected images/images.txt + imu/imu.txt (deepgyro) "
        "or movie_metadata.csv + gyro_accel.csv + video_frames/ (mars)"
    )


def load_capture(folder: str | os.PathLike, readout: float | None = None, direction: str = "top_to_bottom") -> Capture:
    """Frames, timing and IMU log of a capture folder in one of :data:`LAYOUTS`.

    Args:
        folder: the capture folder.
        readout: rolling-shutter readout in seconds; required by the ``deepgyro`` layout (its
            files do not hold it), and overrides the ``mars`` metadata when given.
        direction: how the readout runs in the stored frames (:data:`READOUT_DIRECTIONS`).
    """
    folder = Path(folder)
    layout = detect_layout(folder)
    if layout == "deepgyro":
        if readout is None:
            raise ValueError(f"{folder}: the deepgyro layout needs the readout time (calibration 'readout_s')")
        frames = read_deepgyro_frames(folder / "images" / "images.txt", readout)
        imu = read_android_events(folder / "imu" / "imu.txt")
        images = _images(folder / "images")
    else:
        frames = read_mars_frames(folder / "movie_metadata.csv")
        imu = read_imu_csv(folder / "gyro_accel.csv", time_unit="ns")
        images = _images(folder / "video_frames")
    return Capture(images, frames.with_readout(readout, direction), imu, layout)


def read_log(path: str | os.PathLike, time_unit: str = "s", gyro_unit: str = "rad/s",
             accel_unit: str = "m/s^2") -> IMULog:  # fmt: skip
    """Any single log file by its suffix: ``.gcsv`` (Gyroflow), ``.txt`` (Android events), else CSV.

    The units apply to the plain CSV only (the other formats carry their own).
    """
    path = _path(path, "IMU log")
    if path.suffix.lower() == ".gcsv":
        return read_gcsv(path)[0]
    if path.suffix.lower() == ".txt":
        return read_android_events(path)
    return read_imu_csv(path, time_unit, gyro_unit, accel_unit)


def load_photo(
    photo: str | os.PathLike,
    log: IMULog,
    frame_start: float,
    exposure: float,
    readout: float = 0.0,
    direction: str = "top_to_bottom",
) -> Capture:
    """A single photo and its log as a one-frame :class:`Capture` (layout ``"photo"``).

    Args:
        photo: the image file.
        log: its IMU log (:func:`read_log`).
        frame_start: exposure start of the first row, seconds on the camera clock.
        exposure: exposure time, seconds.
        readout: rolling-shutter readout, seconds (0: global shutter).
        direction: how the readout runs in the photo (:data:`READOUT_DIRECTIONS`).
    """
    photo = _path(photo, "photo")
    if photo.suffix.lower() not in (".jpg", ".jpeg", ".png"):
        raise ValueError(f"photo {photo} must be a .jpg/.jpeg/.png image")
    return Capture((photo,), FrameTimes([frame_start], exposure, readout, direction), log, "photo")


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


def check_coverage(log: IMULog, window: tuple[float, float], what: str = "exposure") -> None:
    """Raise ``ValueError`` unless the log spans ``window`` with enough samples to integrate it."""
    opened, closed = window
    if opened < log.time[0] or closed > log.time[-1]:
        raise ValueError(
            f"{what} [{opened:.6f}, {closed:.6f}] s (IMU clock) lies outside the IMU log {log.source}, which spans "
            f"[{log.time[0]:.6f}, {log.time[-1]:.6f}] s; check time_offset or drop the frame"
        )
    # Samples inside the window plus the two that bracket it.
    inside = int(((log.time > opened) & (log.time < closed)).sum()) + 2
    if inside < MIN_SAMPLES_PER_EXPOSURE:
        raise ValueError(f"{what} [{opened:.6f}, {closed:.6f}] s has only {inside} IMU sample(s) around it")


def imu_trace(
    log: IMULog,
    window: tuple[float, float],
    use_accel: bool = False,
    dtype: torch.dtype = torch.float64,
) -> dict[str, torch.Tensor]:
    """Keyword arguments of :func:`imuedge.imu_to_kernel` for one exposure window of a real log.

    Times are made relative to the window's opening (float64 before the cast), so phone clock
    values near 1e9 s keep their precision. Only the samples that bracket the window are kept.

    Args:
        log: the log, axes already in the camera frame (:func:`remap_axes`).
        window: ``(open, close)`` on the IMU clock (:func:`exposure_window`).
        use_accel: integrate the accelerometer (needs gravity removed; module docstring); the
            default passes zero acceleration, i.e. rotation-only blur.
        dtype: of ``gyro``/``accel``; timestamps and exposure are float64.

    Returns:
        ``{"timestamps": (1, T), "gyro": (1, T, 3), "accel": (1, T, 3), "exposure": (1, 2)}``.
    """
    check_coverage(log, window)
    opened, closed = window
    first = max(int(np.searchsorted(log.time, opened, side="right")) - 1, 0)
    last = min(int(np.searchsorted(log.time, closed, side="left")) + 1, log.time.size)
    times = log.time[first:last] - opened
    gyro = log.gyro[first:last]
    if use_accel:
        if log.accel is None:
            raise ValueError(f"use_accel=True but the IMU log {log.source} has no accelerometer")
        accel = log.accel[first:last]
    else:
        accel = np.zeros_like(gyro)
    return {
        "timestamps": torch.from_numpy(times).unsqueeze(0),
        "gyro": torch.from_numpy(gyro).to(dtype).unsqueeze(0),
        "accel": torch.from_numpy(accel).to(dtype).unsqueeze(0),
        "exposure": torch.tensor([[0.0, closed - opened]], dtype=torch.float64),
    }
