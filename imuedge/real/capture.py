"""The whole ``imuedge-deblur`` run on one capture, as a library call: :func:`deblur_capture` → report.

Reads the capture (a folder, or one photo with its IMU log), resolves its settings (command line,
then the calibration file's ``deblur:`` section, then :data:`imuedge.real.settings.DEBLUR_SETTINGS`),
measures the gyro scale and the time offset when asked, deblurs every frame the log covers, writes
each frame's outputs and ``report.json`` atomically into ``out``, and returns the report.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from rich.progress import track
from torch.nn import functional as F

from imuedge._checks import check_int
from imuedge.blur_spectra import residual_blur, tile_centres
from imuedge.deconv import timed_fft_layouts
from imuedge.edges import CannyEdgeHead
from imuedge.imu.io import (
    Capture,
    check_coverage,
    exposure_window,
    load_capture,
    load_photo,
    read_gcsv,
    read_log,
    remap_axes,
    scale_rates,
)
from imuedge.io import atomic_path
from imuedge.methods import make_restorer
from imuedge.real.calibration import Calibration, luminance, read_frame
from imuedge.real.consistency import (
    burst_consistency,
    compare_with_blurred,
    cross_frame_prediction,
    estimate_gyro_scale,
    frame_homography,
    reference_times,
    register_frames,
)
from imuedge.real.deblur import deblur_frame, fitting_kernel_size, frame_kernels, rectified_frame
from imuedge.real.refine import MotionCorrection, needed, refine_burst, search_support
from imuedge.real.response import decode, encode
from imuedge.real.settings import DEBLUR_SETTINGS, check_deblur_settings
from imuedge.real.time_offset import KERNEL_SCALES, estimate_kernel_scale, estimate_time_offset
from imuedge.threads import ThreadFollower, apply_threads

#: What :func:`imuedge.real.consistency.cross_frame_prediction` measures, per pair of frames.
PREDICTION_MEASURES = ("ncc", "detail")
#: An 8-bit value at or above this is taken as clipped (its light is unknown): counted per frame.
CLIPPED = 254.5 / 255


def _write_image(path: Path, image: np.ndarray) -> None:
    # image: (H, W) or (H, W, 3) RGB in [0, 1]
    array = (np.clip(image, 0, 1) * 255).round().astype(np.uint8)
    if array.ndim == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), array):
            raise OSError(f"could not write {path}")


def _rgb(image: torch.Tensor) -> np.ndarray:
    return image[0].permute(1, 2, 0).float().numpy()


def kernels_on_photo(photo: np.ndarray, kernels: torch.Tensor, centres: np.ndarray) -> np.ndarray:
    """The photo darkened, with each tile's kernel drawn in green at its tile centre."""
    canvas = 0.5 * photo.copy()
    height, width = canvas.shape[:2]
    size = kernels.shape[-1]
    for kernel, (x, y) in zip(kernels.reshape(-1, size, size), centres.reshape(-1, 2), strict=True):
        k = (kernel / kernel.max().clamp_min(1e-12)).sqrt().numpy()  # sqrt: faint tails stay visible
        top, left = int(round(y)) - size // 2, int(round(x)) - size // 2
        y0, x0 = max(top, 0), max(left, 0)
        y1, x1 = min(top + size, height), min(left + size, width)
        patch = k[y0 - top : y1 - top, x0 - left : x1 - left]
        canvas[y0:y1, x0:x1, 1] = np.maximum(canvas[y0:y1, x0:x1, 1], patch)
    return canvas


def _panel(columns: list[tuple[str, np.ndarray]]) -> np.ndarray:
    tiles = []
    for title, image in columns:
        image = np.repeat(image[..., None], 3, axis=2) if image.ndim == 2 else image
        tile = (np.clip(image, 0, 1) * 255).astype(np.uint8).copy()
        scale = max(tile.shape[0] / 540, 0.5)
        cv2.putText(tile, title, (10, int(30 * scale)), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 0), 2)
        tiles.append(tile)
    return np.concatenate(tiles, axis=1).astype(np.float32) / 255.0


