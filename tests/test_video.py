"""Video files as ``imuedge-deblur`` input and output (issue 44 item 1), on a clip the tests write.

The clip: a dead-leaves scene per frame, blurred with the exact rolling-shutter blur of a simulated
gyro log, encoded losslessly (libx264rgb, crf 0) through PyAV on a 90 kHz time base, with the log
beside it as a Gyroflow ``.gcsv`` of the clip's name (rates in milli-degrees per second, as the
header's ``gscale`` says, on Gyroflow's axes), and the lens as a calibration file without axes (the
log's are used) and as a Gyroflow lens profile calibrated at twice the clip's size.
"""

from __future__ import annotations

import fractions
import json
import shutil
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module

from imuedge.cli import deblur as deblur_cli
from imuedge.cli.settings import check_deblur
from imuedge.data.deadleaves import dead_leaves
from imuedge.imu.io import FrameTimes, IMULog, axis_matrix
from imuedge.imu.telemetry import GYROFLOW_TO_CAMERA
from imuedge.real import Calibration
from imuedge.real.capture import CLIP_FRAME_CACHE, DeblurRequest, deblur_frames, estimate_motion, load_frames
from imuedge.real.rolling import RotationTrack, frame_span, reference_time, rolling_shutter_blur, row_homographies
from imuedge.real.selection import parse_frames, select_frames
from imuedge.real.video import ClipWriter, DecodedFrames, is_clip, probe_clip

FOCAL, WIDTH, HEIGHT, EXPOSURE, READOUT = 150.0, 160, 120, 0.03, 0.02
TIME_BASE = fractions.Fraction(1, 90000)
PERIOD = 9000  # pts between frames: 10 frames per second


def _rates(time: np.ndarray) -> np.ndarray:
    return np.stack((0.4 * np.sin(2 * np.pi * 5 * time), 1.2 + 0.8 * np.sin(2 * np.pi * 9 * time), 0.2 + 0 * time), 1)


def _synthetic_clip(root: Path, count: int = 4, blur: bool = True) -> dict:
    """``clip.mp4`` (``count`` blurred frames, pts ``3000 + i · PERIOD``), ``clip.gcsv`` beside it, ``device.yaml``.

    Returns the paths, the pts written and the sharp and blurred frames (float RGB ``(H, W, 3)``, 8-bit levels).
    """
    root.mkdir(parents=True, exist_ok=True)
    pts = 3000 + PERIOD * np.arange(count)
    frames = FrameTimes(pts * float(TIME_BASE), EXPOSURE, READOUT)
    time = np.arange(-0.1, 0.15 + count * 0.1, 0.005)
    log = IMULog(time, _rates(time))
    calibration = {"image_size": [HEIGHT, WIDTH], "fx": FOCAL, "fy": FOCAL, "cx": (WIDTH - 1) / 2}
    calibration.update({"cy": (HEIGHT - 1) / 2, "readout_s": READOUT})
    k = Calibration.from_mapping(calibration).intrinsics((HEIGHT, WIDTH))
    rng = np.random.default_rng(1)
    writer = ClipWriter(root / "clip.mp4", TIME_BASE, fractions.Fraction(10))
    sharp, blurred = [], []
    for index in range(count):
        scene = torch.from_numpy(dead_leaves(WIDTH, rng)[0][:HEIGHT]).double()[None, None]
        tint = torch.tensor([0.9, 1.0, 0.8], dtype=torch.float64)[None, :, None, None]
        recorded = scene * tint
        if blur:
            track = RotationTrack(log, frame_span(frames, index, HEIGHT, 0.0))
            rows = frames.start[index] + torch.arange(HEIGHT, dtype=torch.float64) * READOUT / HEIGHT
            t_ref = reference_time(frames, index, HEIGHT, 0.0)
            recorded = rolling_shutter_blur(scene, row_homographies(track, k, rows, EXPOSURE, t_ref, 32)) * tint
        stored = (recorded[0].permute(1, 2, 0).numpy().clip(0, 1) * 255).round().astype(np.uint8)
        writer.write(stored, int(pts[index]))
        sharp.append((scene * tint)[0].permute(1, 2, 0).numpy())
        blurred.append(stored / 255.0)
    writer.close()
    # In Gyroflow's normalised IMU frame (camera = (-y, -x, -z) of it: imuedge.imu.telemetry), in
    # milli-degrees per second, which the header's gscale scales back.
    degrees = np.degrees(log.gyro @ axis_matrix(GYROFLOW_TO_CAMERA)) * 1000
    header = ["GYROFLOW IMU LOG", "version,1.3", "id,imuedge_test", "orientation,XYZ", "tscale,0.001"]
    header += [f"gscale,{np.pi / 180 / 1000!r}", "ascale,1", "t,gx,gy,gz"]
    rows = [f"{t * 1000:.3f},{w[0]:.3f},{w[1]:.3f},{w[2]:.3f}" for t, w in zip(log.time, degrees, strict=True)]
    (root / "clip.gcsv").write_text("\n".join(header + rows) + "\n")
    (root / "device.yaml").write_text("\n".join(f"{key}: {value}" for key, value in calibration.items()) + "\n")
    # The same lens as a Gyroflow lens profile, calibrated at twice the clip's size (a pinhole:
    # OpenCV's standard model without distortion), its readout in milliseconds.
    profile = {
        "name": "Test_Cam_320x240",
        "calib_dimension": {"w": 2 * WIDTH, "h": 2 * HEIGHT},
        "frame_readout_time": READOUT * 1000,
        "distortion_model": "opencv_standard",
        "fisheye_params": {
            "camera_matrix": [[2 * FOCAL, 0.0, WIDTH - 0.5], [0.0, 2 * FOCAL, HEIGHT - 0.5], [0.0, 0.0, 1.0]],
            "distortion_coeffs": [0.0, 0.0, 0.0, 0.0, 0.0],
        },
    }
    (root / "lens.json").write_text(json.dumps(profile))
    paths = {"clip": root / "clip.mp4", "calibration": root / "device.yaml", "profile": root / "lens.json"}
    return {**paths, "pts": pts, "log": log, "sharp": sharp}


