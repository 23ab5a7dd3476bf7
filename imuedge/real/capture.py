"""The whole ``imuedge-deblur`` run on one capture, as library steps a user can call one by one.

    request = DeblurRequest.from_config(cfg)          # the command's settings, typed
    loaded = load_frames(request)                      # capture, calibration, frames at the working scale
    motion = estimate_motion(loaded, request)          # time offset, gyro scale, refinement; frames the log covers
    frames = deblur_frames(loaded, motion, request)    # each frame deblurred, its outputs written into out
    pairs = score_burst(loaded, motion, frames, request)  # consecutive frames compared
    report = make_report(loaded, motion, frames, pairs, request)

:func:`deblur_capture` runs them and writes ``report.json`` atomically. The settings come from the
command line, then the calibration file's ``deblur:`` section, then
:data:`imuedge.real.settings.DEBLUR_SETTINGS`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Mapping, MutableMapping
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from omegaconf import DictConfig, OmegaConf
from rich.progress import track

from imuedge._checks import check_choice, check_int
from imuedge.blur_spectra import residual_blur, tile_centres
from imuedge.deconv import timed_fft_layouts
from imuedge.edges import CannyEdgeHead
from imuedge.imu.io import (
    DEFAULT_UNITS,
    Capture,
    CoverageError,
    IMULog,
    check_coverage,
    exposure_window,
    load_capture,
    load_photo,
    read_log_file,
    remap_axes,
    scale_rates,
)
from imuedge.io import atomic_path, significant
from imuedge.kernels import kernel_ncc
from imuedge.methods import RESTORERS, TRAINING_FREE_METHODS, make_restorer
from imuedge.paths import existing_checkpoint
from imuedge.real.calibration import Calibration, luminance, read_frames
from imuedge.real.clipping import CLIPPED, clipped_mask, keep_clipped
from imuedge.real.consistency import (
    ScaleEstimate,
    burst_consistency,
    check_axes_against_frames,
    compare_with_blurred,
    cross_frame_prediction,
    estimate_gyro_scale,
    frame_homography,
    reference_times,
    register_frames,
    registrable_pairs,
    registration_unpinned,
    registration_warning,
)
from imuedge.real.deblur import (
    carry_kernel_fit,
    deblur_frame,
    fit_frame_kernels,
    fitting_kernel_size,
    frame_kernels,
    rectified_frame,
)
from imuedge.real.echoes import tile_echoes
from imuedge.real.flat import keep_flat
from imuedge.real.footage import load_clip
from imuedge.real.frame_store import ClipFrames, FolderFrames, LazyFrames, SpilledFrames
from imuedge.real.output_folder import check_output_folder, clear_earlier_outputs, output_folder, writes_video
from imuedge.real.outputs import (
    at_native_size,
    at_output_size,
    coarse_and_fine,
    kernel_extent,
    kernels_on_photo,
    panel,
    rgb,
    write_images,
)
from imuedge.real.plausibility import blur_fit, check_axes, check_clocks, check_predicted_blur, predicted_blurs
from imuedge.real.refine import MotionCorrection, needed, refine_burst, search_support
from imuedge.real.response import decode, encode
from imuedge.real.rolling import blur_lengths
from imuedge.real.selection import FrameEntry, describe_frames, parse_frames, select_frames
from imuedge.real.settings import DEBLUR_SETTINGS, check_deblur_settings
from imuedge.real.time_offset import (
    KERNEL_SCALES,
    KernelScaleEstimate,
    OffsetEstimate,
    estimate_kernel_scale,
    estimate_time_offset,
    tile_blur_consistency,
)
from imuedge.real.video import ClipInfo, ClipWriter, DecodedFrames, is_clip
from imuedge.threads import ThreadFollower, apply_threads

#: What :func:`imuedge.real.consistency.cross_frame_prediction` measures, per pair of frames.
PREDICTION_MEASURES = ("ncc", "detail")


@dataclasses.dataclass(frozen=True)
class DeblurRequest:
    """The settings of one ``imuedge-deblur`` run, typed (``conf/deblur.yaml`` says what each means).

    ``time_offset`` ``None`` is ``auto`` (estimated); ``gyro_scale`` ``None`` is the calibration
    file's, ``"auto"`` measured; ``options`` are the method's own; ``tuning`` holds the
    :data:`DEBLUR_SETTINGS` given on the command line (``None``: the calibration file's, else the default).

    Examples:
        >>> request = DeblurRequest.from_config({"input": "shots", "calibration": "phone.yaml", "out": "out",
        ...                                      "time_offset": "auto", "method": "wiener"})
        >>> request.time_offset is None, request.method, request.tuning["scale"]
        (True, 'wiener', None)
    """

    input: Path
    calibration: Path
    out: Path
    method: str = "hl"
    options: dict = dataclasses.field(default_factory=dict)
    checkpoint: str | None = None
    time_offset: float | None = None
    gyro_scale: float | str | None = None
    chroma_nsr: float = 0.1
    fast_fft: bool = True
    threads: int | str | None = None
    frames: tuple[FrameEntry, ...] | None = None  # indices and ranges (imuedge.real.selection)
    output_size: str = "native"
    consistency: bool = True
    registration: str = "images"
    imu_log: Path | None = None
    imu_units: dict = dataclasses.field(default_factory=lambda: dict(DEFAULT_UNITS))
    frame_start_s: float | None = None
    exposure_s: float | None = None
    overwrite: bool = False
    tuning: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def from_config(cls, cfg: DictConfig | Mapping) -> DeblurRequest:
        """From ``conf/deblur.yaml``'s keys (a ``DictConfig`` or a plain mapping; missing keys: the defaults)."""
        values = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else dict(cfg)
        method = str(values.get("method", "hl"))
        offset, scale = values.get("time_offset", "auto"), values.get("gyro_scale")
        frames, log = values.get("frames"), values.get("imu_log")
        plain = {field.name: values[field.name] for field in dataclasses.fields(cls) if field.name in values}
        if values.get("out") is None or not str(values["out"]).strip():  # Path("") would be the current folder
            check_output_folder(values.get("out"), str(values["input"]))
        plain.update(
            input=Path(str(values["input"])),
            calibration=Path(str(values["calibration"])),
            out=Path(str(values["out"])),
            method=method,
            options=dict((values.get("options") or {}).get(method) or {}),
            time_offset=None if str(offset) == "auto" else float(offset),
            gyro_scale=None if scale is None else "auto" if str(scale) == "auto" else float(scale),
            frames=parse_frames(frames),
            imu_log=None if log is None else Path(str(log)),
            tuning={key: values.get(key) for key in DEBLUR_SETTINGS},
        )
        return cls(**plain)


#: Frames a clip's working-scale mappings hold at once (consecutive pairs are compared).
CLIP_FRAME_CACHE = 4


@dataclasses.dataclass
class LoadedFrames:
    """Result of :func:`load_frames`: the capture and its frames at the working scale, with the settings.

    ``images`` and ``greys`` are mappings ``index -> tensor``: a capture folder's images are all read
    by :func:`load_frames` and kept (a dict), a clip's are read from its decoded frames as they are
    needed (:class:`imuedge.real.frame_store.LazyFrames`), at most :data:`CLIP_FRAME_CACHE` held;
    ``greys`` are made on first access. ``source`` reads a frame at any scale as it was stored;
    ``clip`` is the video stream of a clip (``None`` for a folder or a photo), ``sources`` where its
    gyro, exposure and readout came from.
    """

    calibration: Calibration
    capture: Capture
    sensor_log: IMULog  # the gyro log on the camera's axes, unscaled
    axes: object
    axes_source: str
    settings: dict  # the resolved DEBLUR_SETTINGS; estimate_motion fills in the auto ones
    indices: list[int]  # the frames asked for
    images: Mapping[int, torch.Tensor]
    size: tuple[int, int]
    intrinsics: torch.Tensor
    source: FolderFrames | ClipFrames | None = None
    clip: ClipInfo | None = None
    sources: dict = dataclasses.field(default_factory=dict)
    auto_kernel: bool = dataclasses.field(init=False)  # kernel_size=auto (estimate_motion replaces it by a number)
    greys: Mapping[int, torch.Tensor] = dataclasses.field(init=False)  # float64 luminance: every search scores these

    def __post_init__(self) -> None:
        if self.source is None:
            self.source = FolderFrames(self.capture.images)
        self.auto_kernel = self.settings.get("kernel_size") == "auto"
        cache = getattr(self.images, "cache", None)
        self.greys = LazyFrames(lambda index: luminance(self.images[index]).double(), self.indices, cache)

    def stored(self, index: int, scale: float) -> torch.Tensor:
        """Frame ``index`` at ``scale`` as stored (not undistorted): RGB ``(1, 3, H, W)`` in [0, 1]."""
        return self.source.read(index, scale)

    def close(self) -> None:
        """Remove a clip's decoded frames (a folder's: nothing to do)."""
        self.source.close()


@dataclasses.dataclass
class MotionEstimate:
    """Result of :func:`estimate_motion`: the motion model of every frame the log covers."""

    time_offset: float
    offset: OffsetEstimate | None  # None: given
    gyro_scale: float
    scale_source: str
    kernel_scale: KernelScaleEstimate | None
    registration_scale: ScaleEstimate | None
    log: IMULog  # the rates with the gyro scale applied
    registration_log: IMULog
    kernel_size: int
    covered: list[int]
    skipped: list[dict]
    corrections: dict[int, MotionCorrection]
    refinement: dict | None
    seconds: dict[str, float]
    blur_fit: dict | None = None  # the offset search's: whether the log's blur fits the frames (None: offset given)
    scale_warning: str | None = None  # frames that move far from what the gyro scale predicts (registration_warning)

    def frame_model(self, frames, index: int) -> tuple[IMULog, object, float]:
        """Frame ``index``'s log, frame timing and offset with its correction applied."""
        log, timing = self.corrections[index].apply(self.log, frames)
        return log, timing, self.time_offset + self.corrections[index].offset


@dataclasses.dataclass
class DeblurredFrames:
    """Result of :func:`deblur_frames`: each frame's output and its (rectified) blurred source, working scale."""

    outputs: MutableMapping[int, torch.Tensor]  # a clip's: SpilledFrames, in files
    sources: MutableMapping[int, torch.Tensor]
    per_frame: list[dict]
    output_size: list[int]

    def results_of(self, images: Mapping, *indices: int) -> tuple[dict, dict]:
        """``(outputs, sources)`` of ``indices``; a frame without results (a clip's passed-through
        frame, whose output and source are its image) gives ``images[index]`` for both."""
        outputs = {i: self.outputs[i] if i in self.outputs else images[i] for i in indices}
        return outputs, {i: self.sources[i] if i in self.sources else images[i] for i in indices}

    def close(self) -> None:
        """Remove the files a clip's results were kept in."""
        for held in (self.outputs, self.sources):
            if isinstance(held, SpilledFrames):
                held.close()


def _load_input(request: DeblurRequest, calibration: Calibration) -> tuple[Capture, str | None, object]:
    # A capture folder, a video clip (imuedge.real.footage), or one photo with imu_log=<file>,
    # frame_start_s= and exposure_s=. Also returns the log's own axis mapping (a .gcsv header's
    # orientation, a clip's telemetry), used when the calibration gives none; a .gcsv's
    # frame_readout_time likewise stands in for readout_s. The third value is the Clip, or None.
    source, direction = request.input, calibration.readout_direction
    if not source.is_file():
        capture = load_capture(source, calibration.readout_s, direction, request.imu_units)
        return capture, None, None
    if is_clip(source):
        if request.frame_start_s is not None:
            raise ValueError(
                f"frame_start_s= is for a photo; the frames of input={source} are timed by their "
                "timestamps (give time_offset= to shift them against the gyro)"
            )
        clip = load_clip(
            source, calibration.readout_s, direction, request.imu_log, request.imu_units, request.exposure_s
        )
        return clip.capture, clip.axes, clip
    given = {"imu_log": request.imu_log, "frame_start_s": request.frame_start_s, "exposure_s": request.exposure_s}
    missing = [key for key, value in given.items() if value is None]
    if missing:
        raise ValueError(f"input={source} is a photo: it needs {', '.join(f'{k}=' for k in missing)} as well")
    log, facts = read_log_file(request.imu_log, request.imu_units)
    readout = calibration.readout_s if calibration.readout_s is not None else facts.readout_s
    photo = load_photo(source, log, float(request.frame_start_s), float(request.exposure_s), readout or 0.0, direction)
    return photo, facts.axes, None


def resolve_settings(request: DeblurRequest, calibration: Calibration) -> dict:
    """The run's :data:`DEBLUR_SETTINGS`: the command line's, else the calibration file's, else the default."""
    settings = {}
    for key, default in DEBLUR_SETTINGS.items():
        given = request.tuning.get(key)
        value = given if given is not None else calibration.deblur.get(key, default)
        settings[key] = OmegaConf.to_container(value) if OmegaConf.is_config(value) else value
    check_deblur_settings(settings, f"{request.calibration} / command line")
    settings["grid"] = [int(v) for v in settings["grid"]]
    return settings


def load_frames(request: DeblurRequest) -> LoadedFrames:
    """Step 1: the capture, its calibration and settings, and the asked-for frames at the working scale.

    A clip's asked-for frames are decoded once here (:class:`imuedge.real.video.DecodedFrames`,
    removed by :meth:`LoadedFrames.close`); a folder's are read and kept.
    """
    calibration = Calibration.from_yaml(request.calibration)
    capture, log_axes, clip = _load_input(request, calibration)
    axes = calibration.axes if calibration.axes is not None else (log_axes or "XYZ")
    axes_source = "calibration" if calibration.axes is not None else ("log" if log_axes else "default")
    settings = resolve_settings(request, calibration)
    indices = select_frames(request.frames, len(capture.frames), f"input={request.input}")
    scale = float(settings["scale"])
    if clip is None:
        # Every photo decoded once, now, and kept: a damaged one, or one of another resolution, fails
        # before the searches.
        source = FolderFrames(capture.images)
        frames = read_frames({index: capture.images[index] for index in indices}, scale)
        images = {index: calibration.undistort(frame) for index, frame in frames.items()}
    else:
        source = ClipFrames(DecodedFrames(clip.info, indices, f"input={request.input}"))
        images = LazyFrames(lambda index: calibration.undistort(source.read(index, scale)), indices, CLIP_FRAME_CACHE)
    size = tuple(images[indices[0]].shape[-2:])
    loaded = LoadedFrames(
        calibration,
        capture,
        remap_axes(capture.imu, axes),
        axes,
        axes_source,
        settings,
        indices,
        images,
        size,
        calibration.intrinsics(size),
        source,
        None if clip is None else clip.info,
        {} if clip is None else clip.sources,
    )
    _check_plausible(loaded, request)
    return loaded


def _check_plausible(loaded: LoadedFrames, request: DeblurRequest) -> None:
    # Before any search: the frames reach the log at an offset the run may try (widen=3 as
    # estimate_time_offset's), and the blur the log predicts at the offset it starts from fits the frames.
    settings = loaded.settings
    low, high = (float(v) for v in settings["offset_search"])
    reach = (low - 3 * (high - low), high + 3 * (high - low))
    start = float(np.mean(settings["offset_search"])) if settings["offset_prior"] is None else settings["offset_prior"]
    if request.time_offset is not None:
        reach, start = (request.time_offset, request.time_offset), request.time_offset
    check_clocks(loaded.capture, loaded.sensor_log, loaded.indices, loaded.size, reach)
    scale = _given_scale(loaded, request) or 1.0
    log = scale_rates(loaded.sensor_log, scale)
    check_predicted_blur(log, loaded.capture, loaded.indices, loaded.intrinsics, loaded.size, float(start))


def frames_in_log(
    capture: Capture, log, indices, size: tuple[int, int], time_offset: float
) -> tuple[list[int], list[dict]]:
    """Which of ``indices`` the IMU log covers at ``time_offset`` (frames of ``size``), and the others
    as ``{"frame", "file", "reason"}``."""
    covered, skipped = [], []
    for index in indices:
        try:
            check_coverage(log, exposure_window(capture.frames, index, None, capture.frames.lines(size), time_offset))
            covered.append(index)
        except CoverageError as error:
            skipped.append({"frame": index, "file": capture.images[index].name, "reason": str(error)})
    return covered, skipped


def describe_offset(report: dict) -> str:
    """The time offset of a report in words: its interval, or why it is not observable."""
    text = f"{report['time_offset_s'] * 1000:.1f} ms"
    if report.get("time_offset_interval_s") is None:
        return text + f" ({report['time_offset_source']})"
    low, high = (1000 * value for value in report["time_offset_interval_s"])
    interval = f"interval [{low:.1f}, {high:.1f}] ms"
    if report["time_offset_observable"]:
        return f"{text} ({interval})"
    if "time_offset_best_s" not in report:  # a report from before the prior was kept: its offset is the best
        return f"not observable, {report['time_offset_reason']}: best {text} ({interval})"
    best = 1000 * report["time_offset_best_s"]
    return (
        f"not observable, {report['time_offset_reason']}: the prior {text} is used "
        f"(the flat curve's best {best:.1f} ms, {interval})"
    )


def searched_frames(indices: list[int], limit: int) -> list[int]:
    """The frames the searches score (``search_frames``): ``indices``, or ``limit`` of them spread evenly (0: all).

    Examples:
        >>> searched_frames(list(range(100)), 5), searched_frames([3, 4, 5], 5), searched_frames([1, 2], 0)
        ([0, 25, 50, 74, 99], [3, 4, 5], [1, 2])
    """
    if not limit or len(indices) <= limit:
        return list(indices)
    picks = np.round(np.linspace(0, len(indices) - 1, int(limit))).astype(int)
    return [indices[pick] for pick in dict.fromkeys(picks.tolist())]


def _kernel_support(loaded: LoadedFrames, request: DeblurRequest) -> int:
    # kernel_size=auto: the blurs the run models, at the largest gyro scale it may try, over the
    # offsets it searches first (a widened search skips blurs that do not fit), on the searched
    # frames (the others are fitted at the offset found: _covering_support). Fills in the
    # settings' auto kernel support and offset tiles.
    settings = loaded.settings
    given = "kernel_size" if settings["kernel_size"] != "auto" else "the blur the log predicts needs a kernel"
    if settings["kernel_size"] == "auto":
        scale_auto = request.gyro_scale == "auto"
        largest = max(KERNEL_SCALES) if scale_auto else _given_scale(loaded, request)
        offsets = np.linspace(*settings["offset_search"], 15) if request.time_offset is None else [request.time_offset]
        settings["kernel_size"] = fitting_kernel_size(
            scale_rates(loaded.sensor_log, largest),
            loaded.capture.frames,
            searched_frames(loaded.indices, int(settings["search_frames"])),
            loaded.intrinsics,
            loaded.size,
            tuple(settings["grid"]),
            offsets,
        )
    kernel_size, side = int(settings["kernel_size"]), min(loaded.size)
    if kernel_size > side:  # no tile of the frame could hold such a blur
        height, width = loaded.size
        raise ValueError(
            f"{given} of {kernel_size} px at the working scale, larger than the {width}x{height} px frames: a blur "
            "that long is no camera shake; check fx/fy and image_size in the calibration, the gyroscope's unit "
            "and the exposure (or lower kernel_size)"
        )
    if settings["offset_tile_size"] == "auto":  # a tile of the frame, that holds the kernel
        settings["offset_tile_size"] = min(max(128, 32 * math.ceil(kernel_size / 32)), side)
    check_int("offset_tile_size", settings["offset_tile_size"], kernel_size)
    return kernel_size


def _covering_support(loaded: LoadedFrames, log: IMULog, offset: float, covered: list[int], kernel_size: int) -> int:
    # kernel_size=auto was fitted on the searched frames; every covered frame is deblurred: the
    # support grows to the longest blur of the others at the offset found (tiles to hold it).
    settings = loaded.settings
    searched = set(searched_frames(loaded.indices, int(settings["search_frames"])))
    others = [index for index in covered if index not in searched]
    if not loaded.auto_kernel or not others:
        return kernel_size
    grid = tuple(settings["grid"])
    fitted = fitting_kernel_size(log, loaded.capture.frames, others, loaded.intrinsics, loaded.size, grid, [offset])
    if fitted > kernel_size:
        kernel_size = settings["kernel_size"] = fitted
        settings["offset_tile_size"] = max(int(settings["offset_tile_size"]), 32 * math.ceil(kernel_size / 32))
    return kernel_size


def _given_scale(loaded: LoadedFrames, request: DeblurRequest) -> float | None:
    if request.gyro_scale is None:
        return loaded.calibration.gyro_scale
    return None if request.gyro_scale == "auto" else float(request.gyro_scale)


def _scale_and_offset(loaded: LoadedFrames, request: DeblurRequest, kernel_size: int, seconds: dict):
    # gyro_scale=auto: two factors on the rates, kept apart. The one that registers consecutive
    # frames best (their motion) is reported and registers pairs that ECC cannot; the one whose
    # kernels explain the blur best drives the kernels and the offset. The two are searched in
    # turn: the kernel scale at the given offset (or the middle of the search), the offset at that
    # scale, then the kernel scale again at the offset found.
    settings, frames = loaded.settings, loaded.capture.frames
    searched = searched_frames(loaded.indices, int(settings["search_frames"]))
    greys = [loaded.greys[index] for index in searched]
    tiles = {
        "grid": tuple(settings["grid"]),
        "tile_size": int(settings["offset_tile_size"]),
        "kernel_size": kernel_size,
    }
    probe = request.time_offset if request.time_offset is not None else float(np.mean(settings["offset_search"]))

    def kernel_scale(at_offset: float) -> KernelScaleEstimate:
        return estimate_kernel_scale(
            greys, loaded.sensor_log, frames, loaded.intrinsics, at_offset, indices=searched, **tiles
        )

    started = time.perf_counter()
    gyro_scale, registration, kernel = _given_scale(loaded, request), None, None
    source = "given" if request.gyro_scale not in (None, "auto") else "calibration"
    if request.gyro_scale == "auto":
        covered = frames_in_log(loaded.capture, loaded.sensor_log, searched, loaded.size, probe)[0]
        paired = _with_successors(loaded, covered)
        if registrable_pairs(paired, loaded.size, loaded.sensor_log, frames, probe):
            registration = estimate_gyro_scale(paired, loaded.sensor_log, frames, loaded.intrinsics, probe)
        unfit = _kernel_scale_unfit(loaded, covered, tiles["tile_size"])
        kernel = _not_estimated(loaded, unfit) if unfit else kernel_scale(probe)
        gyro_scale, source = _scale_choice(kernel, loaded.calibration.gyro_scale, registration)
    seconds["gyro_scale"] = time.perf_counter() - started
    started, offset_estimate = time.perf_counter(), None
    offset = request.time_offset
    if offset is None:
        offset_estimate = estimate_time_offset(
            greys,
            scale_rates(loaded.sensor_log, gyro_scale),
            frames,
            loaded.intrinsics,
            indices=searched,
            search=tuple(settings["offset_search"]),
            step=float(settings["offset_step"]),
            prior=settings["offset_prior"],
            **tiles,
        )
        offset = offset_estimate.time_offset
    seconds["time_offset"] = time.perf_counter() - started
    if kernel is not None and kernel.scales and offset_estimate is not None:
        started = time.perf_counter()
        kernel = kernel_scale(offset)
        gyro_scale, source = _scale_choice(kernel, loaded.calibration.gyro_scale, registration)
        seconds["gyro_scale"] += time.perf_counter() - started
    return offset, offset_estimate, gyro_scale, source, kernel, registration


def _with_successors(loaded: LoadedFrames, indices) -> dict[int, torch.Tensor]:
    # The frames `indices` and the ones after them: the consecutive pairs a registration scores.
    return {index: loaded.images[index] for a in indices for index in (a, a + 1) if index in loaded.images}


def _kernel_scale_unfit(loaded: LoadedFrames, covered: list[int], tile_size: int) -> str:
    # Why the frames cannot measure the kernel scale ("" when they can): gyro_scale=auto is the
    # default, so a single small photo or a capture outside the log keeps the calibration's.
    height, width = loaded.size
    if not covered:
        return "no frame lies inside the IMU log at the offset searched first"
    if tile_size > min(height, width):
        return f"the frames ({height} x {width} px at the working scale) are smaller than its tiles ({tile_size} px)"
    return ""


def _not_estimated(loaded: LoadedFrames, reason: str) -> KernelScaleEstimate:
    prior = loaded.calibration.gyro_scale
    return KernelScaleEstimate(prior, (prior, prior), False, f"not measured: {reason}", (), ())


#: gyro_scale=auto's source where neither the blur nor the frames' motion pinned the scale down.
CALIBRATION_FALLBACK = "calibration (the frames' estimate is not observable)"


def _scale_choice(kernel: KernelScaleEstimate, prior: float, registration: ScaleEstimate | None) -> tuple[float, str]:
    # The gyro scale used and why. The blur's own curve first (it drives the kernels); where it
    # does not pin the scale down, the motion between consecutive frames does when it can and the
    # blur does not rule it out (on the real MARS burst the blur's curve is flat over [0.93, 1.63]
    # while the frames register at 1.196 +- 0.034, and the door handles come out single); else
    # the calibration's, as an offset keeps its prior.
    if kernel.observable:
        return kernel.gyro_scale, "estimated"
    unpinned = "registration not run" if registration is None else registration_unpinned(registration)
    low, high = kernel.interval if kernel.scales else (-math.inf, math.inf)
    # A correction, not a replacement: frames that move far from the prediction say more of the
    # footage (stabilised in the camera: the GoPro clip registers at 0.4) than of the kernels.
    if not unpinned and low <= registration.gyro_scale <= high and not registration_warning(registration, prior):
        return registration.gyro_scale, "registration (the blur's estimate is not observable; the frames' motion is)"
    return prior, CALIBRATION_FALLBACK


def _refine(loaded: LoadedFrames, log: IMULog, offset: float, covered: list[int], kernel_size: int):
    # refine: the offset, gyro scale, bias, exposure and readout checked against the frames' blur
    # (imuedge.real.refine), on the covered frames among the searched ones (the others get the
    # burst's correction). Returns each frame's correction, the report's entry and the kernel
    # support the corrected blurs need.
    settings = loaded.settings
    corrections = {index: MotionCorrection() for index in covered}
    if settings["refine"] == "none":
        return corrections, None, kernel_size
    support, tile = search_support(kernel_size, int(settings["offset_tile_size"]), loaded.size)
    searched = set(searched_frames(loaded.indices, int(settings["search_frames"])))
    scored = [index for index in covered if index in searched] or searched_frames(covered, len(searched))
    burst, own = refine_burst(
        [loaded.greys[index] for index in scored],
        log,
        loaded.capture.frames,
        loaded.intrinsics,
        offset,
        scored,
        settings["refine"] == "frame",
        grid=tuple(settings["grid"]),
        kernel_size=support,
        tile_size=tile,
        **_criterion_settings(settings["refine_criterion"]),
    )
    corrections = {index: own[index].correction if index in own else burst.correction for index in covered}
    # A correction that lengthens the blur needs a larger support (and tiles that hold it).
    needed_size = max(
        fitting_kernel_size(
            *corrections[index].apply(log, loaded.capture.frames),
            [index],
            loaded.intrinsics,
            loaded.size,
            tuple(settings["grid"]),
            [offset + corrections[index].offset],
        )
        for index in covered
    )
    if needed_size > kernel_size:
        kernel_size = settings["kernel_size"] = needed_size
        settings["offset_tile_size"] = max(int(settings["offset_tile_size"]), 32 * math.ceil(kernel_size / 32))
    report = {
        "mode": settings["refine"],
        "criterion": settings["refine_criterion"],
        "burst": burst.as_dict(),
        "needed": needed(burst),
        "per_frame": [own[index].as_dict() for index in covered if index in own],
    }
    return corrections, report, kernel_size


def _criterion_settings(criterion: str) -> dict:
    # The echoes deblur every frame at every candidate: only the gyro scale, in one pass (the
    # exposure trades against it along a straight blur, the offset keeps its prior).
    if criterion == "echoes":
        return {"criterion": "echoes", "parameters": ("scale",), "rounds": 1}
    return {"criterion": criterion}


#: Report entries :func:`imuedge.io.significant` leaves unrounded: a clip's frame timestamps.
REPORT_EXACT = ("time_s",)


def _check_axes(loaded: LoadedFrames, request: DeblurRequest, kernel_size: int) -> None:
    # Before any search: a reversed axis mirrors every kernel about it, and every search after
    # it fits the wrong blur. Scored at the given offset, else the prior or the search's centre.
    settings = loaded.settings
    offset = request.time_offset
    if offset is None:
        prior = settings["offset_prior"]
        offset = float(prior) if prior is not None else float(np.mean(settings["offset_search"]))
    searched = searched_frames(loaded.indices, int(settings["search_frames"]))
    paired = _with_successors(loaded, searched)
    scale = request.gyro_scale if isinstance(request.gyro_scale, (int, float)) else loaded.calibration.gyro_scale
    log = scale_rates(loaded.sensor_log, float(scale))
    check = check_axes_against_frames(paired, log, loaded.capture.frames, loaded.intrinsics, offset)
    blur = None
    if check is not None and not check.better and check.best > check.given - 0.01 and check.best >= 0.5:
        # Frames that register (NCC >= 0.5), alike under both mappings (a small turn about the axes
        # they differ in): the frames' blur decides between them, tile by tile.
        blur = _blur_preference(loaded, log, np.asarray(check.change), searched, offset, kernel_size)
    check_axes(check, loaded.axes, loaded.axes_source, blur)


def _blur_preference(loaded, log, change, searched, offset, kernel_size) -> tuple[float, float, int, bool]:
    # (mean consistency of the tiles as given, with the axes changed, tiles scored by both, whether
    # the change explains the blur better by over 2 paired standard errors and 0.01).
    settings, greys = loaded.settings, [loaded.greys[index] for index in searched]
    tile_size = min(int(settings["offset_tile_size"]), *loaded.size)
    if tile_size < kernel_size:  # frames too small for tiles that hold the blur: no evidence
        return 0.0, 0.0, 0, False
    tiles = {"grid": tuple(settings["grid"]), "tile_size": tile_size, "kernel_size": kernel_size}
    changed = IMULog(log.time, log.gyro @ change.T, None, log.source)
    logs = (log, changed)
    scores, scored = tile_blur_consistency(
        greys, logs, loaded.capture.frames, loaded.intrinsics, offset, searched, **tiles
    )
    (given, other), both = scores.T, scored.all(axis=1)
    if both.sum() < 4:
        return 0.0, 0.0, int(both.sum()), False
    gain = other[both] - given[both]
    spread = gain.std(ddof=1) / np.sqrt(gain.size)
    # Only a blur the changed kernels explain (by 0.05, blur_fit's margin over no blur) is evidence.
    better = gain.mean() > max(2 * spread, 0.01) and other[both].mean() >= 0.05
    return float(given[both].mean()), float(other[both].mean()), int(both.sum()), bool(better)


def estimate_motion(loaded: LoadedFrames, request: DeblurRequest) -> MotionEstimate:
    """Step 2: the time offset and gyro scale (estimated or given), the frames the log covers, the refinement.

    Prints each skipped frame with its reason; ``ValueError`` when the log covers none.
    """
    seconds: dict[str, float] = {}
    kernel_size = _kernel_support(loaded, request)
    if loaded.settings["check_axes"]:
        _check_axes(loaded, request, kernel_size)
    scale_and_offset = _scale_and_offset(loaded, request, kernel_size, seconds)
    offset, offset_estimate, gyro_scale, source, kernel, registration = scale_and_offset
    fit = None
    if offset_estimate is not None:
        log, grid = scale_rates(loaded.sensor_log, gyro_scale), tuple(loaded.settings["grid"])
        blurs = predicted_blurs(
            log, loaded.capture.frames, offset_estimate.frames, loaded.intrinsics, loaded.size, grid, offset
        )
        fit = blur_fit(offset_estimate.best_score, "the offset search's best score", max(blurs.values(), default=None))
    if fit and fit["warning"]:
        print(fit["warning"])
    scale_warning = "" if registration is None else registration_warning(registration, gyro_scale)
    stabilised = loaded.sources.get("stabilisation")
    if scale_warning and stabilised:  # expected: the camera moved its frames after capture
        print(
            f"the clip was stabilised in the camera ({stabilised!r}): its frames move "
            f"{registration.gyro_scale:.2f}x what the gyro predicts between frames, as expected; "
            "the blur inside each frame is the gyro's"
        )
        scale_warning = ""
    if scale_warning:
        print(scale_warning)
    log = scale_rates(loaded.sensor_log, gyro_scale)
    registration_log = scale_rates(loaded.sensor_log, registration.gyro_scale) if registration else log
    covered, skipped = frames_in_log(loaded.capture, log, loaded.indices, loaded.size, offset)
    for entry in skipped:
        print(f"skipped frame {entry['frame']} ({entry['file']}): {entry['reason']}")
    if not covered:
        first = skipped[0]
        raise ValueError(
            f"no frame of {request.input} can be deblurred at time_offset={offset:.4f} s: {len(skipped)} skipped, "
            f"frame {first['frame']} ({first['file']}): {first['reason']}"
        )
    kernel_size = _covering_support(loaded, log, offset, covered, kernel_size)
    started = time.perf_counter()
    corrections, refinement, kernel_size = _refine(loaded, log, offset, covered, kernel_size)
    seconds["refine"] = time.perf_counter() - started
    return MotionEstimate(
        offset,
        offset_estimate,
        gyro_scale,
        source,
        kernel,
        registration,
        log,
        registration_log,
        kernel_size,
        covered,
        skipped,
        corrections,
        refinement,
        seconds,
        fit,
        scale_warning or None,
    )


#: How each training-free method's weight follows the resolution it deconvolves at: (option, its
#: default, the power of the working scale it is multiplied by). A frame brought down by ``s``
#: averages its noise, so at the photo's own size the noise variance per pixel is ``1 / s²`` times
#: the working scale's, and a weight on the data (HL's ``lam``) goes down by ``s²``, one on the prior
#: (Wiener's ``nsr``, the f-step's ``lam``) up. Measured on the full-size SHIELD twin (frame 3, exact
#: kernels, HL at the photo's size): lam 2000 / 500 / 125 / 60 / 30 gave 16.0 / 18.9 / 20.2 / 20.4 /
#: 20.3 dB against the blurred frame's 17.1; the rule's 125 (2000 × 0.25²) is on the plateau.
NATIVE_WEIGHTS = {"hl": ("lam", 2e3, 2), "wiener": ("nsr", 1e-2, -2), "fstep": ("lam", 0.5, -2)}


def native_options(method: str, options: Mapping, scale: float) -> dict:
    """``options`` of a training-free method for deconvolving at ``1 / scale`` × the working resolution.

    Examples:
        >>> native_options("hl", {}, 0.25), native_options("wiener", {"nsr": 0.02}, 0.5)
        ({'lam': 125.0}, {'nsr': 0.08})
    """
    if method not in NATIVE_WEIGHTS:
        return dict(options)
    name, default, power = NATIVE_WEIGHTS[method]
    return {**options, name: float(options.get(name, default)) * scale**power}


def site_restorers(request: DeblurRequest, kernel_size: int, scale: float, site: str) -> dict:
    """The restorers of each size a frame is deconvolved at (:func:`deconvolution_site`): ``working``
    always (the panel's frame and scores), ``native`` with the photo-size weights, ``bands`` (its
    fine band) with the working ones and fast FFT sizes (``fast_fft``: it only gives the fine band)."""
    restorers = {"working": make_restorers(request, kernel_size)}
    if site == "native":
        restorers["native"] = make_restorers(request, kernel_size, scale)
    if site == "bands":
        # Its luminance only: the colour differences are the working scale's (coarse_and_fine).
        restore = make_restorers(dataclasses.replace(request, fast_fft=True), kernel_size)[0]
        restorers["bands"] = (restore, make_restorer("blurred"))
    return restorers


def make_restorers(request: DeblurRequest, kernel_size: int, scale: float = 1.0):
    """The method's restorer for kernels up to ``kernel_size``, and the chroma's (a Wiener filter; blurred: none).

    ``scale`` < 1: for deconvolving at ``1 / scale`` × the working resolution (:func:`native_options`).
    """
    restore = make_restorer(
        request.method,
        native_options(request.method, request.options, scale),
        request.checkpoint,
        max_kernel=kernel_size,
        fast_fft=request.fast_fft,
        fuse_batch_norm=True,
    )
    if request.method == "blurred":
        return restore, restore
    chroma = native_options("wiener", {"nsr": float(request.chroma_nsr)}, scale)
    return restore, make_restorer("wiener", chroma, fast_fft=request.fast_fft)


def _deblur_one(loaded: LoadedFrames, motion: MotionEstimate, request: DeblurRequest, index: int, restorers, writers):
    # One frame: deblurred at the working scale, its outputs written; returns (output, source, its report row).
    settings, frames = loaded.settings, loaded.capture.frames
    frame_log, frame_times, frame_offset = motion.frame_model(frames, index)
    image = loaded.images[index]
    grid = tuple(settings["grid"])
    # The blur the log predicts at the photo's own size: under about a pixel there is none to remove.
    lengths = blur_lengths(frame_log, frame_times, index, loaded.intrinsics, loaded.size, grid, frame_offset)
    blur_px = float(lengths.max()) / float(settings["scale"])
    if blur_px < float(settings["passthrough_px"]):
        return _pass_through(loaded, request, index, writers, blur_px)
    model = (frame_log, frame_times, index, frame_offset)
    site = deconvolution_site(request.method, settings, motion.kernel_size)
    started = time.perf_counter()
    # The working scale's kernels and source always: the panel draws them and the scores use them.
    needs_photo = site != "working" or (request.output_size == "native" and float(settings["scale"]) != 1)
    stored = loaded.stored(index, 1) if needs_photo or settings["clipped_data"] == "bound" else None
    clipped = _clipped_share(loaded, stored)
    fit_working, fit_photo, fitted = _kernel_fitters(settings, restorers["working"][0])
    kernels, source, deblurred = _restore(
        image,
        loaded.intrinsics,
        motion.kernel_size,
        model,
        settings,
        restorers["working"],
        deblur=site != "native",
        clipped=None if clipped is None else clipped(tuple(image.shape[-2:])),
        kernel_fit=fit_working,
    )
    written = deblurred
    if needs_photo:
        photo = (stored, clipped)
        written, deblurred = _at_photo_size(
            loaded, request, model, restorers, source, deblurred, site, photo, fit_photo
        )
    seconds = time.perf_counter() - started
    row = {
        "frame": index,
        "file": loaded.capture.images[index].name,
        "kernel_extent_px": kernel_extent(kernels),
        "deblur_s": round(seconds, 2),
        "threads": torch.get_num_threads(),
        **_frame_scores(source, deblurred, kernels, request.method, settings, motion.kernel_size),
        "clipped_fraction": round(float((image >= CLIPPED).any(1).float().mean()), 4),
        "predicted_blur_px": round(blur_px, 2),
        "passed_through": False,
        **_kernel_fit_row(fitted),
    }
    if row["worse_than_input"]:
        print(
            f"frame {index} ({row['file']}): its output repeats its edges more than the blurred frame "
            f"(echoes {row['echoes'][request.method]:.0f} > {row['echoes']['blurred']:.0f}): "
            + ("the blurred frame is kept (fallback=blurred)" if settings["fallback"] == "blurred" else "worse?")
        )
        if settings["fallback"] == "blurred":
            row["fallback"] = "blurred"
            written = loaded.stored(index, 1) if request.output_size == "native" else image
            deblurred = source
    _write_frame(loaded, index, written, deblurred, kernels, writers)
    return deblurred, source, row, list(written.shape[-2:])


def _kernel_fitters(settings: Mapping, restore):
    # kernel_fit=image: (the working scale's kernels refitted to the frame, the photo size's gyro
    # kernels carrying that change, the record of both); (None, None, {}) otherwise.
    if settings["kernel_fit"] != "image":
        return None, None, {}
    record = {}

    def at_working(kernels: torch.Tensor, source: torch.Tensor) -> torch.Tensor:
        record["gyro"] = kernels
        prior = float(settings["kernel_fit_prior"])
        record["fitted"] = fit_frame_kernels(source, kernels, restore, prior_weight=prior).to(kernels.dtype)
        return record["fitted"]

    def at_photo(kernels: torch.Tensor, source: torch.Tensor) -> torch.Tensor:
        return carry_kernel_fit(kernels, record["gyro"], record["fitted"], 1 / float(settings["scale"]))

    return at_working, at_photo, record


def _kernel_fit_row(record: Mapping) -> dict:
    # How far the fit moved the frame's tile kernels from the gyro's: the tiles that took the fitted
    # kernel (it echoed less), and the kernels' NCC to the gyro's over all tiles, lowest and median.
    if not record:
        return {}
    gyro, fitted = (record[key].reshape(-1, 1, *record[key].shape[-2:]).double() for key in ("gyro", "fitted"))
    ncc = kernel_ncc(fitted, gyro)
    taken = int(((fitted - gyro).abs().flatten(1).amax(1) > 1e-6).sum())  # float32 round trips aside
    fit = {"tiles": len(ncc), "tiles_fitted": taken, "ncc_min": float(ncc.min()), "ncc_median": float(ncc.median())}
    return {"kernel_fit": {key: round(value, 3) for key, value in fit.items()}}


def _at_photo_size(
    loaded: LoadedFrames, request: DeblurRequest, model, restorers, source, deblurred, site, photo, carry=None
):
    # The output at the photo's own size, and the working-scale frame the scores and edges use;
    # `photo`: the stored frame and its clipped share (_clipped_share). native: deconvolved there
    # (kernels drawn at that size, every pixel's detail restored), the working frame the output
    # brought down; working: the working scale's correction added to the photo; bands: the working
    # output's coarse band and the photo-size deconvolution's fine band. `carry`: the kernel fit's
    # change brought to the photo's size (_kernel_fitters).
    log, timing, index, offset = model
    settings, (stored, clipped) = loaded.settings, photo
    stored = loaded.calibration.undistort(stored)
    size = tuple(stored.shape[-2:])
    intrinsics = loaded.calibration.intrinsics(size)
    if site != "working":
        support = fitting_kernel_size(log, timing, [index], intrinsics, size, tuple(settings["grid"]), [offset])
        share = None if clipped is None else clipped(size)
        scale = 1 / float(settings["scale"])
        # bands: mirrored past the frame's edges (its fine band would carry the repeated edge pixels' lines).
        padding = "reflection" if site == "bands" else "border"
        native = _restore(
            stored, intrinsics, support, model, settings, restorers[site], scale, True, share, padding, carry
        )[2]
        if site == "native":
            deblurred = _working(native, loaded)
            return (native if request.output_size == "native" else deblurred), deblurred
    if settings["rectify"]:  # the photo shown: mirrored past its edges (no lines of edge pixels)
        stored = rectified_frame(stored, log, timing, index, intrinsics, offset, "reflection")
    written = at_native_size(deblurred, source, stored)
    if site == "bands":
        written = coarse_and_fine(written, native, 1 / float(settings["scale"]))
        deblurred = _working(written, loaded)
    return (written if request.output_size == "native" else deblurred), deblurred


def _working(photo: torch.Tensor, loaded: LoadedFrames) -> torch.Tensor:
    # A photo-size output brought down to the working size (the scores and edges).
    return F.interpolate(photo, size=loaded.size, mode="area")


def _frame_scores(source, deblurred, kernels, method: str, settings: Mapping, kernel_size: int) -> dict:
    # At the working scale: how much of the gyro kernels' signature each frame still holds
    # (residual blur, 0: none), and how much of its edges it repeats (echoes: blur, ghosts and
    # ringing; lower is sharper, the same reach for both), the output flagged where it has more.
    tile_size = min(int(settings["offset_tile_size"]), *source.shape[-2:])
    frames = (("blurred", luminance(source).double()), (method, luminance(deblurred).double()))
    residual = {name: float(residual_blur(frame, kernels, tile_size).mean()) for name, frame in frames}
    echoes = {name: round(float(tile_echoes(frame, max(4, kernel_size // 2)).mean()), 1) for name, frame in frames}
    worse = method != "blurred" and echoes[method] > echoes["blurred"]
    return {"residual_blur": residual, "echoes": echoes, "worse_than_input": worse}


def deconvolution_site(method: str, settings: Mapping, kernel_size: int) -> str:
    """Where frames are deconvolved (``deconvolve_at``): ``working``, ``native`` or ``bands``.

    ``bands``: at both, the working scale's output for the coarse band and the photo's size (with
    the working weights: its kernel null space lies in the coarse band, which it does not give) for
    the fine one (:func:`imuedge.real.outputs.coarse_and_fine`); a network keeps the working scale.
    ``native`` / ``working`` as said; ``auto``: native for a training-free method whose blur at the
    photo's size (``kernel_size``, the working support, / ``scale``) fits ``native_max_kernel``. A
    network keeps the working scale, where its kernels were trained; a longer blur too: on the
    full-size SHIELD twin (supports of 340 px there) HL at the photo's size stayed below the working
    scale's correction at every weight tried, on the MARS twin (about 80 px) it gained more.
    """
    where = settings["deconvolve_at"]
    if float(settings["scale"]) == 1 or where == "working":
        return "working"
    if where in ("native", "bands"):
        return where if where == "native" or method in TRAINING_FREE_METHODS else "working"
    fits = kernel_size / float(settings["scale"]) <= int(settings["native_max_kernel"])
    return "native" if method in TRAINING_FREE_METHODS and fits else "working"


def _clipped_share(loaded: LoadedFrames, stored: torch.Tensor | None):
    # size -> the share of clipped pixels of the stored frame in each pixel of its undistorted frame
    # at that size (a pixel with any clipped pixel in it saw at least its value: a lower bound), or
    # None without any (or with clipped_data=exact).
    if loaded.settings["clipped_data"] != "bound" or stored is None:
        return None
    stored = clipped_mask(stored)
    if not bool(stored.any()):
        return None

    def share(size: tuple[int, int]) -> torch.Tensor:
        at_size = stored if tuple(stored.shape[-2:]) == size else F.interpolate(stored, size=size, mode="area")
        return loaded.calibration.undistort(at_size)

    return share


def _restore(
    image,
    intrinsics,
    kernel_size: int,
    model,
    settings: Mapping,
    restorers,
    scale=1,
    deblur=True,
    clipped=None,
    padding="border",
    kernel_fit=None,
):
    # One frame at the size of `image` (intrinsics to match): its tile kernels, the (rectified)
    # source and the deblurred frame (None without `deblur`), through `response`'s curve, with
    # clipped / flat regions kept (clipped_reach is in working pixels: x `scale` here). `clipped`:
    # the share of clipped stored pixels in each of image's (None: none, or clipped_data=exact).
    # `kernel_fit(kernels, decoded source) -> kernels`: the gyro's kernels replaced before the deblur.
    log, timing, index, offset = model
    rectify, response = bool(settings["rectify"]), settings["response"]
    size = tuple(image.shape[-2:])
    kernels = frame_kernels(log, timing, index, intrinsics, size, tuple(settings["grid"]), kernel_size, offset, rectify)
    # rectify: the rolling shutter's skew undone line by line first, so each tile's kernel holds
    # across the tile (it drifts with the skew otherwise) and tiles blend without ghosts.
    source = rectified_frame(image, log, timing, index, intrinsics, offset, padding) if rectify else image
    if kernel_fit is not None:
        kernels = kernel_fit(kernels, decode(source.float(), response))
    if not deblur:
        return kernels, source, None
    # float32 throughout: the network computes in it anyway, and float64 doubled the chroma Wiener's
    # FFTs (the frames move by float32 rounding, under an 8-bit step). Through `response`'s curve
    # (default linear: the stored values), the outputs and every score on encoded values.
    # Clipped pixels: a lower bound of their light in HL's data term (clipped_data=bound).
    if clipped is not None:
        clipped = rectified_frame(clipped, log, timing, index, intrinsics, offset, padding) if rectify else clipped
        clipped = clipped > 0.01
    deblurred = encode(deblur_frame(decode(source.float(), response), kernels, *restorers, clipped=clipped), response)
    deblurred = keep_clipped(deblurred, source.float(), round(int(settings["clipped_reach"]) * scale))
    deblurred = keep_flat(deblurred, source.float(), float(settings["flat_keep"]))
    return kernels, source, deblurred


def _pass_through(loaded: LoadedFrames, request: DeblurRequest, index: int, writers, blur_px: float):
    # A frame whose predicted blur is under `passthrough_px`: written as it was stored (no
    # undistortion, no rectification, no deconvolution), said so in the console and the report (a
    # clip's hundreds of frames: in the report and the summary's count, the progress bar unbroken).
    image, name = loaded.images[index], loaded.capture.images[index].name
    if loaded.clip is None:
        print(
            f"frame {index} ({name}): predicted blur {blur_px:.2f} px < passthrough_px="
            f"{loaded.settings['passthrough_px']:g}: passed through"
        )
    stored = loaded.stored(index, 1 if request.output_size == "native" else loaded.settings["scale"])
    kernels = torch.zeros(*loaded.settings["grid"], 1, 3, 3, dtype=torch.float64)
    kernels[..., 1, 1] = 1.0  # the panel draws a point: no blur
    # A clip's passed-through frame: its output only. Its edges and panel would be the input's, and
    # Canny takes seconds a frame (kornia's hysteresis) where nothing else is done to it.
    _write_frame(loaded, index, stored, image, kernels, writers, details=loaded.clip is None)
    row = {
        "frame": index,
        "file": name,
        "predicted_blur_px": round(blur_px, 2),
        "passed_through": True,
        "clipped_fraction": round(float((image >= CLIPPED).any(1).float().mean()), 4),
    }
    return image, image, row, list(stored.shape[-2:])


@dataclasses.dataclass
class _FrameWriters:
    # What each frame's outputs go through: the edge detector, the folder, and the video (out=<x>.mp4).
    head: CannyEdgeHead
    method: str
    folder: Path
    video: ClipWriter | None = None


def _write_frame(loaded: LoadedFrames, index: int, written, deblurred, kernels, writers: _FrameWriters, details=True):
    # The output, then (details) the edges of the working-scale frame (the panel's), brought to the
    # output size (Canny on the native-size output finds almost nothing, as the correction there is
    # a working-scale one), and the panel: all of a frame's files or none (a Ctrl-C on the way leaves
    # no frame without its edges or panel); a clip's frame goes into the video once they are written.
    out, stem, image = writers.folder, loaded.capture.images[index].stem, loaded.images[index]
    files = {} if writers.video is not None else {"_deblurred.png": rgb(written)}
    if details:
        files.update(_frame_details(loaded, image, written, deblurred, kernels, writers))
    write_images({out / f"{stem}{suffix}": array for suffix, array in files.items()})
    if writers.video is not None:  # the clip's frame, at its own timestamp
        writers.video.write(rgb(written), loaded.capture.images[index].pts)


def _frame_details(loaded: LoadedFrames, image, written, deblurred, kernels, writers: _FrameWriters) -> dict:
    probability, edges = writers.head.detect(luminance(deblurred))
    centres = tile_centres(*loaded.size, *loaded.settings["grid"]).numpy()  # where the panel draws each kernel
    drawn = kernels_on_photo(rgb(image), kernels[:, :, 0].float(), centres)
    columns = [
        ("blurred", rgb(image)),
        ("kernels", drawn),
        (f"deblurred ({writers.method})", rgb(deblurred)),
        ("edges", edges[0, 0].numpy()),
    ]
    return {
        "_edges.png": at_output_size(edges, written)[0, 0].numpy(),
        "_edge_probability.png": at_output_size(probability, written)[0, 0].numpy(),
        "_panel.jpg": panel(columns),
    }


def deblur_frames(loaded: LoadedFrames, motion: MotionEstimate, request: DeblurRequest) -> DeblurredFrames:
    """Step 3: every covered frame deblurred with its tile kernels, its outputs written into ``request.out``.

    Each frame gets ``<frame>_deblurred.png`` (at the photo's size with ``output_size=native``),
    ``_edges.png``, ``_edge_probability.png`` and ``_panel.jpg``. With ``request.threads`` set,
    torch's thread count follows the free cores, counted before every frame (:mod:`imuedge.threads`).
    """
    follower = ThreadFollower(request.threads, every=1)
    if request.overwrite:  # the earlier run's outputs go just before this run's first frame is written
        clear_earlier_outputs(output_folder(request.out))
    site = deconvolution_site(request.method, loaded.settings, motion.kernel_size)
    restorers = site_restorers(request, motion.kernel_size, float(loaded.settings["scale"]), site)
    writers = _FrameWriters(CannyEdgeHead(), request.method, output_folder(request.out), _video_writer(loaded, request))
    # A clip's results wait in files for the scores of consecutive frames; a folder's few in memory.
    bounded = loaded.clip is not None
    result = DeblurredFrames(*(SpilledFrames() if bounded else {} for _ in range(2)), [], list(loaded.size))
    try:
        for index in track(motion.covered, description=f"deblurring ({request.method})"):
            follower.tick()
            output, source, row, size = _deblur_one(loaded, motion, request, index, restorers, writers)
            if not (bounded and row["passed_through"]):  # a clip's passed-through frame: its image (results_of)
                result.outputs[index], result.sources[index] = output, source
            if loaded.clip is not None:
                frame = loaded.capture.images[index]
                row = {**row, "pts": frame.pts, "time_s": float(loaded.capture.frames.start[index])}
                row["exposure_s"] = float(loaded.capture.frames.exposure[index])
            result.per_frame.append(row)
            result.output_size = size
    except BaseException as error:
        # Ctrl-C: the frames so far make a complete video (the command says so); an error: none.
        if writers.video is not None:
            writers.video.close(keep=isinstance(error, KeyboardInterrupt))
        raise
    if writers.video is not None:
        writers.video.close()
    return result


def _video_writer(loaded: LoadedFrames, request: DeblurRequest) -> ClipWriter | None:
    # out=<name>.mp4: the frames into one video on the input clip's time base, each at its pts.
    if not writes_video(request.out):
        return None
    if loaded.clip is None:
        raise ValueError(f"out={request.out}: a video is written for a video input only; give a folder for PNG frames")
    return ClipWriter(request.out, loaded.clip.time_base, loaded.clip.rate, audio_from=loaded.clip.path)


def score_burst(
    loaded: LoadedFrames, motion: MotionEstimate, frames: DeblurredFrames, request: DeblurRequest
) -> list[dict]:
    """Step 4: each pair of consecutive frames compared, blurred and deblurred (``[]`` without ``consistency``).

    Per pair: :func:`imuedge.real.burst_consistency` of the blurred and of the deblurred frames under
    one registration (``images``: from the blurred frames; a pair ECC cannot register falls back
    to the gyro, printed and recorded), and each one's next-frame prediction
    (:func:`imuedge.real.consistency.cross_frame_prediction`). A clip's pairs of two passed-through
    frames are left out (their outputs are their inputs: nothing to measure, and seconds a pair),
    the others scored under a progress bar.
    """
    if not request.consistency:
        return []
    images, rows, covered = loaded.images, [], motion.covered
    times = reference_times(loaded.capture.frames, covered, loaded.size, motion.time_offset)
    pairs = [(a, b) for a, b in zip(covered[:-1], covered[1:], strict=True) if b == a + 1]
    if loaded.clip is not None:
        passed = {row["frame"] for row in frames.per_frame if row.get("passed_through")}
        pairs = track([(a, b) for a, b in pairs if not {a, b} <= passed], description="scoring consecutive frames")
    for a, b in pairs:
        used, homography = request.registration, None
        if used == "images":
            try:
                homography = register_frames(images[a], images[b]).float()
            except ValueError as error:
                used = "gyro"
                print(f"frames {a}-{b}: {error}; registered with the gyro instead")
        if homography is None:
            try:
                homography = frame_homography(motion.registration_log, times[a], times[b], loaded.intrinsics).float()
            except CoverageError as error:
                print(f"frames {a}-{b}: not compared: {error}")
                continue
        row = {"frames": [a, b], "registration": used}
        row["blurred"] = burst_consistency(images[a], images[b], homography)
        outputs, sources = frames.results_of(images, a, b)
        # The outputs under a registration of their own: they are rectified to their reference
        # times and their edges sit where the kernels put them, not where the blurred frames' do.
        own = _own_registration(outputs[a], outputs[b], homography) if used == "images" else homography
        row[request.method] = burst_consistency(outputs[a], outputs[b], own)
        # Frame a's estimate of the scene, blurred as frame b was, against frame b as recorded.
        b_log, b_times, b_offset = motion.frame_model(loaded.capture.frames, b)
        predict = {
            "log": b_log,
            "frames": b_times,
            "index": b,
            "intrinsics": loaded.intrinsics,
            "time_offset": b_offset,
            "margin": motion.kernel_size // 2 + 8,
        }
        row["prediction"] = {
            name: cross_frame_prediction(estimate, images[b], homography, **predict)
            for name, estimate in (("blurred", sources[a]), (request.method, outputs[a]))
        }
        rows.append(row)
    return rows


def _own_registration(first: torch.Tensor, second: torch.Tensor, fallback: torch.Tensor) -> torch.Tensor:
    try:
        return register_frames(first, second).float()
    except ValueError:
        return fallback


def _motion_report(motion: MotionEstimate, request: DeblurRequest) -> dict:
    estimate, kernel, registration = motion.offset, motion.kernel_scale, motion.registration_scale
    report = {"time_offset_s": motion.time_offset, "time_offset_source": estimate.source if estimate else "given"}
    if estimate is not None:
        report.update(
            {
                "time_offset_best_s": estimate.best,
                "time_offset_prior_s": estimate.prior,
                "time_offset_interval_s": list(estimate.interval),
                "time_offset_observable": estimate.observable,
                "time_offset_reason": estimate.reason,
                "time_offset_search_s": list(estimate.search),
                "time_offset_frames": list(estimate.frames),
                "time_offset_per_frame": [
                    {**entry, "interval": list(entry["interval"])} for entry in estimate.per_frame
                ],
                "time_offset_curve": {
                    "offsets_s": list(estimate.offsets),
                    "scores": list(estimate.scores),
                    "frames": list(estimate.frame_counts),
                },
            }
        )
    report.update(
        {
            "gyro_scale": motion.gyro_scale,
            "gyro_scale_source": motion.scale_source,
            "gyro_scale_interval": None if kernel is None or not kernel.scales else list(kernel.interval),
            "gyro_scale_observable": None if kernel is None else kernel.observable,
            "gyro_scale_reason": None if kernel is None else kernel.reason,
            "gyro_scale_curve": None
            if kernel is None
            else {"scales": list(kernel.scales), "scores": list(kernel.scores)},
            "gyro_scale_registration": None if registration is None else registration.gyro_scale,
            "gyro_scale_registration_uncertainty": None if registration is None else registration.uncertainty,
            "gyro_scale_registration_unpinned": None if registration is None else registration_unpinned(registration),
            "gyro_scale_warning": motion.scale_warning,
            "gyro_scale_registration_curve": None
            if registration is None
            else {"scales": list(registration.scales), "ncc": list(registration.ncc)},
            "motion_refinement": motion.refinement,
        }
    )
    return report


def _summaries(report: dict, pairs: list[dict], method: str) -> None:
    # Means over the frames and pairs, and each measure's gain over the blurred frames.
    frames = [frame for frame in report["frames"] if not frame.get("passed_through")]
    report["passed_through"] = [frame["frame"] for frame in report["frames"] if frame.get("passed_through")]
    if not frames:
        return
    report["echoes_mean"] = {
        name: float(np.mean([frame["echoes"][name] for frame in frames])) for name in ("blurred", method)
    }
    report["echoes_fewer"] = sum(frame["echoes"][method] < frame["echoes"]["blurred"] for frame in frames)
    report["worse_than_input"] = [frame["frame"] for frame in frames if frame["worse_than_input"]]
    report["residual_blur_mean"] = {
        name: float(np.mean([frame["residual_blur"][name] for frame in frames])) for name in ("blurred", method)
    }
    # Below 0 is not sharper: the deconvolution lifts the kernel's weak frequencies (noise) past the rest.
    report["residual_blur_smaller"] = sum(
        abs(frame["residual_blur"][method]) < abs(frame["residual_blur"]["blurred"]) for frame in frames
    )
    if not pairs:
        return
    report["burst_consistency_mean"] = {
        name: {key: float(np.mean([row[name][key] for row in pairs])) for key in ("ncc", "edge_f")}
        for name in ("blurred", method)
    }
    predictions = [row["prediction"] for row in pairs]
    report["prediction_mean"] = {
        name: {key: float(np.mean([row[name][key] for row in predictions])) for key in PREDICTION_MEASURES}
        for name in ("blurred", method)
    }
    if method != "blurred":
        report["burst_consistency_gain"] = compare_with_blurred(pairs, method)
        report["prediction_gain"] = compare_with_blurred(predictions, method, measures=PREDICTION_MEASURES)


def make_report(
    loaded: LoadedFrames,
    motion: MotionEstimate,
    frames: DeblurredFrames,
    pairs: list[dict],
    request: DeblurRequest,
    total_seconds: float,
) -> dict:
    """Step 5: the run's ``report.json`` (what ``docs/real-photos.md`` describes), as a dict."""
    settings, axes = loaded.settings, loaded.axes
    site = deconvolution_site(request.method, settings, motion.kernel_size)
    scale = float(settings["scale"])
    report = {
        "input": str(request.input),
        "calibration": str(request.calibration),
        "method": request.method,
        "checkpoint": request.checkpoint,
        **_motion_report(motion, request),
    }
    report.update(
        {
            "scale": float(settings["scale"]),
            "output_size": frames.output_size,
            # The deblurred detail is the working scale's, whatever size the output is written at.
            "detail_resolution": {"working_size": list(loaded.size), "scale": float(settings["scale"])},
            "deconvolved_at": site,
            # At the photo's size (native; bands' fine band: the working weights) or the working scale.
            "method_options": native_options(request.method, request.options, scale if site == "native" else 1),
            "settings": {key: list(v) if isinstance(v, (list, tuple)) else v for key, v in settings.items()},
            "working_size": list(loaded.size),
            "grid": list(settings["grid"]),
            "kernel_size": motion.kernel_size,
            "fast_fft": request.fast_fft,
            "axes": axes if isinstance(axes, str) else [list(r) for r in axes],
            "axes_source": loaded.axes_source,
            "readout_direction": loaded.capture.frames.direction,
            "undistorted": loaded.calibration.distortion is not None,
            "frames": frames.per_frame,
            "skipped_frames": motion.skipped,
            "burst_consistency": pairs,
            "registration": request.registration,
            "timing_s": {
                **{key: round(value, 2) for key, value in motion.seconds.items()},
                "total": round(total_seconds, 2),
            },
        }
    )
    if loaded.clip is not None:
        report["video"] = _clip_report(loaded, request)
        if writes_video(request.out):
            report["output_video"] = str(request.out)
    _summaries(report, pairs, request.method)
    report["blur_fit"] = motion.blur_fit or _blur_fit_of_frames(frames.per_frame)
    return report


def _blur_fit_of_frames(rows: list[dict]) -> dict:
    # A given offset: the frames' residual blur (the same score, at that offset), printed here.
    scored = [row["residual_blur"]["blurred"] for row in rows if "residual_blur" in row]
    fit = blur_fit(float(np.mean(scored)) if scored else None, "the frames' mean residual blur")
    if fit["warning"]:
        print(fit["warning"])
    return fit


def _clip_report(loaded: LoadedFrames, request: DeblurRequest) -> dict:
    # A clip's stream and where its gyro, exposure and readout came from; each frame's pts is in its row.
    clip = loaded.clip
    return {
        "codec": clip.codec,
        "size": list(clip.size),
        "frame_count": len(clip),
        "time_base": str(clip.time_base),
        "frame_rate": None if clip.rate is None else float(clip.rate),
        "frames_asked": describe_frames(request.frames),
        "timing": "exposure start of the first line = the frame's pts (imuedge.real.footage)",
        **loaded.sources,
    }


def deblur_capture(cfg: DictConfig | Mapping) -> dict:
    """Deblur the capture ``cfg`` names and write its outputs and ``report.json``; returns the report.

    ``cfg`` holds the settings of ``conf/deblur.yaml`` (a ``DictConfig``, or a plain mapping of the
    same keys: :meth:`DeblurRequest.from_config`). Runs the steps of the module docstring and prints one
    line per pair that the images cannot register; the summary is
    :func:`imuedge.cli.deblur_job.print_summary`'s. Its Fourier solves run in the faster of their two
    layouts (:func:`imuedge.deconv.timed_fft_layouts`).
    """
    request = DeblurRequest.from_config(cfg)
    check_output_folder(request.out, request.input, request.overwrite)
    with timed_fft_layouts():
        started = time.perf_counter()
        # threads: auto (the command's default) uses the cores other processes leave free and counts again
        # before every frame: with one busy neighbour on 2 cores, 2 threads took 69 s on the SHIELD burst
        # and 1 thread 37 s. Without the key (a library caller's mapping) torch's setting is left alone.
        if request.threads is not None:
            apply_threads(request.threads)
        loaded, frames = load_frames(request), None
        try:
            # A bad method, checkpoint or video output fails before the searches (the restorer
            # itself needs their kernel support).
            check_choice("method", request.method, list(RESTORERS))
            if request.method == "checkpoint":
                existing_checkpoint(request.checkpoint)
            if writes_video(request.out) and loaded.clip is None:
                _video_writer(loaded, request)  # refuses
            motion = estimate_motion(loaded, request)
            frames = deblur_frames(loaded, motion, request)
            pairs = score_burst(loaded, motion, frames, request)
            # Rounded to what a reader can use (4 significant digits; a clip's frame times exact),
            # the file and the returned dict alike.
            report = make_report(loaded, motion, frames, pairs, request, time.perf_counter() - started)
            report = significant(report, keep=REPORT_EXACT)
        finally:  # a clip's decoded frames and results are removed, whatever happened
            loaded.close()
            if frames is not None:
                frames.close()
    with atomic_path(output_folder(request.out) / "report.json") as tmp:
        tmp.write_text(json.dumps(report, indent=1) + "\n")
    return report
