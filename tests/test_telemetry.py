"""A clip's own gyro: the ``.gcsv`` beside it, or the telemetry embedded in it (telemetry-parser)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from imuedge.imu.io import IMULog, axis_matrix
from imuedge.imu.telemetry import (
    GYROFLOW_TO_CAMERA,
    ClipTelemetry,
    orientation_string,
    read_clip_telemetry,
    sidecar_gcsv,
)
from imuedge.paths import shared_dir

GOPRO_CLIP = shared_dir() / "real" / "gopro-max" / "max-heromode.mp4"
needs_gopro = pytest.mark.skipif(not GOPRO_CLIP.is_file(), reason="the shared GoPro clip (../shared/real) is absent")


def _write_gcsv(path, rates_deg, tscale=0.001, orientation="YxZ", readout_ms="15.5"):
    # Raw gyro counts of 0.01 deg/s per unit (gscale in rad/s per unit), accelerometer in g / 1000.
    gscale = float(np.radians(0.01))
    lines = [
        "GYROFLOW IMU LOG",
        "version,1.3",
        "id,test_logger",
        f"orientation,{orientation}",
        "vendor,potatocam",
        f"frame_readout_time,{readout_ms}",
        f"tscale,{tscale}",
        f"gscale,{gscale!r}",
        "ascale,0.001",
        "t,gx,gy,gz,ax,ay,az",
    ]
    for i, rate in enumerate(rates_deg):
        lines.append(f"{i * 5},{round(rate[0] / 0.01)},{round(rate[1] / 0.01)},{round(rate[2] / 0.01)},0,-1000,0")
    path.write_text("\n".join(lines) + "\n")


def test_a_gcsv_beside_the_clip_is_read_in_seconds_and_rad_per_s(tmp_path):
    clip = tmp_path / "walk.mp4"
    clip.write_bytes(b"not a real video: the .gcsv wins before the file is opened")
    rates = np.tile([10.0, -20.0, 5.0], (40, 1))  # deg/s
    _write_gcsv(sidecar_gcsv(clip), rates)
    telemetry = read_clip_telemetry(clip)
    assert telemetry.source == str(tmp_path / "walk.gcsv")
    assert telemetry.imu.time[:3] == pytest.approx([0.0, 0.005, 0.010])  # t in ms × tscale 0.001
    assert telemetry.imu.rate_hz == pytest.approx(200.0)
    assert telemetry.imu.gyro[0] == pytest.approx(np.radians([10.0, -20.0, 5.0]))
    assert telemetry.imu.accel[0] == pytest.approx([0.0, -9.80665, 0.0])  # ascale is in g
    assert telemetry.readout_s == pytest.approx(0.0155)  # frame_readout_time is in ms
    assert (telemetry.camera, telemetry.model) == ("potatocam", "test_logger")
    assert telemetry.exposure_s(np.array([0.05])) is None  # a .gcsv holds no exposures
    # The orientation takes the sensor to Gyroflow's frame, then GYROFLOW_TO_CAMERA to the camera's.
    expected = axis_matrix(GYROFLOW_TO_CAMERA) @ axis_matrix("YxZ")
    assert axis_matrix(telemetry.axes) == pytest.approx(expected)


def test_orientation_string_inverts_axis_matrix():
    for letters in ("XYZ", "yxz", "YxZ", "zXy"):
        assert orientation_string(axis_matrix(letters)) == letters


def test_exposures_are_matched_to_frames_by_time_and_a_frame_outside_them_is_refused():
    log = IMULog(np.linspace(0, 1, 11), np.zeros((11, 3)))
    telemetry = ClipTelemetry(
        log,
        None,
        None,
        None,
        None,
        "clip.mp4",
        exposure_times=np.array([0.0, 0.1, 0.2]),
        exposures=np.array([1.0, 2.0, 3.0]),
    )
    assert telemetry.exposure_s(np.array([0.04, 0.06, 0.21])) == pytest.approx([1, 2, 3])
    with pytest.raises(ValueError, match=r"^clip.mp4: no exposure sample near the frame at 0.900 s"):
        telemetry.exposure_s(np.array([0.1, 0.9]))
    assert dataclasses.replace(telemetry, exposures=None).exposure_s(np.array([0.1])) is None


def test_a_file_without_telemetry_or_gcsv_is_refused_in_one_line(tmp_path):
    clip = tmp_path / "plain.mp4"
    clip.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(64))
    with pytest.raises(ValueError) as error:
        read_clip_telemetry(clip)
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith(f"{clip}: no plain.gcsv beside it and no embedded telemetry")
    with pytest.raises(FileNotFoundError, match="video .*missing.mp4 does not exist"):
        read_clip_telemetry(tmp_path / "missing.mp4")


@needs_gopro
def test_the_shared_gopro_clip_gives_its_gyro_in_rad_per_s_and_its_exposures():
    telemetry = read_clip_telemetry(GOPRO_CLIP)
    assert (telemetry.camera, telemetry.model) == ("GoPro", "GoPro Max")
    assert telemetry.axes == GYROFLOW_TO_CAMERA
    assert telemetry.readout_s == pytest.approx(0.0206, abs=1e-4)  # GPMF SROT, 20.6 ms
    assert telemetry.imu.rate_hz == pytest.approx(197, abs=2)
    speed = np.linalg.norm(telemetry.imu.gyro, axis=1)
    assert np.median(speed) == pytest.approx(np.radians(11.4), rel=0.05)  # ~0.2 rad/s, not deg/s
    assert np.abs(telemetry.imu.gyro).max() == pytest.approx(np.radians(96), rel=0.02)  # one axis at most
    assert telemetry.imu.time[-1] == pytest.approx(10.54, abs=0.05)  # the clip's 10.5 s
    frames = np.arange(315) / (30000 / 1001)
    exposures = telemetry.exposure_s(frames)
    assert exposures.shape == (315,)
    assert 0.5e-3 < exposures.min() and exposures.max() < 1.05e-3
    # Gravity in the camera frame: an upright, walking camera's accelerometer points up (-y).
    gravity = axis_matrix(telemetry.axes) @ telemetry.imu.accel.mean(axis=0)
    assert gravity[1] < -0.8 * np.linalg.norm(gravity)
    assert telemetry.stabilisation == "HS HLevel"  # HyperSmooth on (the README of ../shared/real)


@needs_gopro
def test_the_gopro_axes_make_the_image_pan_the_way_the_gyro_turns():
    # The horizontal shift between consecutive frames (phase correlation) against the one the gyro
    # predicts through telemetry.axes for a pinhole of f = 369 px: a turn about the camera's y axis
    # (down) moves the scene by -f * angle. The clip is stabilised (HyperSmooth), which removes most
    # of the shake but not the walk's turns, so the correlation is moderate but clearly positive.
    import av
    import cv2

    telemetry = read_clip_telemetry(GOPRO_CLIP)
    times, shifts, previous = [], [], None
    with av.open(str(GOPRO_CLIP)) as container:
        for frame in container.decode(video=0):
            grey = cv2.cvtColor(frame.to_ndarray(format="rgb24"), cv2.COLOR_RGB2GRAY).astype(np.float32)
            if previous is not None:
                shifts.append(cv2.phaseCorrelate(previous, grey)[0][0])
                times.append(float(frame.time))
            previous = grey
    camera_rates = telemetry.imu.gyro @ axis_matrix(telemetry.axes).T
    angle = np.concatenate([[0.0], np.cumsum(np.diff(telemetry.imu.time) * camera_rates[1:, 1])])
    times = np.array(times)
    turned = np.interp(times, telemetry.imu.time, angle) - np.interp(times - 1001 / 30000, telemetry.imu.time, angle)
    correlation = np.corrcoef(-369.0 * turned, shifts)[0, 1]
    assert correlation > 0.5, correlation  # 0.64 with "yxz"; -0.64 with the x axis turned the other way


class _FakeParser:
    # telemetry_parser.Parser's Python surface, with made-up streams: 100 Hz gyro at 30 deg/s about
    # x, two payloads of 3 exposures each, 0.1 s apart, stamped 10 ms after the gyro's.
    streams: list = []
    imu: list = []

    def __init__(self, path: str):
        self.camera, self.model = "Potato", "Cam 1"

    def normalized_imu(self):
        return self.imu

    def telemetry(self):
        return self.streams


def _fake_streams(exposure_unit="ms", exposure_data=((2.0, 2.0, 4.0), (4.0, 8.0, 8.0)), gyro_unit="rad/s"):
    streams = [{"Default": {"Name": "Potato"}}]
    for index, data in enumerate(exposure_data):
        stamp = 1_000_000 + index * 100_000
        streams.append(
            {
                "Gyroscope": {"Unit": gyro_unit, "TimestampUs": stamp, "Data": []},
                "Accelerometer": {"Unit": "g", "TimestampUs": stamp, "Data": []},
                "Exposure": {"Unit": exposure_unit, "TimestampUs": stamp + 10_000, "Data": list(data)},
            }
        )
    return streams


@pytest.fixture
def fake_parser(monkeypatch, tmp_path):
    import telemetry_parser

    _FakeParser.imu = [{"timestamp_ms": 10.0 * i, "gyro": (30.0, 0.0, 0.0), "accl": (9.8, 0.0, 0.0)} for i in range(21)]
    _FakeParser.streams = _fake_streams()
    monkeypatch.setattr(telemetry_parser, "Parser", _FakeParser)
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"")
    return clip


def test_embedded_telemetry_is_read_in_the_units_the_parser_states(fake_parser):
    telemetry = read_clip_telemetry(fake_parser)
    assert (telemetry.camera, telemetry.model, telemetry.axes) == ("Potato", "Cam 1", GYROFLOW_TO_CAMERA)
    assert telemetry.imu.rate_hz == pytest.approx(100.0)
    assert telemetry.imu.gyro[0] == pytest.approx([np.radians(30.0), 0.0, 0.0])  # deg/s -> rad/s
    assert telemetry.imu.accel[0] == pytest.approx([9.8, 0.0, 0.0])  # m/s² as given
    # Exposures in ms, at 10 ms after each gyro payload, spread over the payload (0.1 s / 3).
    assert telemetry.exposure_times == pytest.approx(
        [0.01, 0.01 + 0.1 / 3, 0.01 + 0.2 / 3, 0.11, 0.11 + 0.1 / 3, 0.11 + 0.2 / 3]
    )
    assert telemetry.exposure_s(np.array([0.0, 0.08, 0.19])) == pytest.approx([2e-3, 4e-3, 8e-3])
    assert telemetry.stabilisation is None  # the file says nothing of it


@pytest.mark.parametrize(
    ("tags", "expected"),
    [
        ({"0x45495345": "Y", "0x45495341": "HS HLevel"}, "HS HLevel"),
        ({"0x45495345": "N", "0x45495341": "HS HLevel"}, None),
        ({"0x45495345": "Y"}, "on"),
    ],
)
def test_the_camera_s_own_stabilisation_is_read_where_the_file_says_it_was_on(fake_parser, tags, expected):
    # GPMF's EISE (on: "Y") and EISA (which); a stabilised clip's frames move less than the camera turns.
    _FakeParser.streams = [{"Default": {"Name": "Potato", **tags}}, *_fake_streams()[1:]]
    assert read_clip_telemetry(fake_parser).stabilisation == expected


def test_embedded_telemetry_in_units_the_parser_does_not_convert_is_refused(fake_parser):
    _FakeParser.streams = _fake_streams(gyro_unit="rpm")
    with pytest.raises(ValueError, match=r"clip.mp4: the telemetry's Gyroscope states unit\(s\) \['rpm'\]"):
        read_clip_telemetry(fake_parser)
    _FakeParser.streams = _fake_streams(exposure_unit="lines")
    with pytest.raises(ValueError, match=r"clip.mp4: the telemetry's exposure unit \['lines'\] is not one of"):
        read_clip_telemetry(fake_parser)
    _FakeParser.imu = []
    _FakeParser.streams = _fake_streams()
    with pytest.raises(ValueError, match=r"clip.mp4: no clip.gcsv beside it .*holds no IMU samples"):
        read_clip_telemetry(fake_parser)


def test_exposures_that_are_not_plain_numbers_are_not_guessed(fake_parser):
    _FakeParser.streams = _fake_streams(exposure_data=([{"t": 0.0, "v": 1.0}], [{"t": 0.1, "v": 1.0}]))
    assert read_clip_telemetry(fake_parser).exposure_s(np.array([0.05])) is None