def _kernel_extent(kernels: torch.Tensor) -> float:
    # Largest side of the bounding box of the kernel mass above 1 % of its peak, pixels.
    extents = []
    for kernel in kernels.reshape(-1, kernels.shape[-2], kernels.shape[-1]):
        ys, xs = torch.nonzero(kernel > 0.01 * kernel.max(), as_tuple=True)
        extents.append(max(int(ys.max() - ys.min()), int(xs.max() - xs.min())) + 1)
    return float(max(extents))


def _load_input(cfg: DictConfig, calibration: Calibration) -> tuple[Capture, str | None]:
    # A capture folder, or one photo with imu_log=<file>, frame_start_s= and exposure_s=. Also
    # returns the log's own axis mapping (a .gcsv header's orientation), used when the
    # calibration gives none; a .gcsv's frame_readout_time likewise stands in for readout_s.
    source = Path(str(cfg.input))
    direction = calibration.readout_direction
    if not source.is_file():
        return load_capture(source, readout=calibration.readout_s, direction=direction), None
    missing = [key for key in ("imu_log", "frame_start_s", "exposure_s") if cfg.get(key) is None]
    if missing:
        raise ValueError(f"input={source} is a photo: it needs {', '.join(f'{k}=' for k in missing)} as well")
    readout, log_axes = calibration.readout_s, None
    if Path(str(cfg.imu_log)).suffix.lower() == ".gcsv":
        log, header = read_gcsv(cfg.imu_log)
        log_axes = header.get("orientation") or None
        if readout is None and header.get("frame_readout_time"):
            readout = float(header["frame_readout_time"]) * 1e-3  # ms; read_gcsv checked it
    else:
        units = cfg.imu_units
        log = read_log(cfg.imu_log, units.time, units.gyro, units.accel)
    photo = load_photo(source, log, float(cfg.frame_start_s), float(cfg.exposure_s), readout or 0.0, direction)
    return photo, log_axes


def resolve_settings(cfg: DictConfig, calibration: Calibration) -> dict:
    """The run's :data:`DEBLUR_SETTINGS`: the command line's, else the calibration file's, else the default."""
    settings = {}
    for key, default in DEBLUR_SETTINGS.items():
        given = cfg.get(key)
        value = given if given is not None else calibration.deblur.get(key, default)
        settings[key] = OmegaConf.to_container(value) if OmegaConf.is_config(value) else value
    check_deblur_settings(settings, f"{cfg.calibration} / command line")
    settings["grid"] = [int(v) for v in settings["grid"]]
    return settings


def at_native_size(deblurred: torch.Tensor, blurred: torch.Tensor, native: torch.Tensor) -> torch.Tensor:
    """The correction a method made at the working scale, added to the blurred photo at its own size.

    ``native + resize(deblurred − blurred)``: the photo keeps the detail the working scale lost,
    and gets the sharpening at the working scale's resolution (bicubic).
    """
    # float32, as the frames are deblurred: float64 took 2-3 x as long for changes of 2e-7.
    correction = F.interpolate(deblurred.float() - blurred.float(), size=native.shape[-2:], mode="bicubic",
                               align_corners=False)  # fmt: skip
    return (native.float() + correction).clamp(0, 1)


def at_output_size(edge_map: torch.Tensor, output: torch.Tensor) -> torch.Tensor:
    """A working-scale edge map ``(B, 1, h, w)`` at the output's size (nearest: edges stay 0 or 1)."""
    if edge_map.shape[-2:] == output.shape[-2:]:
        return edge_map
    return F.interpolate(edge_map.float(), size=output.shape[-2:], mode="nearest")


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
        except ValueError as error:
            skipped.append({"frame": index, "file": capture.images[index].name, "reason": str(error)})
    return covered, skipped


def describe_offset(report: dict) -> str:
    """The time offset of a report in words: its interval, or why it is not observable."""
    text = f"{report['time_offset_s'] * 1000:.1f} ms"
    if report.get("time_offset_interval_s") is None:
        return text + f" ({report['time_offset_source']})"
    low, high = (1000 * value for value in report["time_offset_interval_s"])
    text += f" (interval [{low:.1f}, {high:.1f}] ms)"
    if not report["time_offset_observable"]:
        text = f"not observable, {report['time_offset_reason']}: best {text}"
    return text


