"""Readers of real IMU logs and frame timings (imuedge.imu.io)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from imuedge import imu_to_kernel, pinhole_intrinsics
from imuedge.imu.io import (
    DEFAULT_UNITS,
    CoverageError,
    FrameTimes,
    IMULog,
    axis_matrix,
    check_coverage,
    detect_layout,
    exposure_window,
    imu_trace,
    load_capture,
    load_photo,
    read_android_events,
    read_deepgyro_frames,
    read_gcsv,
    read_imu_csv,
    read_log_file,
    read_mars_frames,
    remap_axes,
)
from imuedge.kernels import kernel_centroid
from imuedge.paths import shared_dir

REAL = shared_dir() / "real"  # $IMUEDGE_SHARED/real, else ../shared/real


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_android_events_keep_gyro_resample_accel_and_skip_other_sensors(tmp_path):
    log = read_android_events(
        _write(
            tmp_path / "imu.txt",
            "4 2000000000 0.1 0.2 0.3\n"
            "1 1000000000 0 0 10\n"
            "2 1500000000 50 50 50\n"
            "4 1000000000 0.0 0.0 0.0\n"
            "1 3000000000 0 0 30\n",
        )
    )
    np.testing.assert_allclose(log.time, [1.0, 2.0])  # sorted
    np.testing.assert_allclose(log.gyro, [[0, 0, 0], [0.1, 0.2, 0.3]])
    np.testing.assert_allclose(log.accel[:, 2], [10.0, 20.0])  # interpolated onto the gyro's times
    assert log.rate_hz == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1 1000 0 0 1\n1 2000 0 0 1\n", "no gyroscope events"),
        ("4 1000 0 0\n", "line 1: expected 'type t_ns x y z'"),
        ("4 1000 0 0 a\n", "line 1: expected numbers"),
        ("4 1000 0 0 0\n4 1000 0 0 0\n", "strictly increasing"),
        ("4 1000 0 0 nan\n4 2000 0 0 0\n", "NaN or Inf"),
    ],
)
def test_android_events_bad_files_name_the_file_and_problem(tmp_path, text, message):
    path = _write(tmp_path / "imu.txt", text)
    with pytest.raises(ValueError, match=message) as error:
        read_android_events(path)
    assert "\n" not in str(error.value)


def test_missing_file_names_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="IMU log .*nope.txt"):
        read_android_events(tmp_path / "nope.txt")


def test_csv_with_header_finds_columns_by_name_and_converts_units(tmp_path):
    path = _write(
        tmp_path / "log.csv",
        "gx[deg/s], Timestamp[nanosec], gy, gz, ax, ay, az\n"
        "180, 1000000000, 0, 0, 1, 0, 0\n"
        "90, 1500000000, 0, 0, 0, 1, 0\n",
    )
    log = read_imu_csv(path, time_unit="ns", gyro_unit="deg/s", accel_unit="g")
    np.testing.assert_allclose(log.time, [1.0, 1.5])
    np.testing.assert_allclose(log.gyro[:, 0], [math.pi, math.pi / 2])
    np.testing.assert_allclose(log.accel[1], [0, 9.80665, 0])


def test_csv_without_header_takes_columns_in_order(tmp_path):
    log = read_imu_csv(_write(tmp_path / "log.csv", "0.0,1,2,3\n0.01,4,5,6\n"))
    np.testing.assert_allclose(log.gyro, [[1, 2, 3], [4, 5, 6]])
    assert log.accel is None


@pytest.mark.parametrize(
    ("text", "kwargs", "message"),
    [
        ("t,gx,gy,gz,temp\n0,1,2,3,4\n", {}, r"unknown column\(s\) \['temp'\]"),
        ("t,gx,gy\n0,1,2\n", {}, "needs one time column and gx, gy, gz"),
        ("t,gx,gy,gz,ax\n0,1,2,3,4\n", {}, "not all of ax, ay, az"),
        ("t,gx,gy,gz\n0,1,2,3\n1,2,3\n", {}, "line 3: expected 4 columns"),
        ("0,1,2,3,4\n", {}, "needs 4 .* or 7 columns"),
        ("0,1,2,3\n1,2,3,4\n", {"time_unit": "min"}, "time_unit must be one of"),
        ("", {}, "holds no rows"),
        ("t,gx,gy,gz\n", {}, "a header but no data rows"),
        ("t,gx[rpm],gy[rpm],gz[rpm]\n0,1,2,3\n1,1,2,3\n", {}, "column 'gx\\[rpm\\]': unknown unit 'rpm'"),
        ("t,gx[deg/s],gy[rad/s],gz\n0,1,2,3\n1,1,2,3\n", {}, r"in different units \['deg/s', 'rad/s'\]"),
        (
            "t[ms],gx,gy,gz\n0,1,2,3\n1,1,2,3\n",
            {"time_unit": "ns"},
            "the header says the time column.* are in ms but imu_units.time=ns",
        ),
    ],
)
def test_csv_bad_input(tmp_path, text, kwargs, message):
    with pytest.raises(ValueError, match=message):
        read_imu_csv(_write(tmp_path / "log.csv", text), **kwargs)


def test_csv_header_units_replace_the_default_ones(tmp_path):
    # t[ms] and gx[deg/s] with the reader's defaults (s, rad/s): the header's units are the columns'.
    path = _write(
        tmp_path / "log.csv", "t[ms],gx[deg/s],gy[deg/s],gz[deg/s],ax[g],ay[g],az[g]\n0,180,0,0,1,0,0\n5,90,0,0,0,1,0\n"
    )
    log = read_imu_csv(path)
    np.testing.assert_allclose(log.time, [0.0, 0.005])
    np.testing.assert_allclose(log.gyro[:, 0], [math.pi, math.pi / 2])
    np.testing.assert_allclose(log.accel[1], [0, 9.80665, 0])
    # The same, read through the command's path (read_log_file with the default units).
    np.testing.assert_allclose(read_log_file(path, {"gyro": "rad/s"})[0].gyro, log.gyro)


def _shake(rows: int = 200, degrees: bool = True) -> np.ndarray:
    # Hand shake of about 0.3 rad/s, written in deg/s (or rad/s).
    time = np.arange(rows) * 0.005
    rates = np.stack((0.3 * np.sin(2 * np.pi * 4 * time), 0.2 + 0.1 * np.cos(2 * np.pi * 7 * time), 0.05 + 0 * time), 1)
    return np.column_stack((time, np.degrees(rates) if degrees else rates))


def _csv_text(table: np.ndarray, header: str) -> str:
    return header + "\n" + "".join(",".join(f"{v:.6f}" for v in row) + "\n" for row in table)


def test_rates_no_camera_makes_are_refused_naming_the_likely_unit(tmp_path):
    table = _shake()
    # A CSV in deg/s read as rad/s: the setting to say so.
    plain = _write(tmp_path / "plain.csv", _csv_text(table, "t,gx,gy,gz"))
    with pytest.raises(ValueError, match=r"plain.csv: gyroscope rates .* look like deg/s; set imu_units.gyro=deg/s"):
        read_imu_csv(plain)
    assert read_imu_csv(plain, gyro_unit="deg/s").gyro.max() < 1  # told: read right
    # A header that says rad/s over deg/s values: the header is what to fix.
    said = _write(tmp_path / "said.csv", _csv_text(table, "t,gx[rad/s],gy[rad/s],gz[rad/s]"))
    with pytest.raises(ValueError, match=r"look like deg/s; write gx\[deg/s\]"):
        read_imu_csv(said)
    # Android events are rad/s by definition; a .gcsv's gscale says the unit.
    events = "".join(f"4 {round(t * 1e9)} {x} {y} {z}\n" for t, x, y, z in table)
    with pytest.raises(ValueError, match="look like deg/s; Android sensor events are rad/s.*gyro_scale: 0.017453"):
        read_android_events(_write(tmp_path / "imu.txt", events))
    gcsv = "GYROFLOW IMU LOG\nversion,1.3\ntscale,1\ngscale,1\n" + _csv_text(table, "t,gx,gy,gz")
    with pytest.raises(ValueError, match="look like deg/s; the header's gscale"):
        read_gcsv(_write(tmp_path / "log.gcsv", gcsv))
    # The same shake in rad/s passes every reader.
    assert read_imu_csv(_write(tmp_path / "rad.csv", _csv_text(_shake(degrees=False), "t,gx,gy,gz"))).gyro.max() < 1


def test_exposures_no_camera_makes_are_refused_naming_the_likely_unit(tmp_path):
    # 20 ms written as 20 in a file of nanoseconds: 20 ns.
    with pytest.raises(ValueError, match=r"images.txt: exposure of frame 1 is 20 ns .*: 20 looks like ms \(0.02 s\)"):
        read_deepgyro_frames(_write(tmp_path / "images.txt", "1000000000 20000000\n1033000000 20\n"), readout=0.0)
    metadata = "Timestamp[nanosec],Exposure time[nanosec],Frame readout time[nanosec]\n1000000000,33,5000000\n"
    with pytest.raises(ValueError, match="movie_metadata.csv: exposure of frame 0 is 33 ns .* looks like ms"):
        read_mars_frames(_write(tmp_path / "movie_metadata.csv", metadata))
    photo = _write(tmp_path / "a.png", "")
    log = IMULog(np.arange(3.0), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"exposure_s=20: exposure of frame 0 is 20 s .*: 20 looks like ms"):
        load_photo(photo, log, 0.5, 20.0)
    with pytest.raises(ValueError, match=r"exposure_s=2e-08: .*outside what a camera makes \(1e-06 to 4 s\)$"):
        load_photo(photo, log, 0.5, 2e-8)  # no unit of the setting makes it one
    assert load_photo(photo, log, 0.5, 1 / 8000).frames.exposure[0] == 1 / 8000


def _gcsv(tmp_path: Path, orientation: str = "YxZ") -> Path:
    return _write(
        tmp_path / "clip.gcsv",
        "GYROFLOW IMU LOG\nversion,1.3\nid,test\n"
        f"orientation,{orientation}\nframe_readout_time,15.23\n"
        "tscale,0.001\ngscale,0.01\nascale,0.5\n"
        "t,gx,gy,gz,ax,ay,az\n0,100,0,0,0,0,2\n10,0,200,0,0,0,2\n",
    )


def test_gcsv_scales_raw_values_and_returns_the_header(tmp_path):
    log, header = read_gcsv(_gcsv(tmp_path))
    np.testing.assert_allclose(log.time, [0.0, 0.01])
    np.testing.assert_allclose(log.gyro, [[1, 0, 0], [0, 2, 0]])
    np.testing.assert_allclose(log.accel[:, 2], [9.80665, 9.80665])  # ascale is in g
    assert header["orientation"] == "YxZ" and header["frame_readout_time"] == "15.23"
    camera = remap_axes(log, header["orientation"])
    np.testing.assert_allclose(camera.gyro, [[0, -1, 0], [2, 0, 0]])  # camera = (sensor_y, -sensor_x, sensor_z)


def test_gcsv_bad_input(tmp_path):
    with pytest.raises(ValueError, match="not a gcsv file"):
        read_gcsv(_write(tmp_path / "a.gcsv", "t,gx,gy,gz\n0,0,0,0\n"))
    with pytest.raises(ValueError, match="no data header line"):
        read_gcsv(_write(tmp_path / "b.gcsv", "GYROFLOW IMU LOG\ntscale,0.001\n"))
    with pytest.raises(ValueError, match="tscale must be a number"):
        read_gcsv(_write(tmp_path / "c.gcsv", "GYROFLOW IMU LOG\nt,gx,gy,gz\n0,0,0,0\n1,0,0,0\n"))


def test_axis_matrix_strings_and_matrices():
    np.testing.assert_array_equal(axis_matrix("XYZ"), np.eye(3))
    swap = axis_matrix("YXZ")
    np.testing.assert_array_equal(swap @ np.array([1.0, 2.0, 3.0]), [2.0, 1.0, 3.0])
    assert np.linalg.det(axis_matrix("YxZ")) == pytest.approx(1.0)
    np.testing.assert_array_equal(axis_matrix([[0, 1, 0], [1, 0, 0], [0, 0, 1]]), swap)
    for bad in ("XXZ", "XY", "abc"):
        with pytest.raises(ValueError, match="orientation must be three letters"):
            axis_matrix(bad)
    with pytest.raises(ValueError, match="orthonormal"):
        axis_matrix(np.ones((3, 3)))
    with pytest.raises(ValueError, match="3x3"):
        axis_matrix(np.eye(2))


def test_remap_is_undone_by_the_transpose():
    rng = np.random.default_rng(0)
    log = IMULog(np.arange(5) * 0.01, rng.normal(size=(5, 3)), rng.normal(size=(5, 3)))
    rotation = axis_matrix("zXy")
    back = remap_axes(remap_axes(log, rotation), rotation.T)
    np.testing.assert_allclose(back.gyro, log.gyro)
    np.testing.assert_allclose(back.accel, log.accel)


def test_frame_times_broadcast_and_reject_bad_values():
    frames = FrameTimes([0.0, 0.1], 0.02, 0.01)
    np.testing.assert_allclose(frames.readout, [0.01, 0.01])
    with pytest.raises(ValueError, match="exposure of frame 1 must be > 0"):
        FrameTimes([0.0, 0.1], [0.02, 0.0], 0.0)
    with pytest.raises(ValueError, match="readout of frame 0 must be >= 0"):
        FrameTimes([0.0], 0.02, -1.0)


def test_rolling_shutter_window_of_a_row_band():
    frames = FrameTimes([10.0], 0.02, 0.03)
    # row r opens at 10 + r * 0.03 / 300 − offset; a band spans its first row's open to its last row's close
    assert exposure_window(frames, 0, rows=(100.0, 199.0), height=300, time_offset=0.5) == pytest.approx(
        (10.0 + 0.01 - 0.5, 10.0 + 199 * 1e-4 + 0.02 - 0.5)
    )
    assert exposure_window(frames, 0, height=300) == pytest.approx((10.0, 10.0 + 299e-4 + 0.02))
    with pytest.raises(IndexError, match="frame index 1 out of range"):
        exposure_window(frames, 1)


def test_coverage_errors():
    log = IMULog(np.linspace(0.0, 1.0, 11), np.zeros((11, 3)), source="log.txt")
    check_coverage(log, (0.2, 0.3))
    with pytest.raises(ValueError, match=r"outside the IMU log log.txt, which spans \[0.000000, 1.000000\]"):
        check_coverage(log, (0.95, 1.05))


def test_a_gap_of_missing_samples_inside_a_window_is_refused_beyond_a_few_periods():
    # 200 Hz with 350 ms missing after 0.5 s, and a little jitter elsewhere.
    time = np.arange(0.0, 2.0, 0.005)
    time = time[(time < 0.5) | (time > 0.85)]
    time = time + np.random.default_rng(0).uniform(0, 0.002, size=time.size)
    log = IMULog(time, np.zeros((time.size, 3)), source="log.csv")
    check_coverage(log, (0.2, 0.25))  # jitter: tolerated
    check_coverage(log, (0.9, 1.3))
    message = (
        r"exposure \[0.480000, 0.520000\] s: the IMU log log.csv has a gap of 3[56]\d ms .*one every 5.0 ms elsewhere"
    )
    with pytest.raises(CoverageError, match=message):
        check_coverage(log, (0.48, 0.52))
    # A window that only touches the gap: the motion there is a guess too.
    with pytest.raises(ValueError, match="gap of 3[56]"):
        check_coverage(log, (0.84, 0.9))
    check_coverage(log, (0.84, 0.9), max_gap=None)  # a span of many exposures, each checked on its own
    # A step of 4 periods is tolerated (a few dropped samples), one of 5 is not.
    steady = np.arange(0.0, 1.0, 0.01)
    for missing, refused in ((3, False), (4, True)):
        kept = np.delete(steady, np.arange(50, 50 + missing))
        short = IMULog(kept, np.zeros((kept.size, 3)))
        if refused:
            with pytest.raises(CoverageError, match="gap of 50 ms"):
                check_coverage(short, (0.45, 0.6))
        else:
            check_coverage(short, (0.45, 0.6))


def test_imu_trace_of_a_constant_pan_gives_the_analytic_blur_length():
    # 100 Hz log on a phone-like clock near 1e6 s; a pan of 0.5 rad/s about +y for 40 ms at f = 800 px
    # is a horizontal streak of f · tan(ω T) ≈ 16 px with its centroid half-way, to the left.
    time = 1e6 + np.arange(40) * 0.01
    log = IMULog(time, np.tile([0.0, 0.5, 0.0], (40, 1)), np.tile([0.0, 9.8, 0.0], (40, 1)))
    window = (time[10] + 0.003, time[10] + 0.043)
    trace = imu_trace(log, window)
    assert trace["timestamps"].dtype == torch.float64 and float(trace["accel"].abs().max()) == 0.0  # gyro only
    assert float(trace["timestamps"][0, 0]) <= 0.0 <= 0.04 <= float(trace["timestamps"][0, -1])
    kernel = imu_to_kernel(
        **trace, intrinsics=pinhole_intrinsics(800.0, (101, 101), dtype=torch.float64), kernel_size=41, num_poses=64
    )
    centroid = kernel_centroid(kernel)[0, 0] - 20.0  # relative to the kernel's centre
    length = 800.0 * math.tan(0.5 * 0.04)
    assert float(centroid[0]) == pytest.approx(-length / 2, abs=0.3)
    assert float(centroid[1]) == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match="has no accelerometer"):
        imu_trace(IMULog(time, log.gyro), window, use_accel=True)


def _tiny_deepgyro(root: Path, frames: int = 2) -> Path:
    (root / "images").mkdir(parents=True)
    for index in range(frames):
        (root / "images" / f"{index + 1:04d}.jpg").write_bytes(b"")
    _write(root / "images" / "images.txt", "1000000000 20000000\n1033000000 20000000\n")
    events = "".join(f"4 {900_000_000 + 10_000_000 * i} 0 0.1 0\n" for i in range(30))
    _write(root / "imu" / "imu.txt", events)
    return root


def test_load_capture_deepgyro_layout(tmp_path):
    capture = load_capture(_tiny_deepgyro(tmp_path / "shot"), readout=0.02)
    assert capture.layout == "deepgyro" and [p.name for p in capture.images] == ["0001.jpg", "0002.jpg"]
    np.testing.assert_allclose(capture.frames.start, [1.0, 1.033])
    np.testing.assert_allclose(capture.frames.readout, 0.02)
    with pytest.raises(ValueError, match="needs the readout time"):
        load_capture(tmp_path / "shot")
    with pytest.raises(ValueError, match=r"3 image file\(s\) but timing for 2 frame\(s\)"):
        load_capture(_tiny_deepgyro(tmp_path / "bad", frames=3), readout=0.02)


def _tiny_mars(root: Path, gyro_label: str = "gx", rate: float = 0.1) -> Path:
    (root / "video_frames").mkdir(parents=True)
    for index in range(2):
        (root / "video_frames" / f"{index}.jpg").write_bytes(b"")
    _write(
        root / "movie_metadata.csv",
        "Timestamp[nanosec],Exposure time[nanosec],Frame readout time[nanosec]\n"
        "1000000000,20000000,5000000\n1033000000,20000000,5000000\n",
    )
    header = f"Timestamp[nanosec],{gyro_label},gy,gz\n"
    _write(root / "gyro_accel.csv", header + "".join(f"{900_000_000 + 10_000_000 * i},0,{rate},0\n" for i in range(30)))
    return root


def test_load_capture_mars_layout_honours_imu_units(tmp_path):
    # The logger writes ns and rad/s; a log written in deg/s (its header silent on it) is read as the
    # user says, a header's unit wins over the default, and a contradiction is refused.
    plain = load_capture(_tiny_mars(tmp_path / "plain"))
    np.testing.assert_allclose(plain.imu.time[:2], [0.9, 0.91])
    np.testing.assert_allclose(plain.imu.gyro[0], [0.0, 0.1, 0.0])
    degrees = load_capture(_tiny_mars(tmp_path / "deg", rate=5.7), units={"gyro": "deg/s"})
    np.testing.assert_allclose(degrees.imu.gyro[0, 1], math.radians(5.7))
    said = load_capture(_tiny_mars(tmp_path / "said", "gx[deg/s]", rate=5.7))
    np.testing.assert_allclose(said.imu.gyro[0, 1], math.radians(5.7))
    with pytest.raises(ValueError, match=r"header says the time column\(s\) are in ns but imu_units.time=ms"):
        load_capture(tmp_path / "plain", units={"time": "ms"})
    with pytest.raises(ValueError, match=r"imu_units \{'gyro': 'deg/s'\} do not apply: imu/imu.txt holds Android"):
        load_capture(_tiny_deepgyro(tmp_path / "shot"), readout=0.02, units={"gyro": "deg/s"})
    assert load_capture(tmp_path / "shot", readout=0.02, units=dict(DEFAULT_UNITS)).layout == "deepgyro"


def test_load_capture_unknown_layout_and_missing_folder(tmp_path):
    with pytest.raises(ValueError, match="unknown layout"):
        detect_layout(tmp_path)
    with pytest.raises(FileNotFoundError, match="input folder .* does not exist"):
        detect_layout(tmp_path / "missing")


def test_mars_metadata_columns(tmp_path):
    path = _write(
        tmp_path / "movie_metadata.csv",
        "Timestamp[nanosec],fx[px],Exposure time[nanosec],Frame readout time[nanosec]\n"
        "1000000000,100,240000000,5000000\n",
    )
    frames = read_mars_frames(path)
    np.testing.assert_allclose([frames.start[0], frames.exposure[0], frames.readout[0]], [1.0, 0.24, 0.005])
    with pytest.raises(ValueError, match="missing column"):
        read_mars_frames(_write(tmp_path / "m.csv", "Timestamp[nanosec]\n1\n"))


def test_deepgyro_frame_list_bad_line(tmp_path):
    with pytest.raises(ValueError, match="line 2: expected 't_ns exposure_ns'"):
        read_deepgyro_frames(_write(tmp_path / "images.txt", "1 2\n3\n"), readout=0.0)


@pytest.mark.skipif(not REAL.is_dir(), reason="the shared real captures (../shared/real) are not on this machine")
def test_the_shared_real_captures_parse():
    shield = load_capture(REAL / "deepgyro-shield", readout=0.0244944)
    assert len(shield.images) == 7 and shield.imu.gyro.shape[0] == 23
    assert 95 < shield.imu.rate_hz < 105 and shield.imu.accel is not None
    mars = load_capture(REAL / "mars-logger")
    assert len(mars.images) == 10 and mars.imu.rate_hz > 400
    np.testing.assert_allclose(mars.frames.exposure, 0.24)
    # The README: only frames 2-9 of the phone video lie inside its IMU log.
    covered = []
    for index in range(len(mars.frames)):
        try:
            check_coverage(mars.imu, exposure_window(mars.frames, index, height=1920))
            covered.append(index)
        except ValueError:
            pass
    assert covered == list(range(2, 10))