def _cfg(clip: dict, out: Path, *overrides: str):
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        return compose(
            "deblur",
            overrides=[
                f"input={clip['clip']}",
                f"calibration={clip['calibration']}",
                f"out={out}",
                f"exposure_s={EXPOSURE}",
                "time_offset=0",
                "gyro_scale=1",
                "scale=1.0",
                "kernel_size=41",
                "grid=[2,2]",
                "offset_tile_size=64",
                *overrides,
            ],
        )


def _decode(path: Path) -> tuple[fractions.Fraction, list[int], list[np.ndarray]]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [(frame.pts, frame.to_ndarray(format="rgb24") / 255.0) for frame in container.decode(stream)]
        return fractions.Fraction(stream.time_base), [p for p, _ in frames], [image for _, image in frames]


def _psnr(image: np.ndarray, sharp: np.ndarray, margin: int = 12) -> float:
    error = (image - sharp)[margin:-margin, margin:-margin]
    return float(10 * np.log10(1 / np.mean(error**2)))


def test_a_clip_round_trips_its_timestamps_and_units_and_its_deblurred_frames_gain_over_the_blurred(tmp_path):
    clip = _synthetic_clip(tmp_path / "capture")
    clip["calibration"] = clip["profile"]  # the lens profile is the calibration
    out = tmp_path / "results" / "clip_deblurred.mp4"
    report = deblur_cli.run(_cfg(clip, out, "method=wiener"))
    # The frames as read: their pts, their exposure start (the pts time), and the .gcsv's deg/s as rad/s.
    request = DeblurRequest.from_config(_cfg(clip, out))
    loaded = load_frames(request)
    try:
        np.testing.assert_array_equal(loaded.clip.pts, clip["pts"])
        np.testing.assert_allclose(loaded.capture.frames.start, clip["pts"] / 90000, rtol=0, atol=1e-12)
        np.testing.assert_allclose(loaded.sensor_log.gyro, clip["log"].gyro, atol=1e-4)
        np.testing.assert_allclose(loaded.sensor_log.time, clip["log"].time, atol=1e-9)
        assert loaded.capture.frames.readout.tolist() == [READOUT] * 4 and loaded.intrinsics[0, 0] == FOCAL
    finally:
        loaded.close()
    # The written clip: the input's time base and pts, every frame; the report beside it names them.
    time_base, pts, frames = _decode(out)
    assert time_base == TIME_BASE and pts == clip["pts"].tolist()
    assert json.loads((out.parent / "clip_deblurred" / "report.json").read_text()) == report
    assert [row["pts"] for row in report["frames"]] == clip["pts"].tolist()
    assert report["video"]["time_base"] == "1/90000" and report["output_video"] == str(out)
    assert report["video"]["gyro"].endswith("clip.gcsv") and report["video"]["exposure"].startswith("exposure_s=")
    assert all(row["exposure_s"] == EXPOSURE for row in report["frames"])
    assert sorted(p.name for p in (out.parent / "clip_deblurred").glob("clip_000000_*")) == [
        "clip_000000_edge_probability.png",
        "clip_000000_edges.png",
        "clip_000000_panel.jpg",
    ]
    # Exact kernels: the deblurred frames are >= 2 dB nearer the sharp scenes than the blurred ones.
    _, _, blurred = _decode(clip["clip"])
    gain = np.mean([_psnr(d, s) - _psnr(b, s) for d, b, s in zip(frames, blurred, clip["sharp"], strict=True)])
    assert gain >= 2.0, gain  # measured 5.7 dB (6.2, 6.1, 5.3, 5.4 per frame)


