"""Real photos with real IMU logs: calibration, tiled rolling-shutter deblurring, burst consistency.

The pipeline behind ``imuedge-deblur`` (:mod:`imuedge.cli.deblur`), usable on its own:

1. :class:`Calibration` (a small YAML file per device) gives the intrinsics at the resolution they
   were measured at, the crop the frames show of it, the IMU → camera axis mapping and the
   rolling-shutter readout time; :meth:`Calibration.intrinsics` rescales them to a working size.
2. The camera–IMU time offset is estimated from the frames (:mod:`imuedge.time_offset`) or given.
3. :func:`deblur_frame` deblurs one frame in tiles, each with the kernel the gyroscope predicts for
   it (:mod:`imuedge.rolling`), every colour channel alike, and blends the tiles without seams.
4. :func:`burst_consistency` scores a deblur without ground truth: consecutive frames see the same
   scene through different blur; after warping one onto the other, a correct deblur makes them
   agree better than the blurred frames do (NCC of the overlap, and the boundary benchmark's F of
   one frame's Canny edges against the other's). The warp is :func:`register_frames`, estimated
   once from the *blurred* frames (OpenCV: phase correlation, then ECC), so every method of a
   capture is scored under one registration that none of its settings changes (the gyro rotation
   between the frames, :func:`frame_homography`, changes with the gyro scale and the offset);
   :func:`compare_with_blurred` gives each method's gain over the pairs with a bootstrap interval.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path

import cv2
import numpy as np
import torch
from kornia.color import rgb_to_grayscale, rgb_to_ycbcr, ycbcr_to_rgb
from kornia.geometry.transform import warp_perspective

from imuedge.edges import CannyEdgeHead
from imuedge.imu.io import READOUT_DIRECTIONS, IMULog, axis_matrix, check_coverage
from imuedge.io import read_yaml_mapping
from imuedge.kernels import KernelSupportError
from imuedge.methods import REAL_METHODS
from imuedge.metrics.matching import correspond_pixels
from imuedge.rolling import RotationTrack, blend_tiles, reference_time, tile_kernels
from imuedge.score_curve import parabola_peak

#: ``imuedge-deblur`` settings that a calibration file may set for its captures (its ``deblur:``
#: section), with the defaults used when neither it nor the command line sets them. ``auto``
#: kernel support: the largest blur the log predicts (:func:`fitting_kernel_size`); ``auto``
#: offset tiles: the kernel support rounded up to a multiple of 32, at least 128.
DEBLUR_SETTINGS: dict[str, object] = {
    "scale": 0.5,
    "kernel_size": "auto",
    "grid": [3, 4],
    "offset_search": [-0.02, 0.07],
    "offset_step": 0.002,
    "offset_tile_size": "auto",
}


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
        distortion: OpenCV lens-distortion coefficients ``[k1, k2, p1, p2, k3]`` of the calibrated
            image (``None``: a pinhole lens). Frames are undistorted (:meth:`undistort`) before
            their blur is modelled, since a rotation moves pixels by a homography only in the
            undistorted image.
        deblur: ``imuedge-deblur`` settings for this device's captures (keys of
            :data:`DEBLUR_SETTINGS`), used where the command line leaves them out.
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

    @classmethod
    def from_mapping(cls, values: Mapping, source: str = "calibration") -> Calibration:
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
        except (TypeError, ValueError):
            raise ValueError(
                f"{source}: image_size, crop and fx/fy/cx/cy/readout_s/gyro_scale must be numbers"
            ) from None
        if len(size) != 2 or min(size) < 1 or (crop is not None and len(crop) != 4):
            raise ValueError(f"{source}: image_size must be [H, W] and crop [top, left, height, width]")
        if not (numbers["fx"] > 0 and numbers["fy"] > 0):
            raise ValueError(f"{source}: fx and fy must be > 0, got {numbers['fx']}, {numbers['fy']}")
        axes = values.get("axes")
        if axes is not None:
            axes = axes if isinstance(axes, str) else tuple(tuple(float(v) for v in row) for row in axes)
            axis_matrix(axes if isinstance(axes, str) else np.array(axes))  # validates
        if readout is not None and readout < 0:
            raise ValueError(f"{source}: readout_s must be >= 0, got {readout}")
        if not gyro_scale > 0:
            raise ValueError(f"{source}: gyro_scale must be > 0, got {gyro_scale}")
        direction = values.get("readout_direction", "top_to_bottom")
        if direction not in READOUT_DIRECTIONS:
            choices = ", ".join(READOUT_DIRECTIONS)
            raise ValueError(f"{source}: readout_direction must be one of {choices}, got {direction!r}")
        distortion = values.get("distortion")
        if distortion is not None:
            try:
                distortion = tuple(float(v) for v in distortion)
            except (TypeError, ValueError):
                raise ValueError(f"{source}: distortion must be a list of numbers [k1, k2, p1, p2, k3]") from None
            if len(distortion) not in (4, 5, 8) or not np.isfinite(distortion).all():
                raise ValueError(
                    f"{source}: distortion must hold 4, 5 or 8 finite OpenCV coefficients [k1, k2, p1, p2, k3, ...], "
                    f"got {len(distortion)}"
                )
        deblur = dict(values.get("deblur") or {})
        unknown = sorted(set(deblur) - set(DEBLUR_SETTINGS))
        if unknown:
            raise ValueError(f"{source}: unknown deblur setting(s) {unknown}; allowed: {sorted(DEBLUR_SETTINGS)}")
        return cls(size, axes=axes, readout_s=readout, crop=crop, gyro_scale=gyro_scale,
                   readout_direction=direction, distortion=distortion, deblur=deblur,
                   **numbers)  # type: ignore[arg-type]  # fmt: skip

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> Calibration:
        return cls.from_mapping(read_yaml_mapping(path, "calibration file"), str(Path(path)))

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
        coefficients act on normalised coordinates, so they hold at every scale.
        """
        if self.distortion is None:
            return image
        size = tuple(image.shape[-2:])
        k = tuple(self.intrinsics(size).flatten().tolist())
        map_x, map_y = _undistortion_maps(k, self.distortion, size)
        pixels = np.ascontiguousarray(image[0].permute(1, 2, 0).float().numpy())
        flat = cv2.remap(pixels, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        flat = flat.reshape(*size, -1)
        return torch.from_numpy(flat).permute(2, 0, 1)[None].to(image.dtype)


@functools.lru_cache(maxsize=4)
def _undistortion_maps(k: tuple[float, ...], distortion: tuple[float, ...], size: tuple[int, int]):
    # Every frame of a capture has the same size: build the remap tables once, not per frame.
    k_matrix = np.array(k, dtype=np.float64).reshape(3, 3)
    coefficients = np.asarray(distortion, dtype=np.float64)
    return cv2.initUndistortRectifyMap(k_matrix, coefficients, None, k_matrix, (size[1], size[0]), cv2.CV_32FC1)


def read_frame(path: str | os.PathLike, scale: float) -> torch.Tensor:
    """RGB frame ``(1, 3, H·scale, W·scale)`` in [0, 1], area-resampled."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"image file {path} could not be decoded")
    if scale != 1:
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0
    return torch.from_numpy(rgb).permute(2, 0, 1)[None].contiguous()


def luminance(image: torch.Tensor) -> torch.Tensor:
    """Kornia's ITU-R 601 grey of RGB ``(B, 3, H, W)``; a grey ``(B, 1, H, W)`` image as it is."""
    return rgb_to_grayscale(image) if image.shape[1] == 3 else image


def make_restorer(method: str, options: Mapping | None = None, checkpoint: str | None = None,
                  max_kernel: int = 65) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:  # fmt: skip
    """``restore(blurred (B, 1, h, w), kernel (B, 1, k, k)) → (B, 1, h, w)`` for a method of :data:`REAL_METHODS`.

    ``tls`` is the package's pretrained small model (:func:`imuedge.pretrained`); ``checkpoint``
    any ``imuedge-train`` checkpoint. Both get f-step padding of at least ``max_kernel // 2 + 1``
    so that the largest kernel does not wrap around.
    """
    options = dict(options or {})
    if method not in REAL_METHODS:
        raise ValueError(f"method must be one of {list(REAL_METHODS)}, got {method!r}")
    if method == "blurred":
        return lambda blurred, kernel: blurred
    if method == "wiener":
        from imuedge.baselines import wiener_deconv

        return lambda blurred, kernel: wiener_deconv(blurred, kernel, **options)
    if method == "hl":
        from imuedge.baselines import hyper_laplacian_deconv

        return lambda blurred, kernel: hyper_laplacian_deconv(blurred, kernel, **options)
    from imuedge.lit import load_module, read_checkpoint
    from imuedge.paths import existing_checkpoint
    from imuedge.zoo import checkpoint_path

    path = checkpoint_path("small") if method == "tls" else existing_checkpoint(checkpoint)
    stored = read_checkpoint(path)["hyper_parameters"]
    overrides = {}
    if "model_overrides" in stored:
        padding = stored["model_overrides"].get("padding")
        if padding is not None and padding < max_kernel // 2 + 1:
            overrides["model_overrides"] = {**stored["model_overrides"], "padding": max_kernel // 2 + 1}
    module = load_module(path, map_location="cpu", **overrides)

    def restore(blurred: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return module(blurred.float(), kernel.float())[-1].to(blurred.dtype)

    return restore


def deblur_frame(
    image: torch.Tensor,
    kernels: torch.Tensor,
    restore: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    chroma_restore: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
    margin: int | None = None,
) -> torch.Tensor:
    """Deblur an RGB frame ``(1, 3, H, W)`` tile by tile, every tile with its own kernel.

    ``restore`` deblurs the luminance (Y of YCbCr); the two colour-difference channels, which
    carry little detail, go through ``chroma_restore`` (``None``: ``restore`` as well). A learned
    method thus runs once per tile instead of three times, with a Wiener filter on the chroma.

    Args:
        image: ``(1, 3, H, W)`` in [0, 1].
        kernels: ``(rows, cols, 1, k, k)``.
        restore, chroma_restore: ``(B, 1, h, w), (B, 1, k, k) → (B, 1, h, w)`` (:func:`make_restorer`).
        margin: context pixels around each tile; ``None`` = ``k // 2 + 16``.
    """
    chroma_restore = restore if chroma_restore is None else chroma_restore
    size = kernels.shape[-1]
    margin = size // 2 + 16 if margin is None else margin
    ycbcr = rgb_to_ycbcr(image)

    def chroma(crop: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
        stacked = crop.transpose(0, 1)  # (2, 1, h, w): the two channels as a batch
        return chroma_restore(stacked, kernel.expand(2, *kernel.shape[1:])).transpose(0, 1)

    kernels = kernels.to(image.dtype)
    y = blend_tiles(ycbcr[:, :1], kernels, restore, margin)
    cbcr = blend_tiles(ycbcr[:, 1:], kernels, chroma, margin)
    return ycbcr_to_rgb(torch.cat((y, cbcr), dim=1)).clamp(0, 1)


def frame_kernels(
    log: IMULog,
    capture_frames,
    index: int,
    intrinsics: torch.Tensor,
    size: tuple[int, int],
    grid: tuple[int, int],
    kernel_size: int,
    time_offset: float,
) -> torch.Tensor:
    """:func:`imuedge.rolling.tile_kernels`, with a message that says what to change when they do not fit."""
    try:
        return tile_kernels(log, capture_frames, index, intrinsics, size, grid, kernel_size, time_offset)
    except KernelSupportError as error:
        raise ValueError(
            f"frame {index}: the blur does not fit kernel_size={kernel_size} at this working scale "
            f"({error}); use a smaller scale= or a larger odd kernel_size="
        ) from None


def fitting_kernel_size(
    log: IMULog,
    capture_frames,
    indices,
    intrinsics: torch.Tensor,
    size: tuple[int, int],
    grid: tuple[int, int],
    offsets,
    margin: float = 1.2,
) -> int:
    """The smallest odd kernel support, × ``margin``, that holds every tile's blur of ``indices``.

    Over every candidate in ``offsets`` at which a frame lies inside the log (pass the largest
    gyro scale that will be used in ``log``); at least 15 px.
    """
    needed = 3
    for index in indices:
        for offset in offsets:
            try:
                tile_kernels(log, capture_frames, index, intrinsics, size, grid, 3, float(offset))
            except KernelSupportError as error:
                needed = max(needed, error.needed)
            except ValueError:
                continue  # outside the log at this offset
    size_px = max(15, math.ceil(needed * margin))
    return size_px + 1 - size_px % 2


def frame_homography(log: IMULog, t_from: float, t_to: float, intrinsics: torch.Tensor) -> torch.Tensor:
    """``(3, 3)``: maps a pixel of the view at ``t_from`` to the same scene point's pixel at ``t_to``."""
    span = (min(t_from, t_to), max(t_from, t_to))
    check_coverage(log, span, what="the time between the two frames")
    track = RotationTrack(log, span)
    relative = track.rotation(t_to) @ track.rotation(t_from).T
    return intrinsics @ relative @ torch.linalg.inv(intrinsics)


def register_frames(
    first: torch.Tensor, second: torch.Tensor, iterations: int = 300, min_correlation: float = 0.8
) -> torch.Tensor:
    """``(3, 3)`` float64 homography mapping ``first``'s pixels onto ``second``'s, from the images alone.

    A translation from phase correlation starts OpenCV's ECC maximisation (``MOTION_HOMOGRAPHY``)
    on the luminance. ``ValueError`` when ECC does not converge or the registered frames correlate
    less than ``min_correlation`` (frames that do not show the same scene).
    """
    a = luminance(first)[0, 0].float().numpy()
    b = luminance(second)[0, 0].float().numpy()
    window = cv2.createHanningWindow(a.shape[::-1], cv2.CV_64F)
    (dx, dy), _ = cv2.phaseCorrelate(a.astype(np.float64), b.astype(np.float64), window)
    # ECC's warp maps the template's (second's) pixels into the input (first): start at −shift.
    warp = np.array([[1, 0, -dx], [0, 1, -dy], [0, 0, 1]], np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, 1e-6)
    try:
        correlation, warp = cv2.findTransformECC(b, a, warp, cv2.MOTION_HOMOGRAPHY, criteria, None, 5)
    except cv2.error as error:
        raise ValueError(f"register_frames: ECC did not converge ({str(error).strip().splitlines()[-1]})") from None
    if correlation < min_correlation:
        raise ValueError(f"register_frames: the registered frames correlate {correlation:.2f} < {min_correlation}")
    return torch.from_numpy(np.linalg.inv(warp.astype(np.float64)))


def compare_with_blurred(rows: list[dict], name: str, resamples: int = 2000, level: float = 0.95) -> dict:
    """Mean gain of ``name`` over ``"blurred"`` across pairs of frames, with a bootstrap interval.

    ``rows`` are per-pair ``{"blurred": {...}, name: {...}}`` of :func:`burst_consistency`. For each
    measure (``ncc``, ``edge_f``): ``mean`` of ``name − blurred``, ``interval`` (percentile bootstrap
    over the pairs at ``level``), and ``verdict``: ``"above blurred"`` or ``"below blurred"`` only
    when the interval excludes 0, else ``"within the spread"`` (also for fewer than 2 pairs).
    """
    rng = np.random.default_rng(0)
    result = {}
    for measure in ("ncc", "edge_f"):
        gains = np.array([row[name][measure] - row["blurred"][measure] for row in rows])
        if gains.size < 2:
            result[measure] = {"mean": float(gains.mean()) if gains.size else float("nan"), "interval": None,
                               "verdict": "within the spread", "pairs": int(gains.size)}  # fmt: skip
            continue
        means = gains[rng.integers(0, gains.size, (resamples, gains.size))].mean(1)
        low, high = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
        verdict = "above blurred" if low > 0 else "below blurred" if high < 0 else "within the spread"
        result[measure] = {"mean": float(gains.mean()), "interval": [float(low), float(high)], "verdict": verdict,
                           "pairs": int(gains.size)}  # fmt: skip
    return result


def _warp_onto(first: torch.Tensor, homography: torch.Tensor, border: int) -> tuple[torch.Tensor, np.ndarray]:
    # ``first (1, 1, H, W)`` warped by ``homography``, and the (H, W) mask of the pixels it covers,
    # ``border`` pixels in from the overlap's edge.
    height, width = first.shape[-2:]
    h = homography.to(torch.float32)[None]
    warped = warp_perspective(first, h, (height, width), align_corners=True)
    valid = warp_perspective(torch.ones_like(first), h, (height, width), align_corners=True)[0, 0] > 0.999
    kernel = np.ones((2 * border + 1, 2 * border + 1), np.uint8)
    return warped, cv2.erode(valid.numpy().astype(np.uint8), kernel).astype(bool)


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    return float(((a - a.mean()) * (b - b.mean())).mean() / (a.std() * b.std() + 1e-12))


def burst_consistency(
    first: torch.Tensor, second: torch.Tensor, homography: torch.Tensor, border: int = 16
) -> dict[str, float]:
    """Agreement of two frames after warping ``first`` onto ``second`` with ``homography``.

    Args:
        first, second: ``(1, C, H, W)`` frames (deblurred or blurred), in [0, 1].
        homography: ``(3, 3)`` mapping ``first``'s pixels to ``second``'s (:func:`register_frames`
            or :func:`frame_homography`).
        border: pixels of the overlap's edge left out.

    Returns:
        ``{"ncc": …, "edge_f": …, "overlap": …}``: normalised cross-correlation of the grey images
        over the overlap, and the F-measure of ``first``'s binary Canny edges against
        ``second``'s with the boundary benchmark's matching (tolerance 0.75 % of the diagonal),
        both inside the overlap; ``overlap`` is its share of the frame.
    """
    target = luminance(second).float()
    warped, mask = _warp_onto(luminance(first).float(), homography, border)
    if mask.sum() < 100:
        raise ValueError("the two frames barely overlap after warping; check the axes and the time offset")
    ncc = _ncc(warped[0, 0].numpy()[mask], target[0, 0].numpy()[mask])
    head = CannyEdgeHead()
    edges_a = head.binary(warped)[0, 0].numpy().astype(bool) & mask
    edges_b = head.binary(target)[0, 0].numpy().astype(bool) & mask
    matched_a, matched_b = correspond_pixels(edges_a, edges_b)
    precision = matched_a.sum() / max(edges_a.sum(), 1)
    recall = matched_b.sum() / max(edges_b.sum(), 1)
    f = 0.0 if precision + recall == 0 else float(2 * precision * recall / (precision + recall))
    return {"ncc": ncc, "edge_f": f, "overlap": float(mask.mean())}


def scale_rates(log: IMULog, scale: float) -> IMULog:
    """The log with its angular rates multiplied by ``scale`` (a gyroscope gain, or a focal error)."""
    return IMULog(log.time, log.gyro * scale, log.accel, log.source)


@dataclasses.dataclass(frozen=True)
class ScaleEstimate:
    """Result of :func:`estimate_gyro_scale`."""

    gyro_scale: float
    uncertainty: float
    pairs: tuple[tuple[int, int], ...]
    per_pair: tuple[float, ...]
    scales: tuple[float, ...]
    ncc: tuple[float, ...]  # mean NCC over the pairs at each scale


def estimate_gyro_scale(
    images: Mapping[int, torch.Tensor],
    log: IMULog,
    capture_frames,
    intrinsics: torch.Tensor,
    time_offset: float,
    scales: np.ndarray | None = None,
    border: int = 16,
) -> ScaleEstimate:
    """The factor on the angular rates that makes the gyroscope register consecutive frames best.

    Between two frames the camera turns by the integral of its rate; warping one blurred frame onto
    the next with that rotation, scaled by ``s``, aligns them best at the true ``s`` (1 for a
    correct gyroscope gain and focal length; about the angle-to-pixel error otherwise, since both
    enter as their product for rotations about the x and y axes). Blurred frames are used as they
    are: consecutive frames of a burst have similar blur.

    Args:
        images: ``{frame index: (1, C, H, W)}``; pairs ``(i, i + 1)`` present in it, with both
            reference times inside the log, are scored.
        log: gyroscope log in the camera frame.
        capture_frames: the frame timing.
        intrinsics: ``(3, 3)`` at the images' size.
        time_offset: ``camera_time = imu_time + time_offset``.
        scales: candidate factors (default: 0.5 … 2.0 in steps of 0.1, then steps of 0.02 within
            0.1 of the best).
        border: pixels of the overlap's edge left out.

    Returns:
        :class:`ScaleEstimate`: the parabola-refined best factor of the mean NCC, its uncertainty
        (standard error of the per-pair best factors; 0.01 with one pair) and the whole curve.
    """
    indices = sorted(images)
    size = tuple(next(iter(images.values())).shape[-2:])
    times = reference_times(capture_frames, indices, size, time_offset)

    def covered(a: int, b: int) -> bool:
        return bool(log.time[0] <= times[a] and times[b] <= log.time[-1])

    pairs = [(a, a + 1) for a in indices if a + 1 in images and covered(a, a + 1)]
    if not pairs:
        raise ValueError(f"estimate_gyro_scale needs two consecutive frames inside the IMU log, got frames {indices}")
    greys = {index: luminance(images[index]).float() for index in indices}

    def curve(candidates: np.ndarray) -> np.ndarray:
        ncc = np.zeros((len(pairs), len(candidates)))
        for row, (a, b) in enumerate(pairs):
            target = greys[b][0, 0].numpy()
            for column, scale in enumerate(candidates):
                homography = frame_homography(scale_rates(log, float(scale)), times[a], times[b], intrinsics)
                warped, mask = _warp_onto(greys[a], homography, border)
                ncc[row, column] = _ncc(warped[0, 0].numpy()[mask], target[mask]) if mask.sum() > 100 else -1.0
        return ncc

    if scales is None:
        coarse = np.round(np.arange(0.5, 2.0 + 1e-9, 0.1), 4)
        best = coarse[int(np.argmax(curve(coarse).mean(0)))]
        scales = np.round(np.arange(best - 0.1, best + 0.1 + 1e-9, 0.02), 4)
    scales = np.asarray(scales, dtype=float)
    ncc = curve(scales)
    per_pair = [parabola_peak(scales, ncc[row]) for row in range(len(pairs))]
    spread = float(np.std(per_pair, ddof=1) / np.sqrt(len(pairs))) if len(pairs) > 1 else 0.01
    return ScaleEstimate(parabola_peak(scales, ncc.mean(0)), max(spread, 0.005), tuple(pairs), tuple(per_pair),
                         tuple(float(v) for v in scales), tuple(float(v) for v in ncc.mean(0)))  # fmt: skip


def reference_times(capture_frames, indices, image_size: tuple[int, int], time_offset: float) -> dict[int, float]:
    """Reference time (IMU clock) of each frame of ``image_size = (H, W)``: the middle line's mid-exposure."""
    lines = capture_frames.lines(image_size)
    return {index: reference_time(capture_frames, index, lines, time_offset) for index in indices}
