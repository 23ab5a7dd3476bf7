"""Real IMU logs and frame timings: the readers, and the IMU → camera axis mapping.

The types they return live in :mod:`imuedge.imu.log` (:class:`IMULog`) and :mod:`imuedge.imu.timing`
(:class:`FrameTimes`, :class:`Capture`, exposure windows); they are importable from here too.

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

# The log and frame-timing types live in their own modules; importable from here too.
from imuedge.imu.log import IMULog as IMULog
from imuedge.imu.log import scale_rates as scale_rates
from imuedge.imu.timing import GAP_TOLERANCE as GAP_TOLERANCE
from imuedge.imu.timing import MIN_SAMPLES_PER_EXPOSURE as MIN_SAMPLES_PER_EXPOSURE
from imuedge.imu.timing import READOUT_DIRECTIONS as READOUT_DIRECTIONS
from imuedge.imu.timing import Capture as Capture
from imuedge.imu.timing import CoverageError as CoverageError
from imuedge.imu.timing import FrameTimes as FrameTimes
from imuedge.imu.timing import check_coverage as check_coverage
from imuedge.imu.timing import exposure_window as exposure_window

#: Seconds per unit of the time units the readers accept.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: rad/s per unit of the angular-rate units.
GYRO_UNITS = {"rad/s": 1.0, "deg/s": np.pi / 180.0}
#: m/s² per unit of the acceleration units.
ACCEL_UNITS = {"m/s^2": 1.0, "g": 9.80665}
#: Folder layouts :func:`load_capture` recognises.
LAYOUTS = ("deepgyro", "mars")


#: Angular rates no camera logs, rad/s: a median over the first (1.6 turns per second, sustained), or a
#: 99th percentile over the second (2000 deg/s, a phone or action camera gyroscope's full scale).
#: Rates in deg/s read as rad/s are 57.3 x too large and land here (hand shake of 0.1 rad/s: 5.7).
IMPLAUSIBLE_RATES = (10.0, 35.0)
#: Exposure times a camera makes, seconds: from 1 µs (the fastest electronic shutter) to 4 s.
EXPOSURE_RANGE_S = (1e-6, 4.0)


def check_rates(log: IMULog, fix: str) -> IMULog:
    """``log``, or ``ValueError`` when its rates are more than a camera turns (:data:`IMPLAUSIBLE_RATES`).

    ``fix`` ends the message: how the user tells the reader the rates are in deg/s.
    """
    norms = np.linalg.norm(log.gyro, axis=1)
    median, high = float(np.median(norms)), float(np.percentile(norms, 99))
    if median > IMPLAUSIBLE_RATES[0] or high > IMPLAUSIBLE_RATES[1]:
        raise ValueError(
            f"{log.source}: gyroscope rates of {median:.1f} rad/s (median), {high:.1f} rad/s (99th percentile) "
            f"are more than a camera turns (median over {IMPLAUSIBLE_RATES[0]:g} or over "
            f"{IMPLAUSIBLE_RATES[1]:g} rad/s = 2000 deg/s): they look like deg/s; {fix}"
        )
    return log


def check_exposures(exposure: Sequence[float] | np.ndarray, what: str, unit: str = "s") -> None:
    """``ValueError`` naming ``what`` when an exposure (seconds) lies outside :data:`EXPOSURE_RANGE_S`.

    ``unit`` is the one the file or setting wrote it in; the message names the unit its number looks like.

    Examples:
        >>> check_exposures([0.02], "exposure_s")
        >>> check_exposures([2e-8], "images.txt", "ns")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: images.txt: exposure of frame 0 is 20 ns (2e-08 s), outside ...: 20 looks like ms (0.02 s)
    """
    exposure = np.asarray(exposure, dtype=np.float64).reshape(-1)
    low, high = EXPOSURE_RANGE_S
    bad = np.flatnonzero((exposure < low) | (exposure > high))
    if bad.size == 0:
        return
    frame, value = int(bad[0]), float(exposure[bad[0]])
    raw = value / TIME_UNITS[unit]
    likely = [name for name, seconds in TIME_UNITS.items() if name != unit and 1e-4 <= raw * seconds <= 1.0]
    hint = f": {raw:g} looks like {likely[0]} ({raw * TIME_UNITS[likely[0]]:g} s)" if likely else ""
    raise ValueError(
        f"{what}: exposure of frame {frame} is {raw:g} {unit} ({value:g} s), outside what a camera makes "
        f"({low:g} to {high:g} s){hint}"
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
    log = IMULog(time, gyro[:, 1:], accel, str(path))
    return check_rates(log, "Android sensor events are rad/s: convert the log, or set gyro_scale: 0.017453 (pi/180)")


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


#: Units a CSV header may write in brackets (``gx[deg/s]``, ``Timestamp[nanosec]``, ``t(ms)``), by the
#: name of :data:`TIME_UNITS`, :data:`GYRO_UNITS` or :data:`ACCEL_UNITS` they mean.
HEADER_UNITS = {
    "time": {
        **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), "s"),
        **dict.fromkeys(("ms", "msec", "millisec", "millisecond", "milliseconds"), "ms"),
        **dict.fromkeys(("us", "µs", "μs", "usec", "microsec", "microsecond", "microseconds"), "us"),
        **dict.fromkeys(("ns", "nsec", "nanosec", "nanosecond", "nanoseconds"), "ns"),
    },
    "gyro": {
        **dict.fromkeys(("rad/s", "rad/sec", "rad s^-1", "rps"), "rad/s"),
        **dict.fromkeys(("deg/s", "deg/sec", "dps", "°/s", "degrees/s"), "deg/s"),
    },
    "accel": {**dict.fromkeys(("m/s^2", "m/s²", "m/s2", "m/s/s", "m s^-2"), "m/s^2"), "g": "g"},
}


def _header_unit(path: Path, labels: Sequence[str], kind: str, given: str, default: str) -> str:
    # The unit the header writes for these columns (``gx[deg/s]``), else ``given``. A header unit
    # overrides the default; one that contradicts a unit the caller chose is an error.
    written = set()
    for label in labels:
        match = re.search(r"\[(.*?)\]|\((.*?)\)", label)
        if match:
            text = (match.group(1) or match.group(2) or "").strip()
            if text.lower() not in HEADER_UNITS[kind]:
                known = ", ".join(sorted(set(HEADER_UNITS[kind].values())))
                raise ValueError(f"{path}: column {label.strip()!r}: unknown unit {text!r} (expected one of {known})")
            written.add(HEADER_UNITS[kind][text.lower()])
    if len(written) > 1:
        raise ValueError(f"{path}: the {kind} columns {list(labels)} are in different units {sorted(written)}")
    if not written:
        return given
    unit = written.pop()
    if given != default and given != unit:
        raise ValueError(
            f"{path}: the header says the {kind} column(s) are in {unit} but imu_units.{kind}={given}; "
            f"drop imu_units.{kind} to use the header's unit"
        )
    return unit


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

    A unit the header writes in brackets (``gx[deg/s]``, ``t[ms]``, :data:`HEADER_UNITS`) is the
    column's unit: it replaces the default one and must agree with one given here.

    Args:
        path: the CSV file.
        time_unit: one of :data:`TIME_UNITS`.
        gyro_unit: ``"rad/s"`` or ``"deg/s"``.
        accel_unit: ``"m/s^2"`` or ``"g"``.
    """
    path = _path(path, "IMU log")
    for name, value, table in (("time", time_unit, TIME_UNITS), ("gyro", gyro_unit, GYRO_UNITS)):
        _unit(f"{name}_unit", value, table)
    _unit("accel_unit", accel_unit, ACCEL_UNITS)
    header, rows = _csv_rows(path)
    if not rows:
        raise ValueError(f"{path}: a header but no data rows (expected t, gx, gy, gz[, ax, ay, az] samples)")
    labels: dict[str, list[str]] = {"gyro": []}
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
        labels = {
            kind: [header[names.index(n)] for n in columns]
            for kind, columns in (("time", time_names), ("gyro", _GYRO_COLUMNS), ("accel", accel_present))
        }
        time_unit = _header_unit(path, labels["time"], "time", time_unit, "s")
        gyro_unit = _header_unit(path, labels["gyro"], "gyro", gyro_unit, "rad/s")
        accel_unit = _header_unit(path, labels["accel"], "accel", accel_unit, "m/s^2")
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
    accel = table[:, 4:7] * ACCEL_UNITS[accel_unit] if table.shape[1] == 7 else None
    log = IMULog(table[:, 0] * TIME_UNITS[time_unit], table[:, 1:4] * GYRO_UNITS[gyro_unit], accel, str(path))
    said = header and any("[" in label or "(" in label for label in labels["gyro"])
    fix = "write gx[deg/s], gy[deg/s], gz[deg/s] in the header" if said else "set imu_units.gyro=deg/s"
    return check_rates(log, fix) if gyro_unit == "rad/s" else log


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
    log = IMULog(table[:, 0] * scales["tscale"], table[:, 1:4] * scales["gscale"], accel, str(path))
    return check_rates(log, "the header's gscale is rad/s per unit (0.017453 x the deg/s one)"), header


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
    check_exposures(table[:, 1], str(path), "ns")
    return FrameTimes(table[:, 0], table[:, 1], readout)