@pytest.fixture(scope="module")
def long_clip(tmp_path_factory) -> dict:
    """10 frames (unblurred: the frames' content does not matter to what is counted)."""
    return _synthetic_clip(tmp_path_factory.mktemp("long"), count=10, blur=False)


def test_frames_takes_indices_ranges_and_steps():
    assert parse_frames("0:300:10") == (slice(0, 300, 10),) and parse_frames(None) is None
    assert parse_frames(5) == (5,) and parse_frames([0, "4:6", "::3"]) == (0, slice(4, 6), slice(None, None, 3))
    assert select_frames(parse_frames("0:300:10"), 25) == [0, 10, 20]
    assert select_frames(parse_frames([0, "4:6", "-1"]), 10) == [0, 4, 5, 9]
    for bad, words in (("1:2:0", "step"), ("a:b", "integers"), ([], "empty"), ("1:2:3:4", "start:stop:step")):
        with pytest.raises(ValueError, match=words):
            parse_frames(bad)
    with pytest.raises(ValueError, match="index 12 is outside input=x's 10 frame"):
        select_frames((12,), 10, "input=x")
    with pytest.raises(ValueError, match="picks none"):
        select_frames(parse_frames("20:30"), 10)


def test_frames_ranges_pick_the_frames_with_their_pts_in_and_out(long_clip, tmp_path):
    out = tmp_path / "picked.mp4"
    # passthrough_px above every frame's blur: each frame is passed through, as stored.
    report = deblur_cli.run(_cfg(long_clip, out, "passthrough_px=1000", "frames=1:9:3", "consistency=false"))
    picked = long_clip["pts"][[1, 4, 7]].tolist()
    assert [row["frame"] for row in report["frames"]] == [1, 4, 7]
    assert [row["pts"] for row in report["frames"]] == picked and report["video"]["frames_asked"] == ["1:9:3"]
    assert [row["time_s"] for row in report["frames"]] == [p / 90000 for p in picked]
    time_base, pts, frames = _decode(out)
    assert time_base == TIME_BASE and pts == picked
    # A passed-through frame is the input's, through a lossless round trip: bit for bit; a clip's
    # passed-through frames get no edges or panel (they would be the input's), and keep no results
    # (their image stands for them).
    assert all(row["passed_through"] for row in report["frames"])
    assert sorted(p.name for p in (tmp_path / "picked").iterdir()) == ["report.json"]
    _, _, originals = _decode(long_clip["clip"])
    for frame, index in zip(frames, (1, 4, 7), strict=True):
        np.testing.assert_array_equal(frame, originals[index])


def test_a_clip_s_frames_are_decoded_once_and_never_all_held(long_clip, tmp_path):
    # 10 frames, each read by several steps: at most CLIP_FRAME_CACHE at the working scale at once,
    # none kept for being decoded, and the clip decoded in one pass up to the last frame asked for.
    overrides = ("method=blurred", "passthrough_px=0", "registration=gyro", "frames=0:9")  # every step, cheaply
    request = DeblurRequest.from_config(_cfg(long_clip, tmp_path / "out", *overrides))
    loaded = load_frames(request)
    decoded = loaded.source.decoded
    assert decoded.decoded == 9 and sorted(p.name for p in decoded.folder.iterdir())[-1] == "0000008.npy"
    assert loaded.images.held == 1  # the first frame, for its size
    motion = estimate_motion(loaded, request)
    frames = deblur_frames(loaded, motion, request)
    from imuedge.real.capture import score_burst

    assert len(score_burst(loaded, motion, frames, request)) == 8
    assert loaded.images.peak <= CLIP_FRAME_CACHE and loaded.greys.peak <= CLIP_FRAME_CACHE
    assert len(frames.outputs) == 9 and len(frames.outputs._held) <= 2  # the others in files
    folders = [decoded.folder, frames.outputs.folder, frames.sources.folder]
    loaded.close()
    frames.close()
    assert not any(folder.exists() for folder in folders)
    with pytest.raises(KeyError, match="not among the frames asked for"):
        DecodedFrames(probe_clip(long_clip["clip"]), [2]).read(3)