def deblur_capture(cfg: DictConfig | Mapping) -> dict:
    """Deblur the capture ``cfg`` names and write its outputs; returns the report (module docstring).

    ``cfg`` holds the settings of ``conf/deblur.yaml`` (a ``DictConfig``, or a plain mapping of the
    same keys: every key of that file must be present). Prints one line per pair that the images
    cannot register; the summary is :func:`imuedge.cli.deblur_job.print_summary`'s. Its Fourier
    solves run in the faster of their two layouts (:func:`imuedge.deconv.timed_fft_layouts`).
    """
    with timed_fft_layouts():
        return _deblur_capture(cfg)


def _deblur_capture(cfg: DictConfig | Mapping) -> dict:
    if not isinstance(cfg, DictConfig):
        cfg = OmegaConf.create(dict(cfg))
    started = time.perf_counter()
    # threads: auto (the command's default) uses the cores other processes leave free and counts again
    # before every frame: with one busy neighbour on 2 cores, 2 threads took 69 s on the SHIELD burst
    # and 1 thread 37 s. Without the key (a library caller's mapping) torch's setting is left alone.
    threads = cfg.get("threads")
    if threads is not None:
        apply_threads(threads)
    follower = ThreadFollower(threads, every=1)
    calibration = Calibration.from_yaml(cfg.calibration)
    capture, log_axes = _load_input(cfg, calibration)
    axes = calibration.axes if calibration.axes is not None else (log_axes or "XYZ")
    axes_source = "calibration" if calibration.axes is not None else ("log" if log_axes else "default")
    sensor_log = remap_axes(capture.imu, axes)
    out = Path(cfg.out)
    settings = resolve_settings(cfg, calibration)
    grid = tuple(settings["grid"])
    frames_wanted = list(range(len(capture.frames))) if cfg.frames is None else [int(i) for i in cfg.frames]
    scale = float(settings["scale"])
    images = {index: calibration.undistort(read_frame(capture.images[index], scale)) for index in frames_wanted}
    size = tuple(next(iter(images.values())).shape[-2:])
    intrinsics = calibration.intrinsics(size)
    scale_auto = str(cfg.gyro_scale) == "auto"
    given_scale = calibration.gyro_scale if cfg.gyro_scale is None else None if scale_auto else float(cfg.gyro_scale)
    if settings["kernel_size"] == "auto":
        # The blurs the run models: at the largest gyro scale it may try, over the offsets it searches.
        largest = max(KERNEL_SCALES) if scale_auto else given_scale
        if str(cfg.time_offset) == "auto":  # the first search (a widened one skips blurs that do not fit)
            offsets = np.linspace(*settings["offset_search"], 15)
        else:
            offsets = [float(cfg.time_offset)]
        settings["kernel_size"] = fitting_kernel_size(scale_rates(sensor_log, largest), capture.frames, frames_wanted,
                                                      intrinsics, size, grid, offsets)  # fmt: skip
    kernel_size = int(settings["kernel_size"])
    if settings["offset_tile_size"] == "auto":
        settings["offset_tile_size"] = max(128, 32 * math.ceil(kernel_size / 32))
    check_int("offset_tile_size", settings["offset_tile_size"], kernel_size)
    fast_fft = bool(cfg.fast_fft)
    restore = make_restorer(
        cfg.method, OmegaConf.to_container(cfg.options, resolve=True).get(cfg.method, {}), cfg.checkpoint,
        max_kernel=kernel_size, fast_fft=fast_fft, fuse_batch_norm=True,
    )  # fmt: skip
    # The colour-difference channels: a Wiener filter for every deblurring method (blurred: none).
    chroma = restore if cfg.method == "blurred" else make_restorer("wiener", {"nsr": float(cfg.chroma_nsr)},
                                                                   fast_fft=fast_fft)  # fmt: skip

    # gyro_scale=auto: two factors on the rates, kept apart. The one that registers consecutive
    # frames best (their motion) is reported and registers pairs that ECC cannot; the one whose
    # kernels explain the blur best drives the kernels and the offset. The two are searched in
    # turn: the kernel scale at the given offset (or the middle of the search), the offset at that
    # scale, then the kernel scale again at the offset found.
    scale_started = time.perf_counter()
    registration_estimate = kernel_estimate = None
    greys = [luminance(images[index]).double() for index in frames_wanted]
    probe = float(cfg.time_offset) if str(cfg.time_offset) != "auto" else float(np.mean(settings["offset_search"]))
    offset_settings = {"grid": grid, "tile_size": int(settings["offset_tile_size"]), "kernel_size": kernel_size}

    def kernel_scale(at_offset: float):
        return estimate_kernel_scale(greys, sensor_log, capture.frames, intrinsics,
                                     at_offset, indices=frames_wanted, **offset_settings)  # fmt: skip

    gyro_scale = given_scale
    if scale_auto:
        registration_estimate = estimate_gyro_scale(images, sensor_log, capture.frames, intrinsics, probe)
        kernel_estimate = kernel_scale(probe)
        gyro_scale = kernel_estimate.gyro_scale
    scale_source = "estimated" if kernel_estimate else ("given" if cfg.gyro_scale is not None else "calibration")
    scale_seconds = time.perf_counter() - scale_started

    offset_started = time.perf_counter()
    if str(cfg.time_offset) == "auto":
        estimate = estimate_time_offset(
            greys, scale_rates(sensor_log, gyro_scale), capture.frames, intrinsics,
            indices=frames_wanted, search=tuple(settings["offset_search"]), step=float(settings["offset_step"]),
            **offset_settings,
        )  # fmt: skip
        offset = estimate.time_offset
        offset_report = {
            "time_offset_interval_s": list(estimate.interval),
            "time_offset_observable": estimate.observable,
            "time_offset_reason": estimate.reason,
            "time_offset_search_s": list(estimate.search),
            "time_offset_frames": list(estimate.frames),
            "time_offset_per_frame": [{**entry, "interval": list(entry["interval"])} for entry in estimate.per_frame],
            "time_offset_curve": {"offsets_s": list(estimate.offsets), "scores": list(estimate.scores),
                                  "frames": list(estimate.frame_counts)},
        }  # fmt: skip
    else:
        offset, offset_report = float(cfg.time_offset), {}
    offset_seconds = time.perf_counter() - offset_started
    if kernel_estimate is not None and str(cfg.time_offset) == "auto":
        started_again = time.perf_counter()
        kernel_estimate = kernel_scale(offset)
        gyro_scale = kernel_estimate.gyro_scale
        scale_seconds += time.perf_counter() - started_again
    log = scale_rates(sensor_log, gyro_scale)
    registration_log = scale_rates(sensor_log, registration_estimate.gyro_scale) if registration_estimate else log

    covered, skipped = frames_in_log(capture, log, frames_wanted, size, offset)
    for entry in skipped:
        print(f"skipped frame {entry['frame']} ({entry['file']}): {entry['reason']}")
    if not covered:
        raise ValueError(f"no frame of {cfg.input} lies inside the IMU log at time_offset={offset:.4f} s")

    # refine: the offset, gyro scale, bias and exposure checked against the frames' blur (imuedge.real.refine).
    refine_started = time.perf_counter()
    corrections, refinement_report = {index: MotionCorrection() for index in covered}, None
    if settings["refine"] != "none":
        chosen = [greys[frames_wanted.index(index)] for index in covered]
        support, tile = search_support(kernel_size, int(settings["offset_tile_size"]), size)
        per_frame = settings["refine"] == "frame"
        burst, own = refine_burst(
            chosen,
            log,
            capture.frames,
            intrinsics,
            offset,
            covered,
            per_frame,
            grid=grid,
            kernel_size=support,
            tile_size=tile,
        )
        corrections = {index: own[index].correction if index in own else burst.correction for index in covered}
        # A correction that lengthens the blur needs a larger support (and a restorer padded for it).
        needed_size = max(fitting_kernel_size(*corrections[index].apply(log, capture.frames), [index], intrinsics,
                                              size, grid, [offset + corrections[index].offset])
                          for index in covered)  # fmt: skip
        if needed_size > kernel_size:
            kernel_size = settings["kernel_size"] = needed_size
            settings["offset_tile_size"] = max(int(settings["offset_tile_size"]), 32 * math.ceil(kernel_size / 32))
            options = OmegaConf.to_container(cfg.options, resolve=True).get(cfg.method, {})
            restore = make_restorer(
                cfg.method, options, cfg.checkpoint, max_kernel=kernel_size, fast_fft=fast_fft, fuse_batch_norm=True
            )
            chroma = restore if cfg.method == "blurred" else chroma
        refinement_report = {"mode": settings["refine"], "burst": burst.as_dict(), "needed": needed(burst),
                             "per_frame": [own[index].as_dict() for index in covered if index in own]}  # fmt: skip
    refine_seconds = time.perf_counter() - refine_started

    head = CannyEdgeHead()
    response, rectify = settings["response"], bool(settings["rectify"])
    tile_size = min(int(settings["offset_tile_size"]), *size)
    centres = tile_centres(*size, *grid).numpy()  # where the panel draws each tile's kernel
    outputs, sources, per_frame = {}, {}, []
    for index in track(covered, description=f"deblurring ({cfg.method})"):
        follower.tick()
        frame_log, frame_times = corrections[index].apply(log, capture.frames)
        frame_offset = offset + corrections[index].offset
        kernels = frame_kernels(
            frame_log, frame_times, index, intrinsics, size, grid, kernel_size, frame_offset, rectify
        )
        frame_started = time.perf_counter()
        # rectify: the rolling shutter's skew undone line by line first, so each tile's kernel holds
        # across the tile (it drifts with the skew otherwise) and tiles blend without ghosts.
        source = (
            rectified_frame(images[index], frame_log, frame_times, index, intrinsics, frame_offset)
            if rectify
            else images[index]
        )
        # float32 throughout: the network computes in it anyway, and float64 doubled the chroma Wiener's
        # FFTs (the frames move by float32 rounding, under an 8-bit step). Through `response`'s curve
        # (default linear: the stored values), the outputs and every score on encoded values.
        deblurred = encode(deblur_frame(decode(source.float(), response), kernels, restore, chroma), response)
        frame_seconds = time.perf_counter() - frame_started
        stem = capture.images[index].stem
        written = deblurred
        if str(cfg.output_size) == "native" and scale != 1:
            native = calibration.undistort(read_frame(capture.images[index], 1))
            if rectify:
                native_k = calibration.intrinsics(tuple(native.shape[-2:]))
                native = rectified_frame(native, frame_log, frame_times, index, native_k, frame_offset)
            written = at_native_size(deblurred, source, native)
        # The edges of the working-scale frame (the panel's), brought to the output size: Canny on the
        # native-size output finds almost nothing, as the correction there is a working-scale one.
        probability, working_edges = head.detect(luminance(deblurred))
        _write_image(out / f"{stem}_deblurred.png", _rgb(written))
        _write_image(out / f"{stem}_edges.png", at_output_size(working_edges, written)[0, 0].numpy())
        _write_image(out / f"{stem}_edge_probability.png", at_output_size(probability, written)[0, 0].numpy())
        panel = _panel([("blurred", _rgb(images[index])), ("kernels", kernels_on_photo(_rgb(images[index]),
                        kernels[:, :, 0].float(), centres)), (f"deblurred ({cfg.method})", _rgb(deblurred)),
                        ("edges", working_edges[0, 0].numpy())])  # fmt: skip
        _write_image(out / f"{stem}_panel.jpg", panel)
        outputs[index], sources[index] = deblurred, source
        # How much of the gyro kernels' signature each frame still holds (0: none), at the working scale.
        residual = {name: float(residual_blur(luminance(image).double(), kernels, tile_size).mean())
                    for name, image in (("blurred", source), (cfg.method, deblurred))}  # fmt: skip
        clipped = round(float((images[index] >= CLIPPED).any(1).float().mean()), 4)
        per_frame.append({"frame": index, "file": capture.images[index].name, "kernel_extent_px":
                          _kernel_extent(kernels), "deblur_s": round(frame_seconds, 2),
                          "threads": torch.get_num_threads(), "residual_blur": residual,
                          "clipped_fraction": clipped})  # fmt: skip

    consistency = []
    registration = str(cfg.registration)
    if cfg.consistency:
        times = reference_times(capture.frames, covered, size, offset)
        for a, b in zip(covered[:-1], covered[1:], strict=True):
            if b != a + 1:
                continue
            # From the blurred frames alone (the same for every method), or the gyro rotation; a
            # pair ECC cannot register falls back to the gyro, and its row says so.
            used, homography = registration, None
            if registration == "images":
                try:
                    homography = register_frames(images[a], images[b]).float()
                except ValueError as error:
                    used = "gyro"
                    print(f"frames {a}-{b}: {error}; registered with the gyro instead")
            if homography is None:
                homography = frame_homography(registration_log, times[a], times[b], intrinsics).float()
            row = {"frames": [a, b], "registration": used}
            row["blurred"] = burst_consistency(images[a], images[b], homography)
            row[cfg.method] = burst_consistency(outputs[a], outputs[b], homography)
            # Frame a's estimate of the scene, blurred as frame b was, against frame b as recorded.
            b_log, b_times = corrections[b].apply(log, capture.frames)
            predict = {"log": b_log, "frames": b_times, "index": b, "intrinsics": intrinsics,
                       "time_offset": offset + corrections[b].offset, "margin": kernel_size // 2 + 8}  # fmt: skip
            row["prediction"] = {
                name: cross_frame_prediction(estimate, images[b], homography, **predict)
                for name, estimate in (("blurred", sources[a]), (cfg.method, outputs[a]))
            }
            consistency.append(row)

    report = {
        "input": str(cfg.input),
        "calibration": str(cfg.calibration),
        "method": cfg.method,
        "checkpoint": cfg.checkpoint,
        "time_offset_s": offset,
        "time_offset_source": "estimated" if str(cfg.time_offset) == "auto" else "given",
        **offset_report,
        "gyro_scale": gyro_scale,
        "gyro_scale_source": scale_source,
        "gyro_scale_interval": None if kernel_estimate is None else list(kernel_estimate.interval),
        "gyro_scale_observable": None if kernel_estimate is None else kernel_estimate.observable,
        "gyro_scale_curve": None
        if kernel_estimate is None
        else {"scales": list(kernel_estimate.scales), "scores": list(kernel_estimate.scores)},
        "gyro_scale_registration": None if registration_estimate is None else registration_estimate.gyro_scale,
        "gyro_scale_registration_uncertainty": None
        if registration_estimate is None
        else registration_estimate.uncertainty,
        "gyro_scale_registration_curve": None
        if registration_estimate is None
        else {"scales": list(registration_estimate.scales), "ncc": list(registration_estimate.ncc)},
        "motion_refinement": refinement_report,
        "scale": scale,
        "output_size": list(written.shape[-2:]),
        "settings": {key: list(v) if isinstance(v, (list, tuple)) else v for key, v in settings.items()},
        "working_size": list(size),
        "grid": list(grid),
        "kernel_size": kernel_size,
        "fast_fft": fast_fft,
        "axes": axes if isinstance(axes, str) else [list(r) for r in axes],
        "axes_source": axes_source,
        "readout_direction": capture.frames.direction,
        "undistorted": calibration.distortion is not None,
        "frames": per_frame,
        "skipped_frames": skipped,
        "burst_consistency": consistency,
        "registration": registration,
        "timing_s": {
            "gyro_scale": round(scale_seconds, 2),
            "time_offset": round(offset_seconds, 2),
            "refine": round(refine_seconds, 2),
            "total": round(time.perf_counter() - started, 2),
        },
    }
    report["residual_blur_mean"] = {
        name: float(np.mean([frame["residual_blur"][name] for frame in per_frame])) for name in ("blurred", cfg.method)
    }
    # Below 0 is not sharper: the deconvolution lifts the kernel's weak frequencies (noise) past the rest.
    report["residual_blur_smaller"] = sum(
        abs(frame["residual_blur"][cfg.method]) < abs(frame["residual_blur"]["blurred"]) for frame in per_frame
    )
    if consistency:
        report["burst_consistency_mean"] = {
            name: {key: float(np.mean([row[name][key] for row in consistency])) for key in ("ncc", "edge_f")}
            for name in ("blurred", cfg.method)
        }
        predictions = [row["prediction"] for row in consistency]
        report["prediction_mean"] = {
            name: {key: float(np.mean([row[name][key] for row in predictions])) for key in PREDICTION_MEASURES}
            for name in ("blurred", cfg.method)
        }
        if cfg.method != "blurred":
            report["burst_consistency_gain"] = compare_with_blurred(consistency, cfg.method)
            report["prediction_gain"] = compare_with_blurred(predictions, cfg.method, measures=PREDICTION_MEASURES)
    with atomic_path(out / "report.json") as tmp:
        tmp.write_text(json.dumps(report, indent=1) + "\n")
    return report