def write_deepgyro_timing(folder: str | os.PathLike, frames: FrameTimes, log: IMULog) -> None:
    """The timing files of the DeepGyro layout in ``folder``, what :func:`load_capture` reads back:
    ``images/images.txt`` (``t_ns exposure_ns`` per frame) and ``imu/imu.txt`` (gyroscope events,
    9 decimals). The images, in file order, and the calibration (readout, axes) are the caller's.

    Examples:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> log = IMULog(np.array([0.0, 0.1, 0.2]), np.tile([0.1, -0.2, 0.3], (3, 1)))
        >>> write_deepgyro_timing(folder, FrameTimes([0.05], 0.03, 0.0), log)
        >>> read_deepgyro_frames(folder / "images" / "images.txt", 0.01).exposure.round(9).tolist()
        [0.03]
    """
    folder = Path(folder)
    (folder / "images").mkdir(parents=True, exist_ok=True)
    (folder / "imu").mkdir(parents=True, exist_ok=True)
    timing = [
        f"{round(start * 1e9)} {round(exposure * 1e9)}"
        for start, exposure in zip(frames.start, frames.exposure, strict=True)
    ]
    (folder / "images" / "images.txt").write_text("\n".join(timing) + "\n")
    events = [f"4 {round(t * 1e9)} {w[0]:.9f} {w[1]:.9f} {w[2]:.9f}" for t, w in zip(log.time, log.gyro, strict=True)]
    (folder / "imu" / "imu.txt").write_text("\n".join(events) + "\n")