def test_a_bad_video_is_refused_in_one_line_naming_it(long_clip, tmp_path):
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"\x00not a video" * 100)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(long_clip["clip"].read_bytes()[:2000])
    for path in (garbage, cut):
        cfg = _cfg({**long_clip, "clip": path}, tmp_path / "out")
        with pytest.raises(ValueError, match=f"input={path}: FFmpeg cannot read it as a video") as caught:
            check_deblur(cfg)
        assert "\n" not in str(caught.value)
    with pytest.raises(FileNotFoundError, match="input=.*missing.mp4: no such capture folder, photo or video"):
        check_deblur(_cfg({**long_clip, "clip": tmp_path / "missing.mp4"}, tmp_path / "out"))
    # Without its .gcsv and without embedded telemetry: refused naming the clip, before any frame is decoded.
    bare = tmp_path / "bare.mp4"
    bare.write_bytes(long_clip["clip"].read_bytes())
    with pytest.raises(ValueError, match="bare.mp4: no bare.gcsv beside it"):
        deblur_cli.run(_cfg({**long_clip, "clip": bare}, tmp_path / "out"))
    # A still image is a photo, whatever FFmpeg could make of it.
    (tmp_path / "still.tif").write_bytes(b"II*\x00")
    assert is_clip(garbage) and not is_clip(tmp_path / "still.tif") and not is_clip(tmp_path)
    # A video output needs a video input; frames= malformed: both before any work.
    with pytest.raises(ValueError, match="out=.*x.mp4: a video is written for a video input only"):
        check_deblur(_cfg({**long_clip, "clip": tmp_path}, tmp_path / "x.mp4"))
    with pytest.raises(ValueError, match="frames: the step"):
        check_deblur(_cfg(long_clip, tmp_path / "out", "frames=0:9:0"))
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.mp4").exists()


def test_an_undecodable_clip_is_a_usage_error_of_the_command(tmp_path):
    garbage = tmp_path / "garbage.mov"
    garbage.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 8)
    (tmp_path / "device.yaml").write_text("image_size: [120, 160]\nfx: 150\nfy: 150\ncx: 79.5\ncy: 59.5\n")
    command = Path(sys.executable).parent / "imuedge-deblur"
    argv = [str(command), f"input={garbage}", f"calibration={tmp_path / 'device.yaml'}", f"out={tmp_path / 'out'}"]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert f"input={garbage}: FFmpeg cannot read it as a video" in lines[0]
    assert not (tmp_path / "out").exists()


def test_the_searches_score_search_frames_of_the_frames_and_every_frame_is_deblurred(long_clip, tmp_path):
    searches = ("time_offset=auto", "offset_search=[-0.01,0.01]", "search_frames=3")
    report = deblur_cli.run(_cfg(long_clip, tmp_path / "out", "passthrough_px=1000", "consistency=false", *searches))
    assert report["time_offset_frames"] == [0, 4, 9] and report["settings"]["search_frames"] == 3
    assert [row["frame"] for row in report["frames"]] == list(range(10))


