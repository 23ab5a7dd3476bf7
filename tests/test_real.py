"""Real-photo path: device calibration, burst consistency and imuedge-deblur on a synthetic capture."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from helpers import lens_spots, spot_centroids
from hydra import compose, initialize_config_module

from imuedge import kernel_blur
from imuedge.baselines import wiener_deconv
from imuedge.cli import deblur as deblur_cli
from imuedge.data.deadleaves import dead_leaves
from imuedge.imu.io import FrameTimes, IMULog
from imuedge.io import significant
from imuedge.paths import shared_dir
from imuedge.real import Calibration, burst_consistency, compare_with_blurred, make_restorer, register_frames
from imuedge.real.capture import REPORT_EXACT, deblur_capture
from imuedge.real.output_folder import FRAME_OUTPUTS
from imuedge.real.response import decode, encode
from imuedge.real.rolling import RotationTrack, frame_span, reference_time, rolling_shutter_blur, row_homographies

REAL = shared_dir() / "real"  # $IMUEDGE_SHARED/real, else ../shared/real
SHIELD_CALIBRATION = Path(__file__).resolve().parents[1] / "experiments" / "real" / "deepgyro_shield.yaml"


def test_calibration_rescales_and_crops_intrinsics():
    calibration = Calibration.from_mapping(
        {"image_size": [400, 300], "fx": 500, "fy": 500, "cx": 149.5, "cy": 199.5, "crop": [50, 0, 300, 300]}
    )
    k = calibration.intrinsics((150, 150))  # the 300 × 300 crop at half size
    torch.testing.assert_close(k[0, 0], torch.tensor(250.0, dtype=torch.float64))
    # pixel centres: x' = (x + 0.5) s − 0.5; the crop moves the principal point up by 50 px first
    torch.testing.assert_close(k[0, 2], torch.tensor(74.5, dtype=torch.float64))
    torch.testing.assert_close(k[1, 2], torch.tensor(74.5, dtype=torch.float64))
    with pytest.raises(ValueError, match="aspect ratio"):
        calibration.intrinsics((150, 200))


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"fx": 1}, r"missing key\(s\) \['image_size', 'fy', 'cx', 'cy'\]"),
        ({"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "focal": 3}, r"unknown key\(s\) \['focal'\]"),
        ({"image_size": [2, 2], "fx": -1, "fy": 1, "cx": 0, "cy": 0}, "fx and fy must be > 0"),
        ({"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "axes": "XXZ"}, "orientation must be"),
        ({"image_size": [2, 2], "fx": "a", "fy": 1, "cx": 0, "cy": 0}, "must be finite numbers"),
        ({"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "gyro_scale": 0}, "gyro_scale must be > 0"),
        (
            {"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "readout_direction": "up"},
            "readout_direction must be one of top_to_bottom",
        ),
        (
            {"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "distortion": [0.1, 0.2]},
            "distortion must hold 4, 5 or 8",
        ),
        (
            {"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "distortion": "barrel"},
            "distortion must be a list of numbers",
        ),
        ({"image_size": [2, 2], "fx": float("inf"), "fy": 1, "cx": 0, "cy": 0}, "fx must be a finite number, got inf"),
        ({"image_size": [2, 2], "fx": 1, "fy": 1, "cx": float("nan"), "cy": 0}, "cx must be a finite number, got nan"),
        ({"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "readout_s": float("inf")}, "readout_s must be a"),
        (
            {"image_size": [2, 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0, "readout_s": 24.5},
            r"readout_s must be in \[0, 0.5\] s, got 24.5 \(24.5 looks like ms: 0.0245 s\)",
        ),
        ({"image_size": [float("inf"), 2], "fx": 1, "fy": 1, "cx": 0, "cy": 0}, "must be finite numbers"),
        (
            {"image_size": [40, 30], "fx": 1, "fy": 1, "cx": 10, "cy": 10, "crop": [10, 0, 40, 30]},
            r"crop \[10, 0, 40, 30\] \(top, left, height, width\) must lie inside image_size \[40, 30\]",
        ),
        (
            {"image_size": [40, 30], "fx": 1, "fy": 1, "cx": 10, "cy": 10, "crop": [0, -2, 40, 20]},
            "must lie inside image_size",
        ),
        ({"image_size": [40, 30], "fx": 1, "fy": 1, "cx": 300, "cy": 10}, "cx = 300 lies outside the 30x40 px image"),
        # SHIELD's intrinsics with image_size 2x: the principal point at a quarter of the frame.
        (
            {"image_size": [2160, 3840], "fx": 1558.7, "fy": 1558.7, "cx": 939.7, "cy": 518.4},
            r"cx = 939.7 lies 26% of the width from the centre of the 3840x2160 px image_size .*: are image_size",
        ),
        # fx / 10: a field of view no rectilinear lens has; a fisheye's limit is wider, still exceeded.
        (
            {"image_size": [1080, 1920], "fx": 155.9, "fy": 1558.7, "cx": 939.7, "cy": 518.4},
            r"fx = 155.9 px gives a 162° field of view across the 1920 px of image_size, more than a brown_conrady",
        ),
        (
            {"image_size": [480, 848], "fx": 36.9, "fy": 36.9, "cx": 423.5, "cy": 239.5, "distortion_model": "fisheye"},
            r"fx = 36.9 px gives a \d+° field of view across the 848 px .* more than a fisheye lens sees \(250°\)",
        ),
    ],
)
def test_calibration_bad_values(values, message):
    with pytest.raises(ValueError, match=message):
        Calibration.from_mapping(values, "device.yaml")


def test_calibration_camera_checks_pass_real_cameras():
    # The shipped calibrations (a phone, a cropped phone, an action camera's fisheye at 98° and
    # beyond) and a wide fisheye whose field is 200°, at the limits' right side.
    for name in ("deepgyro_shield", "mars_logger", "gopro_max_hero"):
        Calibration.from_yaml(SHIELD_CALIBRATION.parent / f"{name}.yaml")
    fisheye = {"image_size": [480, 848], "fy": 243.0, "cx": 423.5, "cy": 239.5, "distortion_model": "fisheye"}
    Calibration.from_mapping({**fisheye, "fx": 848 / 2 / math.radians(100)})
    Calibration.from_mapping(
        {"image_size": [1080, 1920], "fx": 960 / math.tan(math.radians(74)), "fy": 1500, "cx": 1000, "cy": 500}
    )


def _brown_conrady(x: np.ndarray, y: np.ndarray, k1, k2, p1, p2, k3):
    # The lens model OpenCV calibrates, written out: undistorted normalised (x, y) -> distorted.
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    return x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y


def test_undistort_puts_each_point_where_the_pinhole_projects_it():
    # Calibrated at 240 × 320, frames at half size: dots drawn where the lens model puts nine scene
    # points must come out of undistort() at their pinhole projections (the intrinsics() of the
    # frame), within 0.25 px, although the lens moved them by up to several pixels.
    coefficients = (0.25, -0.1, 0.002, -0.003, 0.05)
    calibration = Calibration.from_mapping(
        {"image_size": [240, 320], "fx": 200.0, "fy": 205.0, "cx": 165.0, "cy": 117.0, "distortion": list(coefficients)}
    )
    size = (120, 160)
    k = calibration.intrinsics(size).numpy()
    xs, ys = np.meshgrid(np.linspace(-0.6, 0.6, 3), np.linspace(-0.45, 0.45, 3))
    xs, ys = xs.ravel(), ys.ravel()
    xd, yd = _brown_conrady(xs, ys, *coefficients)
    image = lens_spots(k, size, xd, yd)
    flat = calibration.undistort(image)[0, 0].double().numpy()
    assert flat.shape == size
    expected = np.stack((k[0, 0] * xs + k[0, 2], k[1, 1] * ys + k[1, 2]), 1)
    moved = np.hypot(k[0, 0] * (xd - xs), k[1, 1] * (yd - ys))
    assert moved.max() > 4.0  # the lens matters at this strength
    assert np.hypot(*(spot_centroids(flat, expected) - expected).T).max() < 0.25
    # Pixels from outside the frame repeat its edge instead of turning black.
    bright = calibration.undistort(torch.ones(1, 3, *size, dtype=torch.float64))
    assert float(bright.min()) > 0.999
    no_lens = Calibration.from_mapping({"image_size": [240, 320], "fx": 200.0, "fy": 205.0, "cx": 165.0, "cy": 117.0})
    assert no_lens.undistort(image) is image


def test_shipped_shield_calibration_loads():
    calibration = Calibration.from_yaml(SHIELD_CALIBRATION)
    assert calibration.readout_s == pytest.approx(0.0244944)
    assert np.linalg.det(calibration.axis_matrix()) == pytest.approx(1.0)
    with pytest.raises(FileNotFoundError, match="calibration file .* does not exist"):
        Calibration.from_yaml(SHIELD_CALIBRATION.with_name("missing.yaml"))


def _scene(size: int = 128, seed: int = 0) -> torch.Tensor:
    return torch.from_numpy(dead_leaves(size, np.random.default_rng(seed))[0]).double()[None, None]


def test_burst_consistency_is_perfect_for_identical_frames_and_rewards_a_correct_deblur():
    scene = _scene()
    identity = torch.eye(3, dtype=torch.float64)
    same = burst_consistency(scene.float(), scene.float(), identity)
    assert same["ncc"] == pytest.approx(1.0, abs=1e-6) and same["edge_f"] == pytest.approx(1.0)
    # The same scene through a horizontal and a vertical 9-px blur: the blurred pair disagrees; the
    # pair deblurred with its true kernels agrees better on both measures.
    horizontal = torch.zeros(1, 1, 9, 9, dtype=torch.float64)
    horizontal[..., 4, :] = 1 / 9
    vertical = horizontal.transpose(-1, -2)
    a, b = kernel_blur(scene, horizontal), kernel_blur(scene, vertical)
    blurred = burst_consistency(a.float(), b.float(), identity)
    restored = burst_consistency(
        wiener_deconv(a, horizontal, 1e-3).clamp(0, 1).float(),
        wiener_deconv(b, vertical, 1e-3).clamp(0, 1).float(),
        identity,
    )
    assert restored["ncc"] > blurred["ncc"] + 0.02
    assert restored["edge_f"] > blurred["edge_f"] + 0.1


def test_the_next_frame_is_predicted_best_by_the_sharp_scene_and_worst_by_a_smoothed_one():
    # A still scene seen by two rolling-shutter frames of a shaking camera: the sharp scene, warped
    # to frame 1's view and blurred as frame 1 was, predicts frame 1 (noise apart) exactly; frame 0
    # as recorded predicts it less well, and frame 0 smoothed further less well still. Where the
    # burst consistency rewards frames for agreeing (blurred frames agree), this rewards the scene.
    from imuedge.real.consistency import cross_frame_prediction, frame_homography, reference_times
    from imuedge.real.rolling import frame_blur

    time = np.arange(0.0, 0.5, 0.005)
    log = IMULog(
        time,
        np.stack((0.6 * np.sin(2 * np.pi * 7 * time), 1.0 + 0.8 * np.sin(2 * np.pi * 11 * time), 0.1 + 0 * time), 1),
    )
    frames = FrameTimes([0.1, 0.2], 0.03, 0.02)
    k = Calibration.from_mapping(
        {"image_size": [128, 160], "fx": 150.0, "fy": 150.0, "cx": 79.5, "cy": 63.5, "axes": "XYZ"}
    ).intrinsics((128, 160))
    scene = torch.from_numpy(dead_leaves(160, np.random.default_rng(4))[0][:128]).double()[None, None]
    times = reference_times(frames, [0, 1], (128, 160), 0.0)
    homography = frame_homography(log, times[0], times[1], k)
    from kornia.geometry.transform import warp_perspective

    seen = warp_perspective(scene, homography[None], (128, 160), align_corners=True, padding_mode="reflection")
    noise = torch.Generator().manual_seed(0)
    blurred = [frame_blur(view, log, frames, i, k) for i, view in enumerate((scene, seen))]
    observed = blurred[1] + 0.003 * torch.randn(blurred[1].shape, generator=noise, dtype=torch.float64)
    score = {
        name: cross_frame_prediction(estimate.float(), observed.float(), homography, log, frames, 1, k, 0.0, margin=20)
        for name, estimate in (
            ("sharp", scene),
            ("blurred", blurred[0]),
            ("smoothed", kernel_blur(blurred[0], torch.full((1, 1, 5, 5), 1 / 25.0).double())),
        )
    }
    assert score["sharp"]["ncc"] > 0.995 and score["sharp"]["detail"] > 0.9, score
    # Measured: detail 0.999, 0.909, 0.851.
    assert score["sharp"]["detail"] > score["blurred"]["detail"] + 0.05 > score["smoothed"]["detail"] + 0.05, score
    assert score["sharp"]["ncc"] > score["blurred"]["ncc"] > score["smoothed"]["ncc"], score


def test_registration_from_the_images_recovers_a_known_homography():
    # A blurred scene moved by a rotation, a shift and a little perspective: ECC (started from
    # phase correlation) finds the homography; a pair that shares no structure is refused.
    from kornia.geometry.transform import warp_perspective

    scene = kernel_blur(_scene(192, seed=3), torch.full((1, 1, 5, 5), 1 / 25, dtype=torch.float64))
    angle = 0.03
    truth = torch.tensor(
        [[np.cos(angle), -np.sin(angle), 6.5], [np.sin(angle), np.cos(angle), -4.0], [2e-5, -1e-5, 1.0]],
        dtype=torch.float64,
    )
    moved = warp_perspective(scene, truth[None], (192, 192), align_corners=True)
    found = register_frames(scene.float(), moved.float())
    points = torch.tensor([[40.0, 40.0, 1.0], [150.0, 60.0, 1.0], [96.0, 150.0, 1.0]], dtype=torch.float64).T
    expected, got = truth @ points, found @ points
    assert torch.allclose(got[:2] / got[2], expected[:2] / expected[2], atol=0.3)
    with pytest.raises(ValueError, match="ECC did not converge"):
        register_frames(scene.float(), torch.zeros_like(scene).float())
    with pytest.raises(ValueError, match="correlate"):  # another scene
        register_frames(scene.float(), _scene(192, seed=4).float())


def test_gain_over_blurred_is_stated_only_beyond_the_spread():
    def rows(gains):
        return [{"blurred": {"ncc": 0.5, "edge_f": 0.5}, "tls": {"ncc": 0.5 + g, "edge_f": 0.5 - g}} for g in gains]

    clear = compare_with_blurred(rows([0.02, 0.03, 0.025, 0.028, 0.022]), "tls")
    assert clear["ncc"]["verdict"] == "above blurred" and clear["edge_f"]["verdict"] == "below blurred"
    assert clear["ncc"]["mean"] == pytest.approx(0.025) and clear["ncc"]["interval"][0] > 0
    mixed = compare_with_blurred(rows([0.05, -0.04, 0.01, -0.02]), "tls")
    assert mixed["ncc"]["verdict"] == "within the spread"
    assert mixed["ncc"]["interval"][0] < 0 < mixed["ncc"]["interval"][1]
    assert compare_with_blurred(rows([0.1]), "tls")["ncc"]["verdict"] == "within the spread"


def test_restorer_names_and_missing_checkpoint():
    with pytest.raises(ValueError, match="method must be one of"):
        make_restorer("magic")
    with pytest.raises(FileNotFoundError, match="checkpoint must name an existing"):
        make_restorer("checkpoint", checkpoint="nope.ckpt")
    blurred = torch.rand(2, 1, 40, 40)
    kernel = torch.full((2, 1, 5, 5), 1 / 25)
    assert make_restorer("tls", max_kernel=5)(blurred, kernel).shape == blurred.shape


def test_one_registry_serves_eval_and_real_photos_with_their_own_settings():
    # imuedge-eval's rows: the stored model as it is; imuedge-deblur's: f-step padding for the
    # largest kernel and fast FFT sizes. Both through make_restorer, checked against load_module.
    from imuedge.evaluation import make_method
    from imuedge.lit import load_module
    from imuedge.zoo import checkpoint_path

    gen = torch.Generator().manual_seed(3)
    blurred, kernel = torch.rand(1, 1, 45, 38, generator=gen), torch.rand(1, 1, 9, 9, generator=gen)
    kernel = kernel / kernel.sum()
    stored = load_module(checkpoint_path("small"))
    with torch.no_grad():
        plain = stored(blurred, kernel)[-1]
        wide = load_module(
            checkpoint_path("small"), overrides={**stored.hparams.overrides, "padding": 129, "fast_fft": True}
        )(blurred, kernel)[-1]
    torch.testing.assert_close(make_method("tls")(blurred, kernel, None), plain, rtol=0, atol=0)
    torch.testing.assert_close(make_restorer("checkpoint", checkpoint="small")(blurred, kernel), plain, rtol=0, atol=0)
    real = make_restorer("tls", max_kernel=257, fast_fft=True)(blurred, kernel)
    torch.testing.assert_close(real, wide, rtol=0, atol=0)
    assert not torch.equal(real, plain)  # other FFT sizes: equal to rounding (a 9 × 9 kernel needs no more padding)
    # An old checkpoint's hyperparameter names as overrides (the scripts of earlier rows pass them).
    renamed = make_restorer(
        "checkpoint",
        checkpoint="small",
        checkpoint_overrides={"model_overrides": {**stored.hparams.overrides, "padding": 129, "fast_fft": True}},
    )(blurred, kernel)
    torch.testing.assert_close(renamed, wide, rtol=0, atol=0)


FOCAL, WIDTH, HEIGHT, EXPOSURE, READOUT, OFFSET = 150.0, 160, 120, 0.03, 0.02, 0.004


def _synthetic_capture(root: Path, response: str = "srgb") -> tuple[Path, Path]:
    """A DeepGyro-layout folder: 3 rolling-shutter-blurred frames (PNG), their timing, a 200 Hz log.

    The scenes are light, blurred in light and stored through the ``response`` curve (sRGB, as a
    phone's frames); ``sharp/<frame>.npy`` holds each scene through the same curve (the truth).
    """
    time = np.arange(0.0, 0.6, 0.005)
    rates = np.stack((0.4 * np.sin(2 * np.pi * 5 * time), 1.2 + 0.8 * np.sin(2 * np.pi * 9 * time), 0.2 + 0 * time), 1)
    log = IMULog(time, rates)
    frames = FrameTimes(0.15 + OFFSET + np.arange(3) * 0.1, EXPOSURE, READOUT)
    calibration = {
        "image_size": [HEIGHT, WIDTH],
        "fx": FOCAL,
        "fy": FOCAL,
        "cx": (WIDTH - 1) / 2,
        "cy": (HEIGHT - 1) / 2,
        "axes": "XYZ",
        "readout_s": READOUT,
    }
    k = Calibration.from_mapping(calibration).intrinsics((HEIGHT, WIDTH))
    (root / "images").mkdir(parents=True)
    rng = np.random.default_rng(1)
    for index in range(3):
        scene = torch.from_numpy(dead_leaves(WIDTH, rng)[0][:HEIGHT]).double()[None, None]
        track = RotationTrack(log, frame_span(frames, index, HEIGHT, OFFSET))
        rows = frames.start[index] - OFFSET + torch.arange(HEIGHT, dtype=torch.float64) * READOUT / HEIGHT
        t_ref = reference_time(frames, index, HEIGHT, OFFSET)
        blurred = rolling_shutter_blur(scene, row_homographies(track, k, rows, EXPOSURE, t_ref, 32))
        tint = torch.tensor([0.9, 1.0, 0.8], dtype=torch.float64)[None, :, None, None]
        stored = encode(blurred * tint, response)[0].permute(1, 2, 0).numpy()
        bgr = cv2.cvtColor((stored * 255).round().astype(np.uint8), cv2.COLOR_RGB2BGR)
        cv2.imwrite(str(root / "images" / f"{index + 1:04d}.png"), bgr)
        (root / "sharp").mkdir(exist_ok=True)
        np.save(root / "sharp" / f"{index + 1:04d}.npy", encode(scene * tint, response)[0].numpy())
    lines = [f"{round(t * 1e9)} {round(EXPOSURE * 1e9)}" for t in frames.start]
    (root / "images" / "images.txt").write_text("\n".join(lines) + "\n")
    (root / "imu").mkdir()
    events = [f"4 {round(t * 1e9)} {w[0]:.6f} {w[1]:.6f} {w[2]:.6f}" for t, w in zip(time, rates, strict=True)]
    (root / "imu" / "imu.txt").write_text("\n".join(events) + "\n")
    calibration_file = root / "device.yaml"
    if response != "srgb":  # the default
        calibration["deblur"] = {"response": response}
    calibration_file.write_text("\n".join(f"{key}: {value}" for key, value in calibration.items()) + "\n")
    return root, calibration_file


def _deblur_cfg(capture: Path, calibration: Path, out: Path, *overrides: str):
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        return compose(
            "deblur",
            overrides=[
                f"input={capture}",
                f"calibration={calibration}",
                f"out={out}",
                "scale=1.0",
                "kernel_size=41",
                "grid=[2,2]",
                "offset_tile_size=64",
                *overrides,
            ],
        )


def test_deblur_command_on_a_synthetic_capture_writes_every_output_and_a_report(tmp_path):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    out = tmp_path / "out"
    report = deblur_cli.run(_deblur_cfg(capture, calibration, out, "method=wiener", "offset_search=[-0.01,0.02]"))
    assert abs(report["time_offset_s"] - OFFSET) < 0.002  # the offset the capture was made with
    assert report["time_offset_source"] == "estimated" and report["time_offset_observable"]
    low, high = report["time_offset_interval_s"]
    assert low <= OFFSET <= high and report["time_offset_reason"] == ""
    assert [frame["frame"] for frame in report["frames"]] == [0, 1, 2]
    # Residual blur of the gyro kernels, per frame: Wiener with the right kernels removes most of it
    # (measured 0.52 → 0.09, 0.70 → 0.27, 0.74 → 0.40 at the true offset).
    for frame in report["frames"]:
        assert (
            frame["residual_blur"]["blurred"] > 0.4
            and frame["residual_blur"]["wiener"] < frame["residual_blur"]["blurred"] - 0.2
        )
    assert report["residual_blur_smaller"] == 3
    assert set(report["residual_blur_mean"]) == {"blurred", "wiener"}
    for stem in ("0001", "0002", "0003"):
        for suffix in ("_deblurred.png", "_edges.png", "_edge_probability.png", "_panel.jpg"):
            assert (out / f"{stem}{suffix}").is_file()
    deblurred = cv2.imread(str(out / "0001_deblurred.png"))
    assert deblurred.shape == (HEIGHT, WIDTH, 3)
    assert report["detail_resolution"] == {"working_size": [HEIGHT, WIDTH], "scale": 1.0}
    written = json.loads((out / "report.json").read_text())
    assert written["method"] == "wiener" and len(written["burst_consistency"]) == 2
    # Three different scenes: ECC cannot register them, so each pair falls back to the gyro, and says so.
    assert [row["registration"] for row in written["burst_consistency"]] == ["gyro", "gyro"]
    assert set(written["burst_consistency_gain"]) == {"ncc", "edge_f"}
    assert set(written["burst_consistency_mean"]) == {"blurred", "wiener"}
    # Frame a's estimate, blurred as frame b was, against frame b: the deblurred one predicts it better.
    assert set(written["prediction_gain"]) == {"ncc", "detail"}
    assert written["prediction_mean"]["wiener"]["detail"] > written["prediction_mean"]["blurred"]["detail"]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_the_run_step_by_step_is_the_command_s_run(tmp_path):
    # Each step of imuedge-deblur as a library call, with its typed result; together they give the
    # report deblur_capture writes (timings apart).
    from imuedge.real.capture import (
        DeblurRequest,
        deblur_capture,
        deblur_frames,
        estimate_motion,
        load_frames,
        make_report,
        score_burst,
    )

    capture, calibration = _synthetic_capture(tmp_path / "capture")
    # One thread for both runs: FFTs on other thread counts differ in the last bits. The calibration's
    # gyro scale: a measured one carries those last bits (the FFT layouts differ) into every kernel.
    common = ("method=wiener", "offset_search=[-0.01,0.02]", "threads=1", "gyro_scale=null")
    cfg = _deblur_cfg(capture, calibration, tmp_path / "steps", *common)
    request = DeblurRequest.from_config(cfg)
    torch.set_num_threads(1)
    assert request.method == "wiener" and request.time_offset is None and request.options == {"nsr": 0.01}
    loaded = load_frames(request)
    assert loaded.size == (HEIGHT, WIDTH) and sorted(loaded.images) == [0, 1, 2] and loaded.settings["grid"] == [2, 2]
    motion = estimate_motion(loaded, request)
    assert motion.covered == [0, 1, 2] and not motion.skipped and abs(motion.time_offset - OFFSET) < 0.002
    assert motion.kernel_size == 41 and motion.offset.observable and motion.refinement is None
    frames = deblur_frames(loaded, motion, request)
    assert sorted(frames.outputs) == [0, 1, 2] and frames.output_size == [HEIGHT, WIDTH]
    assert (tmp_path / "steps" / "0002_panel.jpg").is_file() and len(frames.per_frame) == 3
    pairs = score_burst(loaded, motion, frames, request)
    assert [row["frames"] for row in pairs] == [[0, 1], [1, 2]] and all("prediction" in row for row in pairs)
    report = make_report(loaded, motion, frames, pairs, request, 1.0)
    whole = deblur_capture(_deblur_cfg(capture, calibration, tmp_path / "whole", *common))

    def untimed(value: dict) -> dict:
        # The command's report is rounded (imuedge.io.significant), the steps' is not: rounded alike.
        # (The command times its FFT layouts, transposed where faster, and they differ in the last bits.)
        value = significant(json.loads(json.dumps(value)), keep=REPORT_EXACT)
        value.pop("timing_s")
        for frame in value["frames"]:
            frame.pop("deblur_s"), frame.pop("threads")  # threads=auto follows the free cores
        return value

    assert untimed(report) == untimed(whole)


def test_deblur_command_measures_the_kernel_gyro_scale_apart_from_the_registration_one(tmp_path):
    # The synthetic capture is blurred with the rates as logged: the kernel scale is 1.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    cfg = _deblur_cfg(
        capture,
        calibration,
        tmp_path / "out",
        "method=blurred",
        f"time_offset={OFFSET}",
        "gyro_scale=auto",
        "consistency=false",
    )
    report = deblur_cli.run(cfg)
    low, high = report["gyro_scale_interval"]
    assert report["gyro_scale_source"] == "estimated" and low <= 1.0 <= high and abs(report["gyro_scale"] - 1) < 0.1
    assert report["gyro_scale_registration"] is not None and report["gyro_scale_curve"]["scales"]


def test_a_kernel_scale_the_frames_do_not_pin_down_keeps_the_calibration_s(tmp_path, monkeypatch):
    # As an offset does: the best of a flat curve is no evidence; the report says which was used and why.
    from imuedge.real import capture as capture_module
    from imuedge.real.time_offset import KernelScaleEstimate

    flat = KernelScaleEstimate(1.45, (0.9, 1.6), False, "flat curve", (0.9, 1.45, 1.6), (0.0, 0.0, 0.0))
    monkeypatch.setattr(capture_module, "estimate_kernel_scale", lambda *args, **kwargs: flat)
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    settings = ("method=blurred", f"time_offset={OFFSET}", "gyro_scale=auto", "consistency=false")
    report = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "out", *settings))
    assert report["gyro_scale"] == 1.0 and not report["gyro_scale_observable"]
    assert report["gyro_scale_source"] == "calibration (the frames' estimate is not observable)"
    assert report["gyro_scale_reason"] == "flat curve"


def test_deblur_command_takes_its_settings_from_the_calibration_file_and_writes_native_size(tmp_path, capsys):
    # No scale, kernel_size or grid on the command line: the calibration's deblur section and the
    # defaults (kernel_size=auto) fill them in; the deblurred photo comes out at the input's size.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    calibration.write_text(calibration.read_text() + "deblur: {scale: 0.5, grid: [2, 2]}\n")
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        cfg = compose(
            "deblur",
            overrides=[
                f"input={capture}",
                f"calibration={calibration}",
                f"out={tmp_path / 'out'}",
                "method=wiener",
                f"time_offset={OFFSET}",
                "deconvolve_at=working",
            ],
        )
    report = deblur_cli.run(cfg)
    assert report["scale"] == 0.5 and report["grid"] == [2, 2] and report["working_size"] == [HEIGHT // 2, WIDTH // 2]
    assert capsys.readouterr().out.count(f"made at {WIDTH // 2} x {HEIGHT // 2} (scale 0.5) and added to the {WIDTH} x")
    extent = max(frame["kernel_extent_px"] for frame in report["frames"])
    assert report["kernel_size"] % 2 == 1 and report["kernel_size"] >= extent
    assert report["output_size"] == [HEIGHT, WIDTH]
    assert cv2.imread(str(tmp_path / "out" / "0001_deblurred.png")).shape[:2] == (HEIGHT, WIDTH)
    # The edge maps are the working scale's (the panel's), at the output size: not empty, and each
    # working pixel a 2 × 2 block (Canny on the native-size output found no edge on the SHIELD burst).
    for stem in ("0001", "0002", "0003"):
        edges = cv2.imread(str(tmp_path / "out" / f"{stem}_edges.png"), cv2.IMREAD_GRAYSCALE)
        assert edges.shape == (HEIGHT, WIDTH) and set(np.unique(edges)) == {0, 255}
        assert (edges > 0).mean() > 0.01
        blocks = edges.reshape(HEIGHT // 2, 2, WIDTH // 2, 2)
        assert (blocks == blocks[:, :1, :, :1]).all()
    calibration.write_text(calibration.read_text().replace("scale: 0.5", "scales: 0.5"))
    with pytest.raises(ValueError, match="unknown deblur setting"):
        Calibration.from_yaml(calibration)


def test_deconvolving_at_the_photo_s_own_size_restores_more_than_the_working_scale_s_correction(tmp_path, capsys):
    # Searches at scale 0.5, the deconvolution at the photo's size (kernels drawn there): closer to
    # the sharp frames than the working scale's correction added to the photo, and said so.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    psnr = {}
    for where in ("native", "working", "bands"):
        out = tmp_path / where
        cfg = _deblur_cfg(
            capture,
            calibration,
            out,
            "method=hl",
            f"time_offset={OFFSET}",
            "scale=0.5",
            "kernel_size=auto",
            "consistency=false",
            f"deconvolve_at={where}",
        )
        report = deblur_cli.run(cfg)
        assert report["deconvolved_at"] == where and report["output_size"] == [HEIGHT, WIDTH]
        psnr[where] = np.mean([_psnr_to_sharp(capture, out, stem) for stem in ("0001", "0002", "0003")])
    assert psnr["native"] > psnr["working"] + 0.5, psnr  # measured 33.43 against 32.50 dB
    # bands: the working output's coarse band, the photo-size solve's fine one: 34.59 dB, above both.
    assert psnr["bands"] > psnr["native"] + 0.5, psnr
    # auto: the photo's size where the blur there fits native_max_kernel, else the working scale.
    for limit, where in ((151, "native"), (9, "working")):
        cfg = _deblur_cfg(
            capture,
            calibration,
            tmp_path / f"auto{limit}",
            "method=hl",
            f"time_offset={OFFSET}",
            "scale=0.5",
            "kernel_size=auto",
            "consistency=false",
            "deconvolve_at=auto",
            f"native_max_kernel={limit}",
        )
        assert deblur_cli.run(cfg)["deconvolved_at"] == where
    printed = capsys.readouterr().out
    assert "deconvolved at the photos' own 160 x 120" in printed
    assert "deconvolved at 80 x 60 for the coarse detail and at the photos' own 160 x 120 for the fine" in printed


def test_exact_grids_give_the_per_tile_reference_frames_and_fast_grids_differ_little(tmp_path):
    # Ours on the synthetic capture three ways: the per-tile path before issue 24 (one tile per network
    # call, exact grids, batch norm as its own layer), exact grids (fast_fft=false: the same frames to
    # 8-bit rounding) and fast grids (the default: a small change near tile borders).
    from benchmarks.benchmark_real import reference_path

    capture, calibration = _synthetic_capture(tmp_path / "capture")
    settings = ("method=tls", f"time_offset={OFFSET}", "consistency=false")
    outs = {name: tmp_path / name for name in ("reference", "exact", "fast")}
    with reference_path():
        deblur_cli.run(_deblur_cfg(capture, calibration, outs["reference"], *settings, "fast_fft=false"))
    exact = deblur_cli.run(_deblur_cfg(capture, calibration, outs["exact"], *settings, "fast_fft=false"))
    fast = deblur_cli.run(_deblur_cfg(capture, calibration, outs["fast"], *settings))
    assert exact["fast_fft"] is False and fast["fast_fft"] is True

    def frames(name):
        stems = ("0001", "0002", "0003")
        return np.stack([cv2.imread(str(outs[name] / f"{stem}_deblurred.png")).astype(int) for stem in stems])

    reference = frames("reference")
    assert np.abs(frames("exact") - reference).max() <= 1  # one 8-bit step: rounding
    fast_diff = np.abs(frames("fast") - reference)  # this capture's grids are nearly fast sizes: max 1 step
    assert fast_diff.max() <= 16 and fast_diff.mean() < 0.5


def test_deblur_fast_fft_must_be_a_boolean(tmp_path):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    with pytest.raises(ValueError, match=r"^fast_fft must be true or false, got 'sometimes'$"):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "out", "fast_fft=sometimes"))
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match=r"^threads must be 'auto' or a whole number >= 1"):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "out", "threads=0"))
    assert not (tmp_path / "out").exists()


def test_deblur_threads_setting_is_applied_and_reported_per_frame(tmp_path, monkeypatch):
    # threads=1 fixes the count (and leaves it so afterwards, as imuedge-train does); auto re-counts the
    # free cores before every frame, each frame's count in the report.
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    previous = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        settings = ("method=blurred", f"time_offset={OFFSET}", "consistency=false")
        report = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "one", *settings, "threads=1"))
        assert [frame["threads"] for frame in report["frames"]] == [1, 1, 1] and torch.get_num_threads() == 1
        report = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "auto", *settings))
        assert all(1 <= frame["threads"] <= os.cpu_count() for frame in report["frames"])
    finally:
        torch.set_num_threads(previous)


def test_deblur_command_with_a_given_offset_outside_the_log_says_so(tmp_path):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    message = r"no frame lies inside the IMU log .* at any time offset in \[5, 5\] s: .*check time_offset"
    with pytest.raises(ValueError, match=message):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "out", "method=blurred", "time_offset=5.0"))
    assert not (tmp_path / "out" / "report.json").exists()


def _psnr_to_sharp(capture: Path, out: Path, stem: str, margin: int = 8) -> float:
    written = cv2.cvtColor(cv2.imread(str(out / f"{stem}_deblurred.png")), cv2.COLOR_BGR2RGB) / 255.0
    sharp = np.load(capture / "sharp" / f"{stem}.npy").transpose(1, 2, 0)
    error = (written - sharp)[margin:-margin, margin:-margin]
    return float(10 * np.log10(1 / np.mean(error**2)))


def test_clipped_reach_keeps_the_blurred_frame_near_clipped_pixels_only(tmp_path):
    # A saturated block in one frame: with clipped_reach=4 the output there is the (rectified)
    # blurred frame, feathered; far from it the output is the plain run's, bit for bit.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    frame = cv2.imread(str(capture / "images" / "0002.png"))
    frame[60:66, 80:86] = 255
    cv2.imwrite(str(capture / "images" / "0002.png"), frame)
    common = ("method=wiener", f"time_offset={OFFSET}", "consistency=false", "frames=[1]", "rectify=false")
    plain = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "plain", *common))
    kept = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "kept", *common, "clipped_reach=4"))
    assert plain["settings"]["clipped_reach"] == 0 and kept["settings"]["clipped_reach"] == 4
    a, b = (cv2.imread(str(tmp_path / name / "0002_deblurred.png")).astype(int) for name in ("plain", "kept"))
    assert (a[:50] == b[:50]).all() and (a[:, :65] == b[:, :65]).all()  # > reach + feathering away
    assert np.abs(b[58:68, 78:88] - frame[58:68, 78:88]).max() <= 1  # the stored frame kept around the block
    assert np.abs(a[58:68, 78:88] - frame[58:68, 78:88]).max() > 10
    with pytest.raises(ValueError, match="clipped_reach must be >= 0"):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "bad", *common, "clipped_reach=-1"))
    with pytest.raises(ValueError, match="flat_keep must be a finite number >= 0"):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "bad", *common, "flat_keep=-1"))
    # flat_keep: the input kept where its texture is within the factor times its noise's: some of the
    # frame at 3 (the dead-leaves scenes are flat between their edges; measured 2 %), all of it at 1e6.
    kept = {}
    for factor in (3, 1e6):
        report = deblur_cli.run(
            _deblur_cfg(capture, calibration, tmp_path / f"f{factor}", *common, f"flat_keep={factor}")
        )
        assert report["settings"]["flat_keep"] == factor
        c = cv2.imread(str(tmp_path / f"f{factor}" / "0002_deblurred.png")).astype(int)
        kept[factor] = (np.abs(c - frame) <= 1).all(2).mean()
    assert 0.005 < kept[3] < 0.5 and kept[1e6] > 0.99


def test_deblurring_in_linear_light_restores_an_srgb_capture_better(tmp_path):
    # The frames were blurred in light and stored as sRGB: undoing the curve first (the default,
    # response=srgb) inverts the blur that happened; deblurring the encoded values (response=linear)
    # does not. Wiener at the true offset, measured 32.8 / 35.0 / 34.3 dB against 31.9 / 33.7 / 33.5.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    settings = ("method=wiener", f"time_offset={OFFSET}", "consistency=false")
    psnr = {}
    for response in ("srgb", "linear"):
        out = tmp_path / response
        report = deblur_cli.run(_deblur_cfg(capture, calibration, out, *settings, f"response={response}"))
        assert report["settings"]["response"] == response
        psnr[response] = [_psnr_to_sharp(capture, out, stem) for stem in ("0001", "0002", "0003")]
    assert all(good > bad + 0.4 for good, bad in zip(psnr["srgb"], psnr["linear"], strict=True)), psnr
    default = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "default", *settings))
    assert default["settings"]["response"] == "linear"  # measured on the twins: see DEBLUR_SETTINGS


def test_response_curves_invert_and_bad_ones_are_named():
    image = torch.rand(1, 3, 8, 8)
    for response in ("srgb", "linear", 2.2):
        assert torch.allclose(encode(decode(image, response), response), image, atol=1e-6)
    assert torch.allclose(decode(torch.tensor([[[[0.5]]]]), 2.0), torch.tensor(0.25))
    assert decode(torch.full((1, 3, 1, 1), 0.5), "srgb").max().item() == pytest.approx(
        0.2140, abs=1e-4
    )  # IEC 61966-2-1
    for bad in ("gamma", 0, -1.0):
        with pytest.raises(ValueError, match="response must be srgb, linear or a gamma > 0"):
            decode(image, bad)


def test_deblur_command_reports_each_skipped_frame_with_its_reason(tmp_path, capsys):
    # At this offset the first frame's exposure starts before the log: it is skipped, and said so.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    cfg = _deblur_cfg(capture, calibration, tmp_path / "out", "method=blurred", "time_offset=0.16", "consistency=false")
    report = deblur_cli.run(cfg)
    assert [frame["frame"] for frame in report["frames"]] == [1, 2]
    (skipped,) = report["skipped_frames"]
    assert skipped["frame"] == 0 and skipped["file"] == "0001.png" and "lies outside the IMU log" in skipped["reason"]
    assert json.loads((tmp_path / "out" / "report.json").read_text())["skipped_frames"] == [skipped]
    printed = capsys.readouterr().out
    assert "skipped frame 0 (0001.png): exposure [" in printed
    assert "deblurred 2 frame(s) with blurred" in printed and "skipped 1 (0001.png" in printed


def test_a_frame_whose_predicted_blur_is_under_a_pixel_is_passed_through_and_says_so(tmp_path, capsys):
    # The log's rates x 0.05 predict blurs of 0.1-0.4 px: no blur to remove, so each frame is written
    # as stored (byte for byte), the report and the console say so, and no frame is scored as deblurred.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    out = tmp_path / "out"
    cfg = _deblur_cfg(capture, calibration, out, "time_offset=0.004", "gyro_scale=0.05", "consistency=false")
    report = deblur_cli.run(cfg)
    assert report["passed_through"] == [0, 1, 2] and "residual_blur_mean" not in report
    for frame in report["frames"]:
        assert frame["passed_through"] and 0 < frame["predicted_blur_px"] < 1.0
        stem = frame["file"][:-4]
        stored, written = (
            cv2.imread(str(path)) for path in (capture / "images" / frame["file"], out / f"{stem}_deblurred.png")
        )
        assert np.array_equal(stored, written)
    assert "predicted blur 0." in capsys.readouterr().out
    # The same frames at full strength (about 5 px of blur) are deblurred; passthrough_px=0 never passes.
    for overrides in (("gyro_scale=1.0",), ("gyro_scale=0.05", "passthrough_px=0")):
        cfg = _deblur_cfg(
            capture,
            calibration,
            tmp_path / "again",
            "time_offset=0.004",
            "consistency=false",
            "overwrite=true",
            *overrides,
        )
        report = deblur_cli.run(cfg)
        assert report["passed_through"] == [] and not any(frame["passed_through"] for frame in report["frames"])
    assert max(frame["predicted_blur_px"] for frame in report["frames"]) < 1.0


@pytest.mark.slow
@pytest.mark.skipif(not REAL.is_dir(), reason="the shared real captures (../shared/real) are not on this machine")
def test_deblur_command_on_the_shared_deepgyro_burst(tmp_path):
    # Issue 23's acceptance run, the README's generic command (the settings come from the
    # calibration file): the offset of this constant-rotation burst is reported as not observable
    # with an interval as wide as the search (which a flat curve holding the prior does not widen),
    # every pair is registered from the images, outputs are full size.
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        cfg = compose(
            "deblur",
            overrides=[f"input={REAL / 'deepgyro-shield'}", f"calibration={SHIELD_CALIBRATION}", f"out={tmp_path}"],
        )
    report = deblur_cli.run(cfg)
    low, high = report["time_offset_interval_s"]
    search = report["time_offset_search_s"]
    assert not report["time_offset_observable"] and report["time_offset_reason"]
    assert high - low > 0.9 * (search[1] - search[0]) and report["time_offset_source"] == "prior"
    assert search[0] < report["time_offset_s"] < search[1]  # the prior, not a bound
    assert {row["registration"] for row in report["burst_consistency"]} == {"images"}
    assert report["output_size"] == [1080, 1920] and report["settings"]["scale"] == 0.25
    assert set(report["burst_consistency_gain"]) == {"ncc", "edge_f"}


def _turning_burst(rates: np.ndarray, time: np.ndarray, count: int) -> tuple[IMULog, FrameTimes, torch.Tensor, dict]:
    # One dead-leaves scene seen by `count` frames 80 ms apart that turn with the log (no blur):
    # the log, the frame timing, the intrinsics and the frames {index: (1, 3, H, W)}.
    from kornia.geometry.transform import warp_perspective

    from imuedge.real import frame_homography, reference_times

    log = IMULog(time, rates)
    frames = FrameTimes(0.1 + np.arange(count) * 0.08, 0.01, 0.0)
    k = Calibration.from_mapping(
        {"image_size": [HEIGHT, WIDTH], "fx": FOCAL, "fy": FOCAL, "cx": (WIDTH - 1) / 2, "cy": (HEIGHT - 1) / 2}
    ).intrinsics((HEIGHT, WIDTH))
    scene = torch.from_numpy(dead_leaves(WIDTH, np.random.default_rng(3))[0][:HEIGHT]).float()[None, None]
    times = reference_times(frames, list(range(count)), (HEIGHT, WIDTH), 0.0)
    images = {}
    for index in range(count):
        h = frame_homography(log, times[0], times[index], k).float()[None] if index else torch.eye(3)[None]
        images[index] = warp_perspective(scene, h, (HEIGHT, WIDTH), align_corners=True).expand(1, 3, -1, -1)
    return log, frames, k, images


def test_gyro_scale_of_a_synthetic_burst_is_recovered():
    # One scene seen by three frames that turn with the log; the log handed to the estimator reads
    # 1/1.25 of the true rates (a gain error): the registration of consecutive frames finds 1.25.
    from imuedge.real import estimate_gyro_scale, scale_rates

    time = np.arange(0.0, 0.6, 0.005)
    rates = np.stack((0.3 * np.sin(2 * np.pi * 3 * time), 0.9 + 0 * time, 0.1 + 0 * time), 1)
    log, frames, k, images = _turning_burst(rates, time, 3)
    estimate = estimate_gyro_scale(images, scale_rates(log, 1 / 1.25), frames, k, 0.0, border=8)
    assert estimate.gyro_scale == pytest.approx(1.25, abs=0.03)
    assert estimate.pairs == ((0, 1), (1, 2)) and len(estimate.scales) == len(estimate.ncc)
    with pytest.raises(ValueError, match="two consecutive frames"):
        estimate_gyro_scale({0: images[0], 2: images[2]}, log, frames, k, 0.0)


def test_wrong_axes_are_found_by_registering_consecutive_frames():
    # Four frames of one scene turning with the log: the log as given registers them best; with the
    # camera's x axis reversed, or x and y swapped, another mapping registers better and is named
    # with the fix.
    from imuedge.imu.io import remap_axes
    from imuedge.real.consistency import check_axes_against_frames
    from imuedge.real.plausibility import check_axes

    time = np.arange(0.0, 0.6, 0.005)
    rates = np.stack((0.4 + 0.3 * np.sin(2 * np.pi * 3 * time), 0.9 + 0 * time, 0.1 + 0 * time), 1)
    log, frames, k, images = _turning_burst(rates, time, 4)
    right = check_axes_against_frames(images, log, frames, k, 0.0)
    assert not right.better and right.pairs == 3 and right.given > 0.9
    check_axes(right, "XYZ", "calibration")  # nothing to refuse
    # The sensor's axes are the camera's; a calibration that says otherwise reads the log wrong.
    for axes, fixed, what in (("xYZ", "XYZ", "camera's x axis reversed"), ("YXZ", "XYZ", "axes mapped as 'XYZ'")):
        check = check_axes_against_frames(images, remap_axes(log, axes), frames, k, 0.0)
        assert check.better and check.best > check.given
        with pytest.raises(ValueError, match=f"axes '{axes}' .*register better with the {what} .*try axes: {fixed} in"):
            check_axes(check, axes, "calibration")
    assert check_axes_against_frames({0: images[0], 1: images[1]}, log, frames, k, 0.0) is None  # one pair


def test_deblur_command_on_one_photo_with_a_csv_log(tmp_path):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    rows = ["t,gx,gy,gz"] + [
        f"{int(line.split()[1]) * 1e-9:.9f},{line.split()[2]},{line.split()[3]},{line.split()[4]}"
        for line in (capture / "imu" / "imu.txt").read_text().splitlines()
    ]
    log = tmp_path / "log.csv"
    log.write_text("\n".join(rows) + "\n")
    start = int((capture / "images" / "images.txt").read_text().split()[0]) * 1e-9
    out = tmp_path / "out"
    photo = capture / "images" / "0001.png"
    report = deblur_cli.run(
        _deblur_cfg(
            photo,
            calibration,
            out,
            "method=wiener",
            f"imu_log={log}",
            f"frame_start_s={start}",
            f"exposure_s={EXPOSURE}",
            f"time_offset={OFFSET}",
        )
    )
    assert [frame["file"] for frame in report["frames"]] == ["0001.png"] and report["burst_consistency"] == []
    assert (out / "0001_deblurred.png").is_file()
    with pytest.raises(ValueError, match="is a photo: it needs frame_start_s=, exposure_s="):
        deblur_cli.run(_deblur_cfg(photo, calibration, tmp_path / "again", f"imu_log={log}"))


def test_deblur_command_takes_axes_and_readout_from_a_gcsv_header(tmp_path):
    # The capture's log written as a Gyroflow .gcsv whose sensor axes are the camera's turned by the
    # header's orientation, and a calibration without axes or readout: the header supplies both,
    # so the photo deblurs exactly as with the camera-frame CSV log and the full calibration.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    events = [line.split() for line in (capture / "imu" / "imu.txt").read_text().splitlines()]
    # orientation "YXz" takes the sensor to Gyroflow's standard frame, n = (s_y, s_x, -s_z), and
    # that frame is the camera's by GYROFLOW_TO_CAMERA "yxz", camera = (-n_y, -n_x, -n_z): in all,
    # camera = (-s_x, -s_y, s_z) ("xyZ"), so sensor = (-cam_x, -cam_y, cam_z).
    gcsv = [
        "GYROFLOW IMU LOG",
        "version,1.3",
        "id,test",
        "orientation,YXz",
        f"frame_readout_time,{READOUT * 1e3}",
        "tscale,1e-9",
        "gscale,1",
        "t,gx,gy,gz",
    ]
    gcsv += [f"{e[1]},{-float(e[2]):.6f},{-float(e[3]):.6f},{e[4]}" for e in events]
    log = tmp_path / "log.gcsv"
    log.write_text("\n".join(gcsv) + "\n")
    csv_log = tmp_path / "log.csv"
    csv_log.write_text("\n".join(["t,gx,gy,gz"] + [f"{int(e[1]) * 1e-9:.9f},{e[2]},{e[3]},{e[4]}" for e in events]))
    bare = tmp_path / "bare.yaml"
    bare.write_text(
        "".join(
            line + "\n" for line in calibration.read_text().splitlines() if not line.startswith(("axes", "readout_s"))
        )
    )
    start = int((capture / "images" / "images.txt").read_text().split()[0]) * 1e-9
    photo = capture / "images" / "0001.png"
    common = ("method=wiener", f"frame_start_s={start}", f"exposure_s={EXPOSURE}", f"time_offset={OFFSET}")
    report = deblur_cli.run(_deblur_cfg(photo, bare, tmp_path / "gcsv", f"imu_log={log}", *common))
    reference = deblur_cli.run(_deblur_cfg(photo, calibration, tmp_path / "csv", f"imu_log={csv_log}", *common))
    assert (report["axes"], report["axes_source"]) == ("xyZ", "log")
    assert (reference["axes"], reference["axes_source"]) == ("XYZ", "calibration")
    assert report["frames"][0]["kernel_extent_px"] == reference["frames"][0]["kernel_extent_px"]
    ours = cv2.imread(str(tmp_path / "gcsv" / "0001_deblurred.png")).astype(int)
    theirs = cv2.imread(str(tmp_path / "csv" / "0001_deblurred.png")).astype(int)
    assert np.abs(ours - theirs).max() <= 1
    # Without the header's orientation the same log gives other kernels.
    plain = tmp_path / "plain.gcsv"
    plain.write_text("\n".join(line for line in gcsv if not line.startswith("orientation")) + "\n")
    unturned = deblur_cli.run(_deblur_cfg(photo, bare, tmp_path / "plain", f"imu_log={plain}", *common))
    assert unturned["axes_source"] == "default"
    assert np.abs(cv2.imread(str(tmp_path / "plain" / "0001_deblurred.png")).astype(int) - theirs).max() > 10


def test_ours_restores_without_importing_lightning():
    # imuedge-deblur loads only the network of ours' checkpoints (imuedge.checkpoints.tls_network):
    # Lightning's import costs it 2-4 s. Checked in a fresh interpreter.
    code = (
        "import sys, torch\n"
        "from imuedge.methods import make_restorer\n"
        "import imuedge.real.capture\n"
        "restore = make_restorer('tls', max_kernel=33, fast_fft=True, fuse_batch_norm=True)\n"
        "assert restore(torch.rand(1, 1, 40, 40), torch.full((1, 1, 5, 5), 1 / 25)).shape == (1, 1, 40, 40)\n"
        "assert 'lightning' not in sys.modules, 'lightning was imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_twin_noise_level_reads_gaussian_noise_and_ignores_smooth_content():
    # Immerkær's estimate (the twins' noise level): σ of white noise, and ~0 for a smooth ramp
    # (its mask cancels every quadratic), so the blur of a real frame does not count as noise.
    from real.real_twin import noise_level

    rng = np.random.default_rng(0)
    ys, xs = np.mgrid[0:200, 0:300] / 300.0
    ramp = 0.2 + 0.5 * xs + 0.2 * ys**2
    assert noise_level(ramp) < 1e-6
    for sigma in (0.002, 0.02):
        assert noise_level(ramp + rng.normal(0, sigma, ramp.shape)) == pytest.approx(sigma, rel=0.05)


def test_deblur_command_refines_the_gyro_scale_by_the_echoes_when_asked(tmp_path, capsys):
    # The synthetic capture told rates x 0.8 (gyro_scale=0.8): refine=burst with the echo criterion
    # profiles the scale alone, by the frames deblurred at each candidate, and moves it toward 1.25.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    cfg = _deblur_cfg(
        capture,
        calibration,
        tmp_path / "out",
        "time_offset=0.004",
        "gyro_scale=0.8",
        "consistency=false",
        "refine=burst",
        "refine_criterion=echoes",
        "frames=[0,1]",
    )
    report = deblur_cli.run(cfg)
    refinement = report["motion_refinement"]
    assert refinement["criterion"] == "echoes" and list(refinement["burst"]["readings"]) == ["scale"]
    assert refinement["burst"]["correction"]["scale"] > 1.1
    assert "echoes" in capsys.readouterr().out
    with pytest.raises(ValueError, match="refine_criterion must be spectra or echoes"):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "bad", "refine_criterion=look"))


def test_a_frame_whose_output_echoes_more_than_its_input_is_flagged_and_kept_with_fallback(tmp_path, capsys):
    # Rates x 2.5: kernels far too long, so the deblurred frames repeat their edges (reversed copies)
    # more than the blurred ones; each is flagged, and fallback=blurred writes the stored frame instead.
    # (The default kernel fit mends kernels this wrong: sharper on 3 of 3, so it is off here.)
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    common = (
        "method=hl",
        "time_offset=0.004",
        "gyro_scale=2.5",
        "consistency=false",
        "kernel_size=61",
        "kernel_fit=none",
    )
    report = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "flag", *common))
    assert report["worse_than_input"] == [0, 1, 2] and report["echoes_fewer"] == 0
    assert "verdict: sharper on 0 of 3 frame(s) by the echoes" in capsys.readouterr().out
    report = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "kept", *common, "fallback=blurred"))
    assert all(frame["fallback"] == "blurred" for frame in report["frames"])
    stored, written = (
        cv2.imread(str(path)) for path in (capture / "images" / "0002.png", tmp_path / "kept" / "0002_deblurred.png")
    )
    assert np.array_equal(stored, written)
    # With the true rates the output echoes less on every frame: nothing is flagged.
    report = deblur_cli.run(
        _deblur_cfg(capture, calibration, tmp_path / "true", "method=hl", "time_offset=0.004", "consistency=false")
    )
    assert report["worse_than_input"] == [] and report["echoes_fewer"] == 3


def test_a_frame_s_colour_survives_a_strongly_regularised_chroma_filter():
    # A flat coloured frame: whatever the Wiener filter's nsr, the colour differences keep their
    # mean (they are filtered about the neutral 0.5), so no green cast appears.
    from imuedge.real.deblur import deblur_frame

    frame = torch.tensor([0.55, 0.35, 0.25])[None, :, None, None].expand(1, 3, 96, 128).contiguous()
    kernels = torch.zeros(2, 2, 1, 9, 9)
    kernels[..., 4, :] = 1 / 9  # a horizontal blur in every tile
    for nsr in (0.01, 0.5):
        restored = deblur_frame(frame, kernels, make_restorer("hl", {}), make_restorer("wiener", {"nsr": nsr}))
        torch.testing.assert_close(restored, frame, atol=2e-3, rtol=0)


def test_each_tile_s_restorer_gets_the_clipped_pixels_of_its_own_crop():
    # A restorer that marks what it is told is clipped (+0.1 there): after blending, the frame's
    # luminance is up by 0.1 exactly on the clipped block, nowhere else; one that does not take
    # the mask is called as before.
    from kornia.color import rgb_to_ycbcr

    from imuedge.real.deblur import deblur_frame

    frame = 0.3 + 0.4 * torch.rand(1, 3, 64, 96, generator=torch.Generator().manual_seed(0))
    clipped = torch.zeros(1, 1, 64, 96, dtype=torch.bool)
    clipped[..., 20:30, 50:70] = True
    kernels = torch.zeros(2, 3, 1, 5, 5)
    kernels[..., 2, 2] = 1.0

    def marking(crops, tile_kernels, clipped=None):
        return crops + 0.1 * clipped.to(crops.dtype)

    marking.takes_clipped = True
    keep = make_restorer("blurred")
    marked = deblur_frame(frame, kernels, marking, keep, clipped=clipped)
    lift = rgb_to_ycbcr(marked)[:, :1] - rgb_to_ycbcr(frame)[:, :1]
    torch.testing.assert_close(lift, 0.1 * clipped.float(), atol=1e-5, rtol=0)
    torch.testing.assert_close(deblur_frame(frame, kernels, keep, keep, clipped=clipped), frame, atol=1e-5, rtol=0)


def test_a_truncated_or_odd_sized_frame_is_refused_by_name_before_any_work(tmp_path):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    out, frame = tmp_path / "out", capture / "images" / "0002.png"
    whole = frame.read_bytes()
    frame.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(ValueError, match=r"^image file .*0002.png is truncated"):
        deblur_cli.run(_deblur_cfg(capture, calibration, out, "method=blurred"))
    # The run without it is the run of the others.
    report = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "others", "method=blurred", "frames=[0,2]"))
    assert [row["frame"] for row in report["frames"]] == [0, 2]
    image = cv2.imdecode(np.frombuffer(whole, np.uint8), cv2.IMREAD_COLOR)
    cv2.imwrite(str(frame), cv2.resize(image, (WIDTH // 2, HEIGHT // 2)))
    message = r"^frame .*0002.png is 80x60 px, 0001.png \(the first\) 160x120 px: frames of one resolution per run"
    with pytest.raises(ValueError, match=message):
        deblur_cli.run(_deblur_cfg(capture, calibration, out, "method=blurred"))
    assert not out.exists()


def _drop_samples(capture: Path, start: float, end: float) -> None:
    # The capture's log without its samples between start and end (seconds): a gap.
    events = (capture / "imu" / "imu.txt").read_text().splitlines()
    kept = [line for line in events if not start < int(line.split()[1]) * 1e-9 < end]
    (capture / "imu" / "imu.txt").write_text("\n".join(kept) + "\n")


def test_a_frame_whose_exposure_has_a_gap_in_the_log_is_skipped_with_the_reason(tmp_path, capsys):
    # 350 ms missing from 0.21 s: frames 1 and 2 (exposed from 0.25 s and 0.35 s) lie in the gap,
    # frame 0 (0.15-0.20 s) does not; the offset search runs on what is left.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    _drop_samples(capture, 0.21, 0.56)
    for offset in (f"time_offset={OFFSET}", "offset_search=[-0.01,0.02]"):
        report = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / offset[:6], "method=blurred", offset))
        assert [row["frame"] for row in report["frames"]] == [0]
        assert [row["frame"] for row in report["skipped_frames"]] == [1, 2]
        assert all("has a gap of 355 ms" in row["reason"] for row in report["skipped_frames"])
    assert "skipped frame 1 (0002.png): exposure [" in capsys.readouterr().out
    # 2 s missing, every frame in it: refused with the reason, nothing written.
    capture, calibration = _synthetic_capture(tmp_path / "gap")
    _drop_samples(capture, 0.1, 0.56)
    message = r"no frame of .* can be deblurred at time_offset=0.0040 s: 3 skipped, frame 0 \(0001.png\): .*has a gap"
    with pytest.raises(ValueError, match=message):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "out", "method=blurred", f"time_offset={OFFSET}"))
    assert not (tmp_path / "out").exists()


def test_a_run_never_mixes_its_outputs_with_an_earlier_run_s(tmp_path):
    # A second run into a folder that holds a run's outputs is refused before any work; with
    # overwrite=true the earlier run's files go (frames 0 and 1's too), other files stay.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    out = tmp_path / "out"
    common = ("method=blurred", f"time_offset={OFFSET}", "consistency=false")
    deblur_cli.run(_deblur_cfg(capture, calibration, out, *common))
    (out / "notes.txt").write_text("mine")
    before = {path.name: path.stat().st_mtime_ns for path in out.iterdir()}
    assert {"report.json", "0001_deblurred.png", "0003_panel.jpg"} <= set(before)
    message = r"out=.*out holds an earlier run's outputs \(report.json and 12 more\): .* overwrite=true"
    with pytest.raises(ValueError, match=message):
        deblur_cli.run(_deblur_cfg(capture, calibration, out, *common, "frames=[2]"))
    assert {path.name: path.stat().st_mtime_ns for path in out.iterdir()} == before
    report = deblur_cli.run(_deblur_cfg(capture, calibration, out, *common, "frames=[2]", "overwrite=true"))
    assert [row["frame"] for row in report["frames"]] == [2]
    names = sorted(path.name for path in out.iterdir())
    assert names == ["0003" + suffix for suffix in sorted(FRAME_OUTPUTS)] + ["notes.txt", "report.json"]


@pytest.mark.parametrize(
    ("where", "message"),
    [
        ("", "out= is empty"),
        ("capture/images", "is inside the input capture's frames folder"),
        ("capture", "is the input capture folder"),
        ("capture/device.yaml", "device.yaml is a file, not a folder"),
    ],
)
def test_an_output_folder_that_would_do_harm_is_refused_by_the_library_call_too(tmp_path, where, message):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    cfg = _deblur_cfg(capture, calibration, tmp_path / where if where else "", "method=blurred")
    before = sorted(path.relative_to(tmp_path) for path in tmp_path.rglob("*"))
    with pytest.raises(ValueError, match=message):
        deblur_capture(cfg)
    assert sorted(path.relative_to(tmp_path) for path in tmp_path.rglob("*")) == before


def test_a_folder_of_its_own_inside_a_capture_is_a_fine_output_folder(tmp_path):
    # Only the capture folder itself and its frames folders would feed outputs back in as frames.
    from imuedge.real.output_folder import check_output_folder

    capture, _ = _synthetic_capture(tmp_path / "capture")
    check_output_folder(capture / "out" / "hl", capture)
    with pytest.raises(ValueError, match="frames folder"):
        check_output_folder(capture / "images" / "hl", capture)


def test_ctrl_c_while_a_frame_is_written_leaves_the_frames_before_it_whole_and_none_of_it(tmp_path, monkeypatch):
    # Interrupted between the second frame's files: the first frame has its four, the second none.
    from imuedge.real import outputs

    capture, calibration = _synthetic_capture(tmp_path / "capture")
    out, encode_file, calls = tmp_path / "out", outputs._encode, []

    def interrupted(file, image, path):
        calls.append(path.name)
        if len(calls) == 6:  # the second frame's second file
            raise KeyboardInterrupt
        encode_file(file, image, path)

    monkeypatch.setattr(outputs, "_encode", interrupted)
    with pytest.raises(KeyboardInterrupt):
        deblur_cli.run(_deblur_cfg(capture, calibration, out, "method=blurred", f"time_offset={OFFSET}"))
    assert calls[4:6] == ["0002_deblurred.png", "0002_edges.png"]
    assert sorted(path.name for path in out.iterdir()) == sorted("0001" + suffix for suffix in FRAME_OUTPUTS)


def test_a_calibration_whose_blur_does_not_fit_the_frames_is_warned_about(tmp_path, capsys):
    # The x and y axes swapped: every other check passes, but the kernels the log predicts fit the
    # frames' blur no better than no blur does (the offset search's best scores -0.22 against 0.62).
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    swapped = tmp_path / "swapped.yaml"
    swapped.write_text(calibration.read_text().replace("axes: XYZ", "axes: YXZ"))
    common = ("method=blurred", "consistency=false")
    right = deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "right", *common, "offset_search=[-0.01,0.02]"))
    assert right["blur_fit"]["fits"] and right["blur_fit"]["score"] > 0.5 and right["blur_fit"]["warning"] is None
    assert "warning" not in capsys.readouterr().out
    for name, offset in (("search", "offset_search=[-0.01,0.02]"), ("given", f"time_offset={OFFSET}")):
        report = deblur_cli.run(_deblur_cfg(capture, swapped, tmp_path / name, *common, offset))
        fit = report["blur_fit"]
        assert fit["fits"] is False and fit["score"] < 0 and fit["no_blur_score"] == 0
        measured = "the offset search's best score" if name == "search" else "the frames' mean residual blur"
        assert fit["measured_by"] == measured
        assert json.loads((tmp_path / name / "report.json").read_text())["blur_fit"] == fit
        printed = capsys.readouterr().out
        assert "warning: the blur the IMU log predicts fits the frames no better than no blur" in printed
        assert "check the calibration's axes, fx/fy and image_size" in printed
    # Rates a twentieth as fast: kernels of about a pixel, which no score tells from no blur: not
    # checked, and said why (the GoPro clip's sub-pixel blur was warned about as not fitting).
    short = ("offset_search=[-0.01,0.02]", "gyro_scale=0.05", "passthrough_px=0")
    report = deblur_cli.run(_deblur_cfg(capture, swapped, tmp_path / "short", *common, *short))
    assert report["blur_fit"]["fits"] is None and report["blur_fit"]["warning"] is None
    assert report["blur_fit"]["reason"].startswith("the blur the log predicts (at most ")
    assert "warning" not in capsys.readouterr().out


def test_a_kernel_larger_than_the_frames_is_refused_before_the_searches(tmp_path):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    message = (
        r"kernel_size of 201 px at the working scale, larger than the 160x120 px frames: .* check fx/fy and image_size"
    )
    with pytest.raises(ValueError, match=message):
        deblur_cli.run(_deblur_cfg(capture, calibration, tmp_path / "out", "method=blurred", "kernel_size=201"))
    assert not (tmp_path / "out").exists()


def _photo_log(capture: Path, path: Path, header: str = "t,gx,gy,gz", time_factor: float = 1.0, rate_factor=1.0):
    # The synthetic capture's log as a CSV, its clock 10 s later (a log's clock seldom starts at 0),
    # its times x time_factor and rates x rate_factor.
    rows = [line.split() for line in (capture / "imu" / "imu.txt").read_text().splitlines()]
    lines = [
        f"{(int(t) * 1e-9 + 10) * time_factor:.9f}," + ",".join(f"{float(v) * rate_factor:.6f}" for v in values)
        for _, t, *values in rows
    ]
    path.write_text(header + "\n" + "\n".join(lines) + "\n")
    return path


def _photo_overrides(capture: Path, log: Path, *more: str) -> tuple[str, ...]:
    start = int((capture / "images" / "images.txt").read_text().split()[0]) * 1e-9 + 10
    return (f"imu_log={log}", f"frame_start_s={start}", f"exposure_s={EXPOSURE}", "method=blurred", *more)


def test_a_log_in_deg_s_is_refused_before_any_work_naming_the_unit(tmp_path):
    # The rates in deg/s read as rad/s: the header's unit honoured, without one the setting named;
    # gyro_scale=auto says the same, not a tiles error; x 57.3 through the calibration's gyro_scale
    # (rates the reader cannot tell) is seen by the blur it predicts.
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    photo, out = capture / "images" / "0001.png", tmp_path / "out"
    plain = _photo_log(capture, tmp_path / "plain.csv", rate_factor=180 / np.pi)
    for extra in ((), ("gyro_scale=auto",)):
        with pytest.raises(ValueError, match="look like deg/s; set imu_units.gyro=deg/s"):
            deblur_cli.run(_deblur_cfg(photo, calibration, out, *_photo_overrides(capture, plain, *extra)))
    said = _photo_log(capture, tmp_path / "said.csv", "t,gx[deg/s],gy[deg/s],gz[deg/s]", rate_factor=180 / np.pi)
    right = deblur_cli.run(
        _deblur_cfg(photo, calibration, tmp_path / "said", *_photo_overrides(capture, said, f"time_offset={OFFSET}"))
    )
    assert 3 < right["frames"][0]["predicted_blur_px"] < 20  # the capture's own blur, about 5 px
    with pytest.raises(ValueError, match=r"predicts a blur of \d+ px .* 160x120 px.*look like deg/s read as rad/s"):
        deblur_cli.run(_deblur_cfg(capture, calibration, out, "method=blurred", "gyro_scale=57.3"))
    assert not out.exists()


def test_frame_times_in_another_unit_than_the_log_s_are_refused_naming_the_units(tmp_path):
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    photo, out = capture / "images" / "0001.png", tmp_path / "out"
    in_ms = _photo_log(capture, tmp_path / "ms.csv", time_factor=1000.0)
    message = (
        r"no frame lies inside the IMU log .*ms.csv .*x 1000 puts the frame times inside it: they look like "
        r"us read as ns, or the log.s like ms read as s \(check imu_units.time"
    )
    with pytest.raises(ValueError, match=message):
        deblur_cli.run(_deblur_cfg(photo, calibration, out, *_photo_overrides(capture, in_ms)))
    # Told so (the header's t[ms], or imu_units.time=ms), the same log covers the photo.
    told = _photo_log(capture, tmp_path / "told.csv", "t[ms],gx,gy,gz", time_factor=1000.0)
    report = deblur_cli.run(
        _deblur_cfg(photo, calibration, tmp_path / "told", *_photo_overrides(capture, told, f"time_offset={OFFSET}"))
    )
    assert [frame["frame"] for frame in report["frames"]] == [0]
    assert not out.exists()


@pytest.mark.skipif(not REAL.is_dir(), reason="the shared real captures (../shared/real) are not on this machine")
@pytest.mark.parametrize("axes", ["Yxz", "yXz", "yxZ"])
def test_a_reversed_axis_of_the_shield_capture_is_refused(tmp_path, axes):
    # The SHIELD calibration's axes "yxz" with one sign reversed: the run stops before any search,
    # naming the axis and the calibration's own mapping as the fix.
    from imuedge.real.capture import DeblurRequest, estimate_motion, load_frames

    calibration = tmp_path / "shield.yaml"
    calibration.write_text(SHIELD_CALIBRATION.read_text().replace("axes: yxz", f"axes: {axes}"))
    assert f"axes: {axes}" in calibration.read_text()
    request = DeblurRequest.from_config(
        {"input": str(REAL / "deepgyro-shield"), "calibration": str(calibration), "out": str(tmp_path / "out")}
    )
    loaded = load_frames(request)
    axis = "xyz"[next(i for i, c in enumerate(axes) if c.isupper())]  # the camera axis reversed
    with pytest.raises(ValueError, match=f"camera's {axis} axis reversed .*try axes: yxz in the calibration"):
        estimate_motion(loaded, request)


def test_gyro_scale_auto_falls_back_on_the_frames_motion_where_the_blur_is_flat():
    # The blur's curve first; where it is flat the registration of consecutive frames, if its pairs
    # agree, the frames register and the blur does not rule it out; else the calibration's.
    from imuedge.real.capture import _scale_choice
    from imuedge.real.consistency import ScaleEstimate, registration_unpinned, registration_warning
    from imuedge.real.time_offset import KernelScaleEstimate

    curve = ((0.6, 1.0, 1.6), (0.1, 0.1, 0.1))
    flat = KernelScaleEstimate(1.25, (0.925, 1.625), False, "flat", *curve)  # the real MARS burst's
    pinned = KernelScaleEstimate(1.16, (1.125, 1.175), True, "", *curve)
    pairs = ((2, 3), (3, 4), (4, 5))
    moving = ScaleEstimate(1.196, 0.034, pairs, (1.15, 1.2, 1.24), (1.1, 1.2, 1.3), (0.988, 0.9884, 0.988))
    assert _scale_choice(pinned, 1.0, moving) == (1.16, "estimated")
    assert _scale_choice(flat, 1.0, moving) == (
        1.196,
        "registration (the blur's estimate is not observable; the frames' motion is)",
    )
    assert _scale_choice(flat, 1.0, None)[0] == 1.0
    for bad, reason in (
        (ScaleEstimate(1.196, 0.08, pairs, (), (1.2,), (0.99,)), "the pairs disagree"),
        (ScaleEstimate(1.196, 0.01, pairs, (), (1.2,), (0.2,)), "the frames do not register"),
        (ScaleEstimate(1.196, 0.01, pairs[:1], (), (1.2,), (0.99,)), "one pair"),
        (ScaleEstimate(2.07, 0.01, pairs, (), (2.0,), (0.99,)), "at an end of the search"),
        (ScaleEstimate(1.7, 0.01, pairs, (), (1.7,), (0.99,)), ""),  # pinned, but the blur rules 1.7 out
    ):
        assert reason in registration_unpinned(bad) and _scale_choice(flat, 1.0, bad)[0] == 1.0
    # A registration inside the blur's interval but far from the calibration (stabilised footage) is not used.
    far = KernelScaleEstimate(1.0, (0.6, 1.6), False, "flat", *curve)
    assert _scale_choice(far, 1.0, ScaleEstimate(0.7, 0.01, pairs, (), (0.7,), (0.99,)))[0] == 1.0
    assert _scale_choice(far, 1.0, ScaleEstimate(1.3, 0.01, pairs, (), (1.3,), (0.99,)))[0] == 1.3
    # fx / 2 on SHIELD: the frames move 1.79 x the prediction; 1.09 x (its real calibration) is no news.
    fx_half = ScaleEstimate(2.073, 0.039, pairs, (), (2.0,), (0.99,))
    assert "move 1.79x or more what the gyro predicts" in registration_warning(fx_half, 1.16)
    assert registration_warning(ScaleEstimate(1.269, 0.027, pairs, (), (1.2,), (0.95,)), 1.16) == ""


@pytest.mark.skipif(not REAL.is_dir(), reason="the shared real captures (../shared/real) are not on this machine")
def test_axes_the_mars_frames_register_alike_under_are_told_apart_by_the_blur(tmp_path):
    # MARS barely rolls: with its y and z axes swapped and turned ("yzx") the frames still register
    # nearly as well (NCC 0.968 against 0.991), and the tiles' blur decides (consistency 0.058
    # against 0.157); its own axes pass.
    from imuedge.real.capture import DeblurRequest, estimate_motion, load_frames

    source = Path(__file__).resolve().parents[1] / "experiments" / "real" / "mars_logger.yaml"
    for axes, refused in (("yzx", True), ("Xyz", False)):
        calibration = tmp_path / f"mars_{axes}.yaml"
        calibration.write_text(source.read_text().replace("axes: Xyz", f"axes: {axes}"))
        request = DeblurRequest.from_config(
            {
                "input": str(REAL / "mars-logger"),
                "calibration": str(calibration),
                "out": str(tmp_path / "out"),
                "time_offset": 0.0,
                "gyro_scale": 1.196,
                "refine": "none",
            }
        )
        loaded = load_frames(request)
        if refused:
            with pytest.raises(
                ValueError, match=r"the frames' blur fits the axes mapped as 'Xyz' better .*try axes: Xyz"
            ):
                estimate_motion(loaded, request)
        else:
            assert estimate_motion(loaded, request).gyro_scale == 1.196


def test_kernel_fit_moves_kernels_a_wrong_gyro_gain_drew_towards_the_frames_blur(tmp_path):
    # The gyro's rates taken × 1.3 (kernels 30 % too long): refitted to the frames (kernel_fit=image,
    # the default), the outputs come closer to the sharp frames and the report says the kernels
    # moved; with the true gain they move less (median NCC to the gyro's: 0.94 against 0.98; tiles
    # that took the fitted kernel, by the echoes: 7 of 12 against 4).
    capture, calibration = _synthetic_capture(tmp_path / "capture")
    psnr, moved = {}, {}
    for name, extra in (
        ("wrong", ("gyro_scale=1.3", "kernel_fit=none")),
        ("fit", ("gyro_scale=1.3",)),  # the default
        ("exact", ()),
    ):
        out = tmp_path / name
        report = deblur_cli.run(
            _deblur_cfg(capture, calibration, out, "method=hl", f"time_offset={OFFSET}", "consistency=false", *extra)
        )
        psnr[name] = np.mean([_psnr_to_sharp(capture, out, stem) for stem in ("0001", "0002", "0003")])
        moved[name] = [frame.get("kernel_fit") for frame in report["frames"]]
    assert moved["wrong"] == [None, None, None]
    assert psnr["fit"] > psnr["wrong"] + 0.5, psnr  # measured 29.92 -> 30.89 dB (true gain: 34.60)
    assert np.mean([m["ncc_median"] for m in moved["fit"]]) < np.mean([m["ncc_median"] for m in moved["exact"]]), moved
