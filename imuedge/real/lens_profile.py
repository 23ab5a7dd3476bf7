"""A Gyroflow lens profile (JSON) read as calibration values: intrinsics, distortion, calibrated size.

Gyroflow's profiles (the ``gyroflow/lens_profiles`` repository, one JSON file per camera, lens and
mode) hold what :class:`imuedge.real.Calibration` needs of a lens. The keys read here, and what
Gyroflow (``src/core/lens_profile.rs``) makes of them:

* ``calib_dimension`` ``{"w", "h"}``: the size of the images the calibration was measured on;
  the intrinsics are scaled from it to a clip's size (:meth:`Calibration.intrinsics`).
* ``fisheye_params.camera_matrix`` (3 × 3) and ``fisheye_params.distortion_coeffs``: the lens,
  in the model named by ``distortion_model`` (absent or ``null``: ``opencv_fisheye``, OpenCV's
  fisheye model with four coefficients ``k1..k4``; ``opencv_standard``: OpenCV's Brown–Conrady
  model). Other models (polynomials, vendor warps) and a ``digital_lens`` (a warp the camera
  applies after the lens, e.g. GoPro's SuperView) are refused: they are not modelled here.
* ``asymmetrical`` (default ``false``): when false Gyroflow puts the principal point at the
  image centre, whatever the matrix says; here at ``((W − 1) / 2, (H − 1) / 2)``, pixel centres
  on integers as everywhere in this package.
* ``crop`` (a number, or absent): the focal lengths are divided by it.
* ``input_horizontal_stretch``/``input_vertical_stretch`` other than 1 (anamorphic footage) are
  refused; ``frame_readout_time`` (milliseconds) gives the readout where it is above 0.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path

#: Gyroflow's distortion-model names → :attr:`Calibration.distortion_model`.
DISTORTION_MODELS = {"opencv_fisheye": "fisheye", "opencv_standard": "brown_conrady"}
#: Coefficients per model.
COEFFICIENT_COUNTS = {"fisheye": (4,), "brown_conrady": (4, 5, 8)}


@dataclasses.dataclass(frozen=True)
class LensProfile:
    """A lens profile's facts (:func:`read_lens_profile`); intrinsics at :attr:`image_size`."""

    image_size: tuple[int, int]  # (H, W)
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...]
    distortion_model: str
    readout_s: float | None
    name: str
    source: str

    def calibration_values(self) -> dict:
        """The keys of a calibration file (:meth:`Calibration.from_mapping`) this profile gives."""
        values = {
            "image_size": list(self.image_size),
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "distortion": list(self.distortion),
            "distortion_model": self.distortion_model,
        }
        if self.readout_s is not None:
            values["readout_s"] = self.readout_s
        return values


class _Profile:
    # The JSON of one file, each look-up failing in one line that names the file and the key.
    def __init__(self, path: Path, values: dict):
        self.path, self.values = path, values

    def get(self, key: str, default=None):
        value = self.values
        for part in key.split("."):
            if not isinstance(value, dict) or part not in value:
                return default
            value = value[part]
        return value

    def fail(self, key: str, problem: str) -> ValueError:
        return ValueError(f"lens profile {self.path}: {key} {problem}")

    def required(self, key: str):
        value = self.get(key)
        if value is None:
            raise self.fail(key, "is missing")
        return value

    def number(self, key: str, value=None) -> float:
        value = self.required(key) if value is None else value
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(key, f"must be a finite number, got {value!r}")
        return float(value)

    def numbers(self, key: str) -> list[float]:
        value = self.required(key)
        if not isinstance(value, list):
            raise self.fail(key, f"must be a list of numbers, got {value!r}")
        return [self.number(key, item) for item in value]


def _size(profile: _Profile) -> tuple[int, int]:
    width, height = (profile.number(f"calib_dimension.{side}") for side in ("w", "h"))
    if not (width >= 1 and height >= 1 and width.is_integer() and height.is_integer()):
        raise profile.fail("calib_dimension", f"must be whole pixels >= 1, got {width} x {height}")
    return int(height), int(width)


def _model(profile: _Profile) -> str:
    name = profile.get("distortion_model") or "opencv_fisheye"
    if name not in DISTORTION_MODELS:
        raise profile.fail("distortion_model", f"{name!r} is not supported; supported: {sorted(DISTORTION_MODELS)}")
    if profile.get("digital_lens"):
        raise profile.fail("digital_lens", f"{profile.get('digital_lens')!r} (a warp after the lens) is not supported")
    for key in ("input_horizontal_stretch", "input_vertical_stretch"):
        stretch = profile.get(key)
        if stretch is not None and profile.number(key) not in (0.0, 1.0):  # Gyroflow reads 0 as 1
            raise profile.fail(key, f"is {stretch}: anamorphic footage is not supported")
    return DISTORTION_MODELS[name]


def read_lens_profile(path: str | os.PathLike) -> LensProfile:
    """A Gyroflow lens-profile JSON file (module docstring).

    Raises:
        FileNotFoundError: no such file.
        ValueError: not JSON, or a key missing, not finite or not supported (one line naming the
            file and the key).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"lens profile {path} does not exist")
    try:
        values = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"lens profile {path} is not valid JSON: {error}") from None
    if not isinstance(values, dict):
        raise ValueError(f"lens profile {path} must hold a JSON object, got {type(values).__name__}")
    profile = _Profile(path, values)
    height, width = _size(profile)
    model = _model(profile)
    rows = profile.required("fisheye_params.camera_matrix")
    if not isinstance(rows, list) or len(rows) != 3:
        raise profile.fail("fisheye_params.camera_matrix", f"must be a 3 x 3 matrix, got {rows!r}")
    matrix = [[profile.number("fisheye_params.camera_matrix", v) for v in _row(profile, row)] for row in rows]
    fx, fy = matrix[0][0], matrix[1][1]
    if not (fx > 0 and fy > 0):
        raise profile.fail("fisheye_params.camera_matrix", f"focal lengths must be > 0, got {fx}, {fy}")
    crop = profile.get("crop")
    if crop is not None:
        crop = profile.number("crop")
        if not crop > 0:
            raise profile.fail("crop", f"must be > 0, got {crop}")
        fx, fy = fx / crop, fy / crop
    cx, cy = matrix[0][2], matrix[1][2]
    if not profile.get("asymmetrical", False):
        cx, cy = (width - 1) / 2, (height - 1) / 2
    coefficients = profile.numbers("fisheye_params.distortion_coeffs")
    if len(coefficients) not in COEFFICIENT_COUNTS[model]:
        counts = " or ".join(str(n) for n in COEFFICIENT_COUNTS[model])
        raise profile.fail(
            "fisheye_params.distortion_coeffs", f"must hold {counts} coefficients for {model}, got {len(coefficients)}"
        )
    readout_ms = profile.get("frame_readout_time")
    readout = profile.number("frame_readout_time") * 1e-3 if readout_ms is not None else None
    if readout is not None and readout < 0:
        raise profile.fail("frame_readout_time", f"must be >= 0 ms, got {readout_ms}")
    return LensProfile(
        image_size=(height, width),
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        distortion=tuple(coefficients),
        distortion_model=model,
        readout_s=readout or None,  # Gyroflow writes 0 where it was not measured
        name=str(profile.get("name") or path.stem),
        source=str(path),
    )


def _row(profile: _Profile, row) -> list:
    if not isinstance(row, list) or len(row) != 3:
        raise profile.fail("fisheye_params.camera_matrix", f"must be a 3 x 3 matrix, got a row {row!r}")
    return row
