"""A device's calibration (intrinsics, crop, axes, readout, lens), and frames read as it sees them."""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np
import torch
from kornia.color import rgb_to_grayscale

from imuedge.imu.io import READOUT_DIRECTIONS, axis_matrix
from imuedge.io import decode_image, read_yaml_mapping
from imuedge.real.lens_profile import COEFFICIENT_COUNTS, read_lens_profile
from imuedge.real.settings import DEBLUR_SETTINGS

#: Longest rolling-shutter readout a camera makes, seconds (phones and action cameras: 5 to 40 ms).
MAX_READOUT_S = 0.5


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Camera facts of one device.

    Attributes:
        image_size: ``(H, W)`` of the image the intrinsics were measured on.
        fx, fy, cx, cy: pinhole intrinsics there (pixels; pixel centres on integers).
        axes: IMU → camera mapping, an orientation string or a 3 × 3 matrix
            (:func:`imuedge.imu.io.axis_matrix`); ``None``: the log's own (a ``.gcsv`` header's
            ``orientation``), else the identity.
        readout_s: rolling-shutter readout, first to last row (``None``: take it from the capture).
        crop: ``(top, left, height, width)`` of that image that the frames show (``None``: all of
            it), e.g. the 16:9 window of a 4:3 sensor that a phone's video keeps.
        gyro_scale: factor on the angular rates (a gain or focal-length error measured with
            :func:`estimate_gyro_scale`; 1 for a correct calibration).
        readout_direction: how the rolling-shutter readout runs in the stored frames, one of
            :data:`imuedge.imu.io.READOUT_DIRECTIONS` (``left_to_right``/``right_to_left`` for a
            phone's portrait video, whose lines are the sensor's rows turned by 90°).
        distortion: OpenCV lens-distortion coefficients of the calibrated image, in
            :attr:`distortion_model` (``None``: a pinhole lens). Frames are undistorted
            (:meth:`undistort`) before their blur is modelled, since a rotation moves pixels by a
            homography only in the undistorted image.
        distortion_model: ``"brown_conrady"`` (OpenCV's standard model, ``[k1, k2, p1, p2, k3]``,
            4, 5 or 8 coefficients) or ``"fisheye"`` (OpenCV's fisheye model, ``[k1, k2, k3, k4]``,
            as Gyroflow's lens profiles give it; :mod:`imuedge.real.lens_profile`).
        deblur: ``imuedge-deblur`` settings for this device's captures (keys of
            :data:`DEBLUR_SETTINGS`), used where the command line leaves them out.

    A calibration file may name a Gyroflow lens profile, ``lens_profile: <file.json>`` (relative to
    the file), whose values fill the keys the file does not give; or be the profile itself
    (:meth:`from_yaml` of a ``.json``).
    """

    image_size: tuple[int, int]
    fx: float
    fy: float
    cx: float
    cy: float
    axes: str | tuple | None = None
    readout_s: float | None = None
    crop: tuple[int, int, int, int] | None = None
    gyro_scale: float = 1.0
    readout_direction: str = "top_to_bottom"
    distortion: tuple[float, ...] | None = None
    deblur: Mapping = dataclasses.field(default_factory=dict)
    distortion_model: str = "brown_conrady"

    @classmethod
    def from_mapping(cls, values: Mapping, source: str = "calibration", folder: str | os.PathLike = ".") -> Calibration:
        """``folder``: where a ``lens_profile`` path is relative to (the calibration file's folder)."""
        if "lens_profile" in values:
            values = _with_lens_profile(values, Path(folder), source)
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - fields)
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(fields)}")
        missing = [name for name in ("image_size", "fx", "fy", "cx", "cy") if name not in values]
        if missing:
            raise ValueError(f"{source}: missing key(s) {missing}")
        values = dict(values)
        try:
            size = tuple(int(v) for v in values["image_size"])
            crop = None if values.get("crop") is None else tuple(int(v) for v in values["crop"])
            numbers = {name: float(values[name]) for name in ("fx", "fy", "cx", "cy")}
            readout = None if values.get("readout_s") is None else float(values["readout_s"])
            gyro_scale = float(values.get("gyro_scale", 1.0))
        except (TypeError, ValueError, OverflowError):  # int(.inf) overflows, int(.nan) is a ValueError
            raise ValueError(
                f"{source}: image_size, crop and fx/fy/cx/cy/readout_s/gyro_scale must be finite numbers"
            ) from None
        if len(size) != 2 or min(size) < 1 or (crop is not None and len(crop) != 4):
            raise ValueError(f"{source}: image_size must be [H, W] and crop [top, left, height, width]")
        _check_finite(source, {**numbers, "readout_s": readout, "gyro_scale": gyro_scale})
        _check_inside(source, size, crop, numbers)
        if not (numbers["fx"] > 0 and numbers["fy"] > 0):
            raise ValueError(f"{source}: fx and fy must be > 0, got {numbers['fx']}, {numbers['fy']}")
        axes = values.get("axes")
        if axes is not None:
            axes = axes if isinstance(axes, str) else tuple(tuple(float(v) for v in row) for row in axes)
            axis_matrix(axes if isinstance(axes, str) else np.array(axes))  # validates
        if readout is not None and not 0 <= readout <= MAX_READOUT_S:
            hint = f" ({readout:g} looks like ms: {readout / 1000:g} s)" if readout > MAX_READOUT_S else ""
            raise ValueError(f"{source}: readout_s must be in [0, {MAX_READOUT_S:g}] s, got {readout}{hint}")
        if not gyro_scale > 0:
            raise ValueError(f"{source}: gyro_scale must be > 0, got {gyro_scale}")
        direction = values.get("readout_direction", "top_to_bottom")
        if direction not in READOUT_DIRECTIONS:
            choices = ", ".join(READOUT_DIRECTIONS)
            raise ValueError(f"{source}: readout_direction must be one of {choices}, got {direction!r}")
        model = values.get("distortion_model", "brown_conrady")
        distortion = _distortion(values.get("distortion"), model, source)
        deblur = dict(values.get("deblur") or {})
        unknown = sorted(set(deblur) - set(DEBLUR_SETTINGS))
        if unknown:
            raise ValueError(f"{source}: unknown deblur setting(s) {unknown}; allowed: {sorted(DEBLUR_SETTINGS)}")
        _check_camera(source, size, numbers, model)
        return cls(
            size,
            axes=axes,
            readout_s=readout,
            crop=crop,
            gyro_scale=gyro_scale,
            readout_direction=direction,
            distortion=distortion,
            deblur=deblur,
            distortion_model=model,
            **numbers,
        )  # type: ignore[arg-type]

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> Calibration:
        """A calibration file (YAML), or a Gyroflow lens profile (``.json``) on its own."""
        path = Path(path)
        if path.suffix.lower() == ".json":
            return cls.from_mapping(read_lens_profile(path).calibration_values(), str(path))
        return cls.from_mapping(read_yaml_mapping(path, "calibration file"), str(path), path.parent)

    def axis_matrix(self) -> np.ndarray:
        """IMU → camera: :attr:`axes`, the identity when the calibration gives none."""
        return axis_matrix("XYZ" if self.axes is None else self.axes)

    def intrinsics(self, size: tuple[int, int]) -> torch.Tensor:
        """``(3, 3)`` float64 intrinsics of a frame resized to ``size = (H, W)``.

        The crop is removed first, then both axes are scaled (pixel centres: ``x' = (x + ½) s − ½``).
        The frame must keep the crop's aspect ratio (1 % tolerance).
        """
        top, left, height, width = self.crop or (0, 0, *self.image_size)
        scale_y, scale_x = size[0] / height, size[1] / width
        if abs(scale_y / scale_x - 1) > 0.01:
            raise ValueError(
                f"frames of {size[1]}x{size[0]} px do not have the aspect ratio of the calibrated "
                f"{width}x{height} px image (crop {self.crop}); set 'crop' in the calibration file"
            )
        k = torch.eye(3, dtype=torch.float64)
        k[0, 0], k[1, 1] = self.fx * scale_x, self.fy * scale_y
        k[0, 2] = (self.cx - left + 0.5) * scale_x - 0.5
        k[1, 2] = (self.cy - top + 0.5) * scale_y - 0.5
        return k

    def undistort(self, image: torch.Tensor) -> torch.Tensor:
        """``image`` ``(1, C, H, W)`` (a frame at any working size) as a pinhole lens would see it.

        Same size and intrinsics (:meth:`intrinsics`); pixels that map outside the frame repeat
        its edge (black there would be a strong false edge that the deblurring rings on and the
        burst consistency reads as disagreement). The identity without ``distortion``. The
        coefficients act on normalised coordinates, so they hold at every scale; a fisheye lens
        (:attr:`distortion_model`) through ``cv2.fisheye``.
        """
        if self.distortion is None:
            return image
        size = tuple(image.shape[-2:])
        k = tuple(self.intrinsics(size).flatten().tolist())
        map_x, map_y = _undistortion_maps(k, self.distortion, size, self.distortion_model)
        pixels = np.ascontiguousarray(image[0].permute(1, 2, 0).float().numpy())
        flat = cv2.remap(pixels, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        flat = flat.reshape(*size, -1)
        return torch.from_numpy(flat).permute(2, 0, 1)[None].to(image.dtype)


def _check_finite(source: str, values: Mapping[str, float | None]) -> None:
    # .inf and .nan parse as numbers: black frames and a traceback later.
    for name, value in values.items():
        if value is not None and not np.isfinite(value):
            raise ValueError(f"{source}: {name} must be a finite number, got {value}")


def _check_inside(source: str, size: tuple[int, int], crop, numbers: Mapping[str, float]) -> None:
    # The crop is a window of the calibrated image, and its principal point lies in that image.
    height, width = size
    if crop is not None:
        top, left, crop_height, crop_width = crop
        if (
            top < 0
            or left < 0
            or crop_height < 1
            or crop_width < 1
            or top + crop_height > height
            or left + crop_width > width
        ):
            raise ValueError(
                f"{source}: crop {list(crop)} (top, left, height, width) must lie inside image_size {list(size)}"
            )
    for name, limit in (("cx", width), ("cy", height)):
        if not 0 <= numbers[name] <= limit - 1:
            raise ValueError(
                f"{source}: {name} = {numbers[name]:g} lies outside the {width}x{height} px image of image_size"
            )


#: How far a lens's optical centre may lie from the image's centre, × the image's width / height:
#: calibrated cameras put it within a few %; 25 % is a calibration for another image size.
MAX_CENTRE_OFFSET = 0.2
#: The widest field of view (degrees, across the image) a lens model describes: a rectilinear
#: (pinhole) lens stretches the corners without bound towards 180°; a fisheye reaches past it.
MAX_FIELD_OF_VIEW = {"brown_conrady": 150.0, "fisheye": 250.0}


def _check_camera(source: str, size: tuple[int, int], numbers: Mapping[str, float], model: str) -> None:
    # Numbers that parse but describe no camera: intrinsics measured on another image size
    # (image_size 2x puts the principal point at a quarter of the frame), a focal length in
    # other units or off by 10 (a field of view no lens of that model has).
    height, width = size
    hint = "are image_size [H, W] and fx/fy/cx/cy in pixels of that same image?"
    for centre, name, extent in (("cx", "width", width), ("cy", "height", height)):
        offset = abs(numbers[centre] - (extent - 1) / 2) / extent
        if offset > MAX_CENTRE_OFFSET:
            raise ValueError(
                f"{source}: {centre} = {numbers[centre]:g} lies {offset:.0%} of the {name} from the centre of the "
                f"{width}x{height} px image_size (a lens's optical centre is within a few %): {hint}"
            )
    for focal, extent in (("fx", width), ("fy", height)):
        half = extent / 2 / numbers[focal]  # tan of the half angle (pinhole), the half angle (fisheye)
        field = 2 * math.degrees(half if model == "fisheye" else math.atan(half))
        if field > MAX_FIELD_OF_VIEW[model]:
            raise ValueError(
                f"{source}: {focal} = {numbers[focal]:g} px gives a {field:.0f}° field of view across the {extent} px "
                f"of image_size, more than a {model} lens sees ({MAX_FIELD_OF_VIEW[model]:.0f}°): {hint}"
            )


@functools.lru_cache(maxsize=4)
def _undistortion_maps(
    k: tuple[float, ...], distortion: tuple[float, ...], size: tuple[int, int], model: str = "brown_conrady"
):
    # Every frame of a capture has the same size: build the remap tables once, not per frame.
    k_matrix = np.array(k, dtype=np.float64).reshape(3, 3)
    coefficients = np.asarray(distortion, dtype=np.float64)
    if model == "fisheye":
        return cv2.fisheye.initUndistortRectifyMap(
            k_matrix, coefficients, np.eye(3), k_matrix, (size[1], size[0]), cv2.CV_32FC1
        )
    return cv2.initUndistortRectifyMap(k_matrix, coefficients, None, k_matrix, (size[1], size[0]), cv2.CV_32FC1)


def _distortion(distortion, model: str, source: str) -> tuple[float, ...] | None:
    # The coefficients as floats, as many as the model takes.
    if model not in COEFFICIENT_COUNTS:
        raise ValueError(f"{source}: distortion_model must be one of {sorted(COEFFICIENT_COUNTS)}, got {model!r}")
    if distortion is None:
        return None
    *most, last = (str(n) for n in COEFFICIENT_COUNTS[model])
    counts = f"{', '.join(most)} or {last}" if most else last
    names = "[k1, k2, k3, k4]" if model == "fisheye" else "[k1, k2, p1, p2, k3, ...]"
    try:
        distortion = tuple(float(v) for v in distortion)
    except (TypeError, ValueError):
        raise ValueError(f"{source}: distortion must be a list of numbers {names}") from None
    if len(distortion) not in COEFFICIENT_COUNTS[model] or not np.isfinite(distortion).all():
        raise ValueError(
            f"{source}: distortion must hold {counts} finite OpenCV {model} coefficients {names}, got {len(distortion)}"
        )
    return distortion


def _with_lens_profile(values: Mapping, folder: Path, source: str) -> dict:
    # The calibration's keys over the profile's: the profile fills what the file does not give.
    name = values["lens_profile"]
    if not isinstance(name, str) or not name:
        raise ValueError(f"{source}: lens_profile must be the path of a Gyroflow lens-profile JSON file, got {name!r}")
    path = Path(name) if Path(name).is_absolute() else folder / name
    given = {key: value for key, value in values.items() if key != "lens_profile"}
    return {**read_lens_profile(path).calibration_values(), **given}


def read_frame(path: str | os.PathLike, scale: float) -> torch.Tensor:
    """RGB frame ``(1, 3, H·scale, W·scale)`` in [0, 1], area-resampled."""
    return _as_frame(decode_image(path, cv2.IMREAD_COLOR), scale)


def read_frames(paths: Mapping[int, Path], scale: float) -> dict[int, torch.Tensor]:
    """The frames ``{index: path}`` as :func:`read_frame` reads them, all of one resolution.

    ``ValueError`` naming the first file whose size differs from the first frame's: a run has one
    resolution (its intrinsics, kernels and tiles are one frame size's).
    """
    frames, first = {}, None
    for index, path in paths.items():
        image = decode_image(path, cv2.IMREAD_COLOR)
        size = image.shape[:2]
        if first is None:
            first = (path, size)
        elif size != first[1]:
            (height, width), (first_height, first_width) = size, first[1]
            raise ValueError(
                f"frame {path} is {width}x{height} px, {Path(first[0]).name} (the first) {first_width}x{first_height} "
                "px: frames of one resolution per run (leave the odd one out with frames=)"
            )
        frames[index] = _as_frame(image, scale)
    return frames


def _as_frame(image: np.ndarray, scale: float) -> torch.Tensor:
    if scale != 1:
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0
    return torch.from_numpy(rgb).permute(2, 0, 1)[None].contiguous()


def luminance(image: torch.Tensor) -> torch.Tensor:
    """Kornia's ITU-R 601 grey of RGB ``(B, 3, H, W)``; a grey ``(B, 1, H, W)`` image as it is."""
    return rgb_to_grayscale(image) if image.shape[1] == 3 else image