def test_a_clip_too_large_for_the_temporary_folder_is_refused_before_decoding(long_clip, monkeypatch):
    monkeypatch.setattr("shutil.disk_usage", lambda path: shutil._ntuple_diskusage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(ValueError, match=r"video .*clip.mp4: its 10 frame\(s\) asked for need 0.0 GB"):
        DecodedFrames(probe_clip(long_clip["clip"]), range(10))


def test_imu_log_overrides_the_clip_s_telemetry_and_a_clip_without_exposures_needs_exposure_s(long_clip, tmp_path):
    # The clip alone (its .gcsv renamed): imu_log= names the log; its orientation maps the axes
    # (sensor -> Gyroflow's frame, then yxz to the camera's).
    clip = tmp_path / "walk.mp4"
    clip.write_bytes(long_clip["clip"].read_bytes())
    log = tmp_path / "logger.gcsv"
    log.write_text(long_clip["clip"].with_suffix(".gcsv").read_text())
    fast = ("passthrough_px=1000", "frames=0:2")
    report = deblur_cli.run(_cfg({**long_clip, "clip": clip}, tmp_path / "out", f"imu_log={log}", *fast))
    assert report["video"]["gyro"] == f"imu_log={log}" and report["axes"] == "yxz" and report["axes_source"] == "log"
    # Two passed-through frames: their pair is not scored (outputs = inputs, nothing to measure).
    assert len(report["frames"]) == 2 and report["burst_consistency"] == []
    # out= a folder: the frames as PNG, named after the clip and the frame's index.
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert written == ["report.json", "walk_000000_deblurred.png", "walk_000001_deblurred.png"]
    cfg = _cfg(long_clip, tmp_path / "none", *fast)
    cfg.exposure_s = None
    with pytest.raises(ValueError, match=r"clip.mp4: the clip's metadata gives no exposure time; give exposure_s="):
        deblur_cli.run(cfg)
    cfg.exposure_s, cfg.frame_start_s = EXPOSURE, 1.0
    with pytest.raises(ValueError, match="frame_start_s= is for a photo"):
        deblur_cli.run(cfg)
    assert not (tmp_path / "none").exists()


def test_an_interrupted_run_leaves_a_complete_video_of_the_frames_so_far_and_an_error_none(
    long_clip, tmp_path, monkeypatch
):
    from imuedge.real import capture

    real = capture._deblur_one

    def stop_at_frame_2(loaded, motion, request, index, *rest):
        if index == 2:
            raise stop
        return real(loaded, motion, request, index, *rest)

    monkeypatch.setattr(capture, "_deblur_one", stop_at_frame_2)
    for stop, kept in ((KeyboardInterrupt(), True), (RuntimeError("boom"), False)):
        out = tmp_path / f"{kept}.mp4"
        with pytest.raises(type(stop)):
            deblur_cli.run(_cfg(long_clip, out, "passthrough_px=1000", "frames=0:5", "consistency=false"))
        assert out.exists() == kept and not list(tmp_path.glob(f".{kept}.*"))  # no temporary file left
        if kept:
            assert _decode(out)[1] == long_clip["pts"][:2].tolist()


def test_the_output_video_keeps_the_source_s_sound_over_its_frames(tmp_path):
    # A source with video (pts 0, 9000, ... of 1/90000) and AAC sound; three of its frames written
    # with their pts: the sound packets of their span come along byte for byte, the others do not.
    source = tmp_path / "with_sound.mp4"
    with av.open(str(source), "w") as container:
        video = container.add_stream("libx264rgb", rate=10)
        video.width, video.height, video.pix_fmt = 32, 32, "rgb24"
        sound = container.add_stream("aac", rate=8000)
        sound.layout = "mono"
        for index in range(10):
            frame = av.VideoFrame.from_ndarray(np.full((32, 32, 3), 20 * index, np.uint8), format="rgb24")
            frame.pts = index
            for packet in video.encode(frame):
                container.mux(packet)
        tone = np.sin(2 * np.pi * 440 * np.arange(8000) / 8000).astype(np.float32)[None]
        for start in range(0, 8000, 1024):
            chunk = av.AudioFrame.from_ndarray(
                np.ascontiguousarray(tone[:, start : start + 1024]), format="flt", layout="mono"
            )
            chunk.sample_rate, chunk.pts = 8000, start
            for packet in sound.encode(chunk):
                container.mux(packet)
        for stream in (video, sound):
            for packet in stream.encode():
                container.mux(packet)
    writer = ClipWriter(tmp_path / "out.mp4", TIME_BASE, fractions.Fraction(10), audio_from=source)
    for index in (3, 4, 5):
        writer.write(np.zeros((32, 32, 3), np.uint8), index * PERIOD)
    writer.close()

    def sound_packets(path: Path) -> list[tuple[float, bytes]]:
        with av.open(str(path)) as container:
            return [
                (float(p.pts * p.time_base), bytes(p))
                for p in container.demux(container.streams.audio[0])
                if p.pts is not None and p.size
            ]

    copied, original = sound_packets(tmp_path / "out.mp4"), sound_packets(source)
    assert copied and all(0.3 <= time < 0.6 for time, _ in copied)
    assert copied == [(time, data) for time, data in original if 0.3 <= time < 0.6]
    assert _decode(tmp_path / "out.mp4")[1] == [3 * PERIOD, 4 * PERIOD, 5 * PERIOD]