def read_mars_frames(path: str | os.PathLike) -> FrameTimes:
    """``movie_metadata.csv`` of the MARS logger: timestamp, exposure and readout (ns) per frame."""
    path = _path(path, "frame metadata")
    header, rows = _csv_rows(path)
    names = [_column_name(label) for label in header]
    wanted = {
        "timestamp": "Timestamp[nanosec]",
        "exposure time": "Exposure time[nanosec]",
        "frame readout time": "Frame readout time[nanosec]",
    }
    missing = [label for name, label in wanted.items() if name not in names]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}")
    columns = [names.index(name) for name in wanted]
    table = np.array([_numbers(path, n, [fields[c] for c in columns]) for n, fields in rows]) * 1e-9
    if table.size == 0:
        raise ValueError(f"{path}: no frames listed")
    check_exposures(table[:, 1], str(path), "ns")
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


def load_capture(
    folder: str | os.PathLike,
    readout: float | None = None,
    direction: str = "top_to_bottom",
    units: dict | None = None,
) -> Capture:
    """Frames, timing and IMU log of a capture folder in one of :data:`LAYOUTS`.

    Args:
        folder: the capture folder.
        readout: rolling-shutter readout in seconds; required by the ``deepgyro`` layout (its
            files do not hold it), and overrides the ``mars`` metadata when given.
        direction: how the readout runs in the stored frames (:data:`READOUT_DIRECTIONS`).
        units: ``imu_units`` changed from :data:`DEFAULT_UNITS` (the ``mars`` layout's CSV log;
            its time defaults to ns, the logger's). Android sensor events (``deepgyro``) are in
            rad/s and ns by Android's definition: other units for them are refused.
    """
    folder = Path(folder)
    layout = detect_layout(folder)
    changed = {key: value for key, value in (units or {}).items() if DEFAULT_UNITS.get(key) != value}
    if layout == "deepgyro":
        if changed:
            raise ValueError(
                f"{folder}: imu_units {changed} do not apply: imu/imu.txt holds Android sensor events, "
                "in rad/s and ns by Android's definition (drop imu_units)"
            )
        if readout is None:
            raise ValueError(f"{folder}: the deepgyro layout needs the readout time (calibration 'readout_s')")
        frames = read_deepgyro_frames(folder / "images" / "images.txt", readout)
        imu = read_android_events(folder / "imu" / "imu.txt")
        images = _images(folder / "images")
    else:
        frames = read_mars_frames(folder / "movie_metadata.csv")
        given = {**DEFAULT_UNITS, "time": "ns", **changed}
        imu = read_imu_csv(folder / "gyro_accel.csv", given["time"], given["gyro"], given["accel"])
        images = _images(folder / "video_frames")
    return Capture(images, frames.with_readout(readout, direction), imu, layout)


#: IMU → camera for Gyroflow's standard IMU frame. Gyroflow's documentation ("IMU orientation",
#: gyroflow-docs ``docs/logging/orientation.md``): with the lens forward and level, its x axis points
#: up, y to the left and z backwards; the camera frame here is x right, y down, z forward, so
#: camera = (−y, −x, −z) of it. A ``.gcsv``'s ``orientation`` and telemetry-parser's
#: ``normalized_imu()`` both take a sensor's axes to that frame.
GYROFLOW_TO_CAMERA = "yxz"


