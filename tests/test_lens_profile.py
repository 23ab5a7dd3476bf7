"""Gyroflow lens profiles as a calibration source, and OpenCV's fisheye model for undistortion."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import lens_spots, spot_centroids

from imuedge.real.calibration import Calibration
from imuedge.real.lens_profile import read_lens_profile


def _profile(**changes) -> dict:
    # The shape of a profile in gyroflow/lens_profiles (numbers made up).
    profile = {
        "name": "Potato_Cam_Wide_1080p_16by9_1920x1080-29.97fps",
        "calib_dimension": {"w": 1920, "h": 1080},
        "orig_dimension": {"w": 1920, "h": 1080},
        "frame_readout_time": 0.0,
        "input_horizontal_stretch": 1.0,
        "use_opencv_fisheye": True,
        "fisheye_params": {
            "RMS_error": 0.5,
            "camera_matrix": [[850.0, 0.0, 950.0], [0.0, 846.0, 530.0], [0.0, 0.0, 1.0]],
            "distortion_coeffs": [0.06, 0.04, -0.04, 0.015],
        },
    }
    for key, value in changes.items():
        if value is None:
            profile.pop(key, None)
        else:
            profile[key] = value
    return profile


def _write(path, profile) -> str:
    path.write_text(json.dumps(profile))
    return str(path)


def test_a_profile_gives_intrinsics_scaled_to_the_clip(tmp_path):
    # Not asymmetrical (Gyroflow's default): the principal point is the image centre.
    calibration = Calibration.from_yaml(_write(tmp_path / "wide.json", _profile()))
    assert calibration.image_size == (1080, 1920)
    assert calibration.distortion_model == "fisheye"
    assert calibration.distortion == (0.06, 0.04, -0.04, 0.015)
    assert calibration.readout_s is None  # 0 ms: not measured
    k = calibration.intrinsics((540, 960)).numpy()
    assert k[0, 0] == pytest.approx(425.0) and k[1, 1] == pytest.approx(423.0)
    assert (k[0, 2], k[1, 2]) == pytest.approx(((960 - 1) / 2, (540 - 1) / 2))
    # Asymmetrical: its own principal point, scaled with pixel centres on integers; a crop divides f.
    own = _profile(asymmetrical=True, crop=1.25, frame_readout_time=12.5)
    calibration = Calibration.from_yaml(_write(tmp_path / "own.json", own))
    k = calibration.intrinsics((540, 960)).numpy()
    assert k[0, 0] == pytest.approx(850.0 / 1.25 / 2) and k[1, 1] == pytest.approx(846.0 / 1.25 / 2)
    assert (k[0, 2], k[1, 2]) == pytest.approx(((950 + 0.5) / 2 - 0.5, (530 + 0.5) / 2 - 0.5))
    assert calibration.readout_s == pytest.approx(0.0125)
    # 848 x 480 (a 16:9 mode stored at a multiple of 16): each axis scaled by its own factor.
    k = Calibration.from_yaml(tmp_path / "wide.json").intrinsics((480, 848)).numpy()
    assert k[0, 0] == pytest.approx(850.0 * 848 / 1920) and k[1, 1] == pytest.approx(846.0 * 480 / 1080)


def test_a_calibration_file_names_a_profile_and_its_own_keys_win(tmp_path):
    (tmp_path / "lenses").mkdir()
    _write(tmp_path / "lenses" / "wide.json", _profile())
    device = tmp_path / "device.yaml"
    device.write_text("lens_profile: lenses/wide.json\naxes: yxz\nreadout_s: 0.008\nfx: 900.0\n")
    calibration = Calibration.from_yaml(device)
    assert (calibration.fx, calibration.fy) == (900.0, 846.0)  # fx from the file, fy from the profile
    assert (calibration.axes, calibration.readout_s, calibration.distortion_model) == ("yxz", 0.008, "fisheye")
    device.write_text("lens_profile: lenses/missing.json\n")
    with pytest.raises(FileNotFoundError, match="lens profile .*missing.json does not exist"):
        Calibration.from_yaml(device)


def _fisheye(x, y, k1, k2, k3, k4):
    # OpenCV's fisheye model: theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8).
    r = np.hypot(x, y)
    theta = np.arctan(r)
    theta_d = theta * (1 + k1 * theta**2 + k2 * theta**4 + k3 * theta**6 + k4 * theta**8)
    scale = np.where(r > 0, theta_d / np.where(r > 0, r, 1), 1.0)
    return x * scale, y * scale


def test_fisheye_undistortion_puts_each_point_where_the_pinhole_projects_it():
    # Calibrated at 240 x 320, frames at half size: dots drawn where the fisheye model puts nine
    # scene points must come out of undistort() at their pinhole projections within 0.25 px.
    coefficients = (-0.05, 0.02, -0.01, 0.002)
    calibration = Calibration.from_mapping(
        {
            "image_size": [240, 320],
            "fx": 150.0,
            "fy": 152.0,
            "cx": 161.0,
            "cy": 118.0,
            "distortion": list(coefficients),
            "distortion_model": "fisheye",
        }
    )
    size = (120, 160)
    k = calibration.intrinsics(size).numpy()
    xs, ys = np.meshgrid(np.linspace(-0.7, 0.7, 3), np.linspace(-0.55, 0.55, 3))
    xs, ys = xs.ravel(), ys.ravel()
    xd, yd = _fisheye(xs, ys, *coefficients)
    image = lens_spots(k, size, xd, yd)
    flat = calibration.undistort(image)[0, 0].double().numpy()
    expected = np.stack((k[0, 0] * xs + k[0, 2], k[1, 1] * ys + k[1, 2]), 1)
    moved = np.hypot(k[0, 0] * (xd - xs), k[1, 1] * (yd - ys))
    assert moved.max() > 5.0  # the lens matters at this strength
    assert np.hypot(*(spot_centroids(flat, expected) - expected).T).max() < 0.25
    # The same coefficients read as Brown-Conrady move the dots elsewhere: the model is used.
    brown = Calibration.from_mapping({**calibration.__dict__, "distortion_model": "brown_conrady", "deblur": {}})
    other = brown.undistort(image)[0, 0].double().numpy()
    assert np.abs(other - flat).max() > 0.1


@pytest.mark.parametrize(
    ("changes", "key", "problem"),
    [
        ({"calib_dimension": None}, "calib_dimension.w", "is missing"),
        ({"calib_dimension": {"w": 1920}}, "calib_dimension.h", "is missing"),
        ({"fisheye_params": {"distortion_coeffs": [0, 0, 0, 0]}}, "fisheye_params.camera_matrix", "is missing"),
        (
            {
                "fisheye_params": {
                    "camera_matrix": [[float("nan"), 0, 960], [0, 850, 540], [0, 0, 1]],
                    "distortion_coeffs": [0, 0, 0, 0],
                }
            },
            "fisheye_params.camera_matrix",
            "must be a finite number, got nan",
        ),
        (
            {
                "fisheye_params": {
                    "camera_matrix": [[850, 0, 960], [0, 850, 540], [0, 0, 1]],
                    "distortion_coeffs": [0, 0, float("inf"), 0],
                }
            },
            "fisheye_params.distortion_coeffs",
            "must be a finite number, got inf",
        ),
        (
            {
                "fisheye_params": {
                    "camera_matrix": [[850, 0, 960], [0, 850, 540], [0, 0, 1]],
                    "distortion_coeffs": [0, 0, 0],
                }
            },
            "fisheye_params.distortion_coeffs",
            "must hold 4 coefficients for fisheye, got 3",
        ),
        ({"distortion_model": "poly3"}, "distortion_model", "'poly3' is not supported"),
        (
            {"digital_lens": "gopro_superview"},
            "digital_lens",
            "'gopro_superview' (a warp after the lens) is not supported",
        ),
        (
            {"input_horizontal_stretch": 1.33},
            "input_horizontal_stretch",
            "is 1.33: anamorphic footage is not supported",
        ),
    ],
)
def test_a_bad_profile_is_refused_in_one_line_naming_the_file_and_key(tmp_path, changes, key, problem):
    path = _write(tmp_path / "bad.json", _profile(**changes))
    with pytest.raises(ValueError) as error:
        read_lens_profile(path)
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith(f"lens profile {path}: {key} {problem}")
    with pytest.raises(ValueError, match="^lens profile"):
        Calibration.from_yaml(path)


def test_a_profile_that_is_not_json_and_a_bad_model_in_yaml_are_refused(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match=r"^lens profile .*broken.json is not valid JSON"):
        read_lens_profile(path)
    values = {"image_size": [10, 10], "fx": 5, "fy": 5, "cx": 4.5, "cy": 4.5}
    with pytest.raises(ValueError, match="distortion_model must be one of"):
        Calibration.from_mapping({**values, "distortion_model": "kannala"})
    with pytest.raises(ValueError, match=r"distortion must hold 4 finite OpenCV fisheye coefficients"):
        Calibration.from_mapping({**values, "distortion_model": "fisheye", "distortion": [0.1, 0, 0, 0, 0]})


def test_shipped_gopro_max_calibration_loads_at_the_clips_size():
    calibration = Calibration.from_yaml(Path(__file__).resolve().parents[1] / "experiments/real/gopro_max_hero.yaml")
    assert calibration.distortion_model == "fisheye" and len(calibration.distortion) == 4
    k = calibration.intrinsics((480, 848)).numpy()
    assert (k[0, 0], k[1, 1]) == pytest.approx((368.67, 370.77), abs=0.01)
    assert (k[0, 2], k[1, 2]) == pytest.approx((423.5, 239.5))
    assert calibration.axes is None and calibration.readout_s is None  # both from the clip's telemetry