def orientation_string(matrix: np.ndarray) -> str:
    """The three letters of a signed permutation matrix (the inverse of :func:`axis_matrix`).

    Examples:
        >>> orientation_string(axis_matrix("yxz") @ axis_matrix("YxZ"))
        'Xyz'
    """
    letters = []
    for row in np.asarray(matrix):
        column = int(np.argmax(np.abs(row)))
        letters.append("XYZ"[column] if row[column] > 0 else "xyz"[column])
    return "".join(letters)


def gyroflow_axes(orientation: str) -> str:
    """IMU → camera of a log in Gyroflow's convention: its ``orientation`` (sensor → Gyroflow's
    standard frame), then :data:`GYROFLOW_TO_CAMERA`."""
    return orientation_string(axis_matrix(GYROFLOW_TO_CAMERA) @ axis_matrix(orientation))


@dataclasses.dataclass(frozen=True)
class LogFacts:
    """What a single log file says about its camera beyond the samples (``None``: it does not say).

    ``axes``: an orientation string for :func:`axis_matrix` (a ``.gcsv`` header's ``orientation``
    turned on to the camera frame, :func:`gyroflow_axes`); ``readout_s``: the rolling-shutter
    readout in seconds (a ``.gcsv``'s ``frame_readout_time``).
    """

    axes: str | None = None
    readout_s: float | None = None


def gcsv_facts(header: dict[str, str]) -> LogFacts:
    """What a ``.gcsv`` header (:func:`read_gcsv`) says of the camera: axes and readout (``None`` where absent)."""
    orientation = header.get("orientation") or None
    readout = header.get("frame_readout_time")  # milliseconds, validated by read_gcsv
    return LogFacts(gyroflow_axes(orientation) if orientation else None, float(readout) * 1e-3 if readout else None)


def _gcsv_entry(path: Path, units: dict) -> tuple[IMULog, LogFacts]:
    log, header = read_gcsv(path)
    return log, gcsv_facts(header)


def _android_entry(path: Path, units: dict) -> tuple[IMULog, LogFacts]:
    return read_android_events(path), LogFacts()


def _csv_entry(path: Path, units: dict) -> tuple[IMULog, LogFacts]:
    return read_imu_csv(path, units["time"], units["gyro"], units["accel"]), LogFacts()


#: Single-log formats by file suffix, each a reader ``(path, units) -> (IMULog, LogFacts)``; any
#: other suffix is read as a plain CSV (:func:`read_imu_csv`, the only one that takes ``units``).
#: A new format is one reader and one entry here.
LOG_FORMATS = {".gcsv": _gcsv_entry, ".txt": _android_entry}
#: The units of a plain CSV log unless told otherwise.
DEFAULT_UNITS = {"time": "s", "gyro": "rad/s", "accel": "m/s^2"}


def read_log_file(path: str | os.PathLike, units: dict | None = None) -> tuple[IMULog, LogFacts]:
    r"""Any single log file by its suffix (:data:`LOG_FORMATS`), with what it says about the camera.

    Examples:
        >>> import tempfile, pathlib
        >>> log_file = pathlib.Path(tempfile.mkdtemp()) / "log.csv"
        >>> _ = log_file.write_text("t,gx,gy,gz\n0,1,0,0\n10,1,0,0\n")
        >>> log, facts = read_log_file(log_file, {"time": "ms", "gyro": "deg/s"})
        >>> log.time.tolist(), round(float(log.gyro[0, 0]), 4), facts
        ([0.0, 0.01], 0.0175, LogFacts(axes=None, readout_s=None))
    """
    path = _path(path, "IMU log")
    return LOG_FORMATS.get(path.suffix.lower(), _csv_entry)(path, {**DEFAULT_UNITS, **(units or {})})


def read_log(
    path: str | os.PathLike, time_unit: str = "s", gyro_unit: str = "rad/s", accel_unit: str = "m/s^2"
) -> IMULog:
    """The samples of :func:`read_log_file` (the units apply to a plain CSV only)."""
    return read_log_file(path, {"time": time_unit, "gyro": gyro_unit, "accel": accel_unit})[0]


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
    check_exposures([exposure], f"photo {photo}: exposure_s={exposure:g}")
    return Capture((photo,), FrameTimes([frame_start], exposure, readout, direction), log, "photo")


def imu_trace(
    log: IMULog,
    window: tuple[float, float],
    use_accel: bool = False,
    dtype: torch.dtype = torch.float64,
    max_gap: float | None = GAP_TOLERANCE,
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
        max_gap: longest step between samples in the window, in sample periods (:func:`check_coverage`).

    Returns:
        ``{"timestamps": (1, T), "gyro": (1, T, 3), "accel": (1, T, 3), "exposure": (1, 2)}``.
    """
    check_coverage(log, window, max_gap=max_gap)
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
