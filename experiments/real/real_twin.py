"""Synthetic twins of the real captures (issue 37): their own log, timing and lens, a known truth.

    python experiments/real/real_twin.py deepgyro_shield [--methods tls hl wiener fstep blurred] [--offset auto]

Each frame of the capture that its IMU log covers gets a sharp BSDS500 validation image (file order,
of the frame's orientation), fitted to the capture's working size (the calibration file's default
scale) and treated as sRGB: decoded to light, blurred with the capture's exact rolling-shutter
blur (``imuedge.real.rolling.frame_blur``: the gyro log remapped to the camera and scaled by the
calibration's gyro scale, the frame's exposure, readout and direction, the capture's time offset
as the truth), encoded again, given Gaussian noise at the level Immerkær's estimate (1996) reads off the real
frames, and stored as 8-bit PNG. The twin is written as a DeepGyro-layout capture
(frames at the working size, so ``scale=1`` reproduces the working geometry; no lens distortion)
with a calibration file, and every method runs through ``imuedge-deblur``'s library call with its
defaults (``time_offset=auto`` unless ``--offset`` gives one). Scores against the sharp frames:
PSNR (16-px border left out) and edge F of each output's Canny edges against the sharp frame's, at
σ = 1 (the protocol) and σ = 2 (thresholds scaled with the detector's unit step), plus each
report's residual blur.

Writes ``<results>/<capture>.json`` and ``<results>/README.md`` (numbers only: the frames come from
BSDS500 and from a capture without a licence, so the twins stay in ``outputs/``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import subprocess
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from hydra import compose, initialize_config_module
from kornia.geometry.transform import warp_perspective

from imuedge.data.deadleaves import dead_leaves
from imuedge.edges import CannyEdgeHead
from imuedge.evaluation import detector_kernel_size, detector_scale
from imuedge.imu.io import FrameTimes, IMULog, axis_matrix, load_capture, remap_axes, scale_rates, write_deepgyro_timing
from imuedge.io import atomic_path, markdown_table, read_yaml_mapping
from imuedge.paths import resolve_bsds500_root, shared_dir
from imuedge.real.calibration import Calibration, luminance, read_frame
from imuedge.real.capture import deblur_capture, frames_in_log
from imuedge.real.consistency import edge_agreement
from imuedge.real.flat import noise_sigma
from imuedge.real.outputs import write_image
from imuedge.real.response import decode, encode
from imuedge.real.rolling import RotationTrack, frame_blur, reference_time
from imuedge.real.settings import DEBLUR_SETTINGS

ROOT = Path(__file__).resolve().parents[2]
CAPTURES = {
    "deepgyro_shield": ("deepgyro-shield", ROOT / "experiments/real/deepgyro_shield.yaml"),
    "mars_logger": ("mars-logger", ROOT / "experiments/real/mars_logger.yaml"),
}
BORDER = 16


def _fit(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    # Scale to cover `size` (area when shrinking, cubic when enlarging), then crop the centre.
    height, width = size
    scale = max(height / image.shape[0], width / image.shape[1])
    shape = (max(width, round(image.shape[1] * scale)), max(height, round(image.shape[0] * scale)))
    resized = cv2.resize(image, shape, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC)
    top, left = (resized.shape[0] - height) // 2, (resized.shape[1] - width) // 2
    return resized[top : top + height, left : left + width]


def noise_level(grey: np.ndarray) -> float:
    """Immerkær's noise estimate of a grey image ``(H, W)`` (:func:`imuedge.real.flat.noise_sigma`)."""
    return noise_sigma(torch.from_numpy(np.asarray(grey, dtype=np.float64))[None, None])


def _sharp_images(size: tuple[int, int], count: int) -> list[tuple[str, np.ndarray]]:
    # BSDS500 validation images (settings are chosen on twins) of the frame's orientation, in file order, RGB in [0, 1].
    portrait = size[0] > size[1]
    chosen = []
    for path in sorted((resolve_bsds500_root() / "data" / "images" / "val").glob("*.jpg")):
        image = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB).astype(np.float32) / 255
        if (image.shape[0] > image.shape[1]) == portrait:
            chosen.append((path.stem, np.clip(_fit(image, size), 0, 1)))
        if len(chosen) == count:
            break
    return chosen


def _procedural_images(size: tuple[int, int], count: int, seed: int) -> list[tuple[str, np.ndarray]]:
    # Dead-leaves scenes at the photo's own size (detail at every scale there, where BSDS500's
    # 481 x 321 images enlarged would have none), tinted per frame, RGB in [0, 1].
    rng, chosen = np.random.default_rng(seed), []
    for number in range(count):
        grey = dead_leaves(max(size), rng, num_shapes=600)[0][: size[0], : size[1]]
        tint = rng.uniform(0.7, 1.0, 3).astype(np.float32)
        chosen.append((f"deadleaves{number}", np.clip(grey[..., None] * tint, 0, 1)))
    return chosen


def _seen_from(image: np.ndarray, log, frames, first: int, index: int, intrinsics, offset: float) -> np.ndarray:
    """``image`` (frame ``first``'s view at its reference time) as frame ``index`` sees it at its own.

    A still scene under a rotation: ``H = K R(t_index) R(t_first)ᵀ K⁻¹`` moves frame ``first``'s
    pixels to frame ``index``'s (:mod:`imuedge.real.rolling`'s convention); the border is reflected.
    """
    height, width = image.shape[:2]
    lines = frames.lines((height, width))
    times = [reference_time(frames, i, lines, offset) for i in (first, index)]
    track = RotationTrack(log, (min(times) - 1e-3, max(times) + 1e-3))
    rotation = track.rotation(times[1]) @ track.rotation(times[0]).T
    homography = intrinsics @ rotation @ torch.linalg.inv(intrinsics)
    source = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1)[None].double()
    warped = warp_perspective(source, homography[None], (height, width), padding_mode="reflection")
    return warped[0].permute(1, 2, 0).clamp(0, 1).float().numpy()


def make_twin(
    name: str,
    folder: Path,
    offset: float,
    seed: int = 0,
    errors: dict | None = None,
    static: bool = False,
    gain: float = 1.0,
    full_size: bool = False,
) -> dict:
    """Write the twin capture of ``name`` into ``folder``; returns its facts and the sharp frames.

    ``errors`` (``scale``, ``exposure``: factors; ``bias``: rad/s on the camera axes) are put into
    what the twin tells a run, not into its blur: the calibration's gyro scale × ``scale``, the
    frames' exposures × ``exposure``, the log's rates + ``bias``. The truth stays the capture's.
    ``static``: one scene for every frame, seen from each frame's own orientation (a burst of a
    still scene, as the real captures are), so that the burst consistency can be checked against
    the truth. ``gain``: the light × this before it is blurred and stored, so that highlights clip
    (the truth: the sharp frame stored at the same exposure). ``full_size``: frames at the photo's
    own size with procedural (dead-leaves) scenes, and the run keeps the capture's working scale
    for its searches, so that deconvolving at the photo's size is measured where the truth is known.
    """
    errors = {"scale": 1.0, "exposure": 1.0, "bias": (0.0, 0.0, 0.0), **(errors or {})}
    source, calibration_file = CAPTURES[name]
    calibration = Calibration.from_yaml(calibration_file)
    capture = load_capture(shared_dir() / "real" / source, calibration.readout_s, calibration.readout_direction)
    scale = float(calibration.deblur.get("scale", DEBLUR_SETTINGS["scale"]))
    log = scale_rates(remap_axes(capture.imu, calibration.axes or "XYZ"), calibration.gyro_scale)
    real = [calibration.undistort(read_frame(path, scale)) for path in capture.images]
    size = tuple(real[0].shape[-2:])
    if full_size:  # the noise is read at the working scale as before, then brought to the photo's size
        size = tuple(read_frame(capture.images[0], 1).shape[-2:])
    intrinsics = calibration.intrinsics(size)
    covered, _ = frames_in_log(capture, log, range(len(capture.frames)), size, offset)
    noise = float(np.mean([noise_level(luminance(real[i])[0, 0].numpy()) for i in covered]))
    if full_size:  # noise averages down by the scale when a frame is shrunk: the photo's own is larger
        noise = float(
            np.mean([noise_level(luminance(read_frame(capture.images[i], 1))[0, 0].numpy()) for i in covered])
        )
    rng = np.random.default_rng(seed)
    (folder / "images").mkdir(parents=True, exist_ok=True)
    sharp = {}
    count = 1 if static else len(covered)
    scenes = _procedural_images(size, count, seed) if full_size else _sharp_images(size, count)
    if static:
        scenes = [
            (scenes[0][0], _seen_from(scenes[0][1], log, capture.frames, covered[0], index, intrinsics, offset))
            for index in covered
        ]
    for number, ((stem, image), index) in enumerate(zip(scenes, covered, strict=True), start=1):
        light = gain * decode(torch.from_numpy(image).permute(2, 0, 1)[None].double(), "srgb")
        blurred = encode(frame_blur(light, log, capture.frames, index, intrinsics, offset).clamp(0, 1), "srgb")
        if gain != 1.0:  # the truth is the sharp frame as this exposure would have stored it (clipped)
            image = encode(light.clamp(0, 1), "srgb")[0].permute(1, 2, 0).float().numpy()
        frame = blurred[0].permute(1, 2, 0).numpy() + rng.normal(0, noise, blurred.shape[1:]).transpose(1, 2, 0)
        write_image(folder / "images" / f"{number:04d}.png", np.clip(frame, 0, 1))
        sharp[f"{number:04d}"] = (stem, image)
    # What the twin tells a run: the covered frames' timing with the exposure error, and the log
    # with a bias on the camera axes written on the sensor's (camera = M sensor, M orthogonal).
    told = FrameTimes(capture.frames.start[covered], capture.frames.exposure[covered] * errors["exposure"], 0.0)
    sensor_bias = axis_matrix(calibration.axes or "XYZ").T @ np.asarray(errors["bias"], dtype=float)
    write_deepgyro_timing(folder, told, IMULog(capture.imu.time, capture.imu.gyro + sensor_bias))
    values = read_yaml_mapping(calibration_file, "calibration file")
    values.pop("distortion", None)  # the twin is made in pinhole geometry
    values["readout_s"] = float(np.mean(capture.frames.readout[covered]))
    values["deblur"] = {**values.get("deblur", {}), "scale": scale if full_size else 1.0}
    values["gyro_scale"] = calibration.gyro_scale * errors["scale"]
    (folder / "device.yaml").write_text(json.dumps(values) + "\n")  # JSON is YAML
    return {
        "frames": covered,
        "working_size": list(size),
        "noise_sigma": noise,
        "sharp": sharp,
        "time_offset_s": offset,
        "gyro_scale": calibration.gyro_scale,
        "scale": scale,
        "calibration": str(calibration_file.relative_to(ROOT)),
        "errors": {**errors, "bias": list(errors["bias"])},
    }


def describe_errors(errors: dict, offset_error: float | None) -> str:
    """The errors a twin tells its runs, in words ("none" when there are none)."""
    parts = [f"offset {1000 * offset_error:+.1f} ms"] if offset_error else []
    parts += [f"{name} x {errors[name]:g}" for name in ("scale", "exposure") if errors[name] != 1.0]
    if any(errors["bias"]):
        parts.append("bias {} rad/s".format(list(errors["bias"])))
    return ", ".join(parts) or "none"


def _heads() -> dict[str, CannyEdgeHead]:
    heads = {}
    for sigma in (1.0, 2.0):
        ratio = detector_scale(sigma) / detector_scale(1.0)  # Kornia's thresholds are absolute
        heads[f"sigma{sigma:g}"] = CannyEdgeHead(
            low_threshold=0.2 * ratio,
            high_threshold=0.5 * ratio,
            kernel_size=detector_kernel_size(sigma),
            sigma=(sigma, sigma),
        )
    return heads


def score(out: Path, sharp: dict, suffix: str = "_deblurred.png", skipped_as: Path | None = None) -> list[dict]:
    # A frame the run skipped (e.g. its exposure outside the log at the offset it used) is scored as
    # the user gets it: the blurred frame of `skipped_as`, flagged, so a run cannot gain by dropping frames.
    rows, heads = [], _heads()
    for stem, (bsds, image) in sharp.items():
        path, skipped = out / f"{stem}{suffix}", False
        if not path.is_file() and skipped_as is not None:
            path, skipped = skipped_as / f"{stem}.png", True
        written = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB) / 255.0
        inner = (slice(BORDER, -BORDER), slice(BORDER, -BORDER))
        psnr = 10 * math.log10(1 / float(np.mean((written[inner] - image[inner]) ** 2)))
        row = {"frame": stem, "bsds": bsds, "psnr": psnr, "skipped": skipped}
        grey = {
            key: luminance(torch.from_numpy(np.ascontiguousarray(v)).permute(2, 0, 1)[None].float())
            for key, v in (("out", written), ("sharp", image))
        }
        for label, head in heads.items():
            edges = {key: head.binary(v)[0, 0].numpy().astype(bool)[inner] for key, v in grey.items()}
            row[f"edge_f_{label}"] = edge_agreement(edges["out"], edges["sharp"])
        rows.append(row)
    return rows


def run_method(folder: Path, method: str, offset: str, out: Path, extra: list[str], consistency: bool = False) -> dict:
    overrides = [
        *extra,
        f"input={folder}",
        f"calibration={folder / 'device.yaml'}",
        f"out={out}",
        f"method={method}",
        f"time_offset={offset}",
        f"consistency={str(consistency).lower()}",
        "threads=1",
        "overwrite=true",  # a rerun replaces its own outputs
    ]
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        cfg = compose("deblur", overrides=overrides)
    with contextlib.redirect_stdout(io.StringIO()):
        return deblur_capture(cfg)


def _burst_gain(entry: dict) -> str:
    # The burst consistency's edge-F verdict of a still-scene twin's run (blank for other twins).
    gain = (entry.get("burst_consistency_gain") or {}).get("edge_f")
    if gain is None:
        return ""
    spread = "" if gain["interval"] is None else " [{:+.4f}, {:+.4f}]".format(*gain["interval"])
    return f"{gain['mean']:+.4f}{spread} {gain['verdict']}"


def table(results: Path) -> str:
    lines = [
        "# Synthetic twins of the real captures (issue 37)",
        "",
        "Written by `python experiments/real/real_twin.py CAPTURE` (module docstring: how a twin is made). Each",
        "row: mean over the twin's frames of PSNR against the sharp frame (dB), the edge F of the output's",
        "Canny edges against the sharp frame's at σ = 1 and 2, and the report's residual blur of the",
        "output (the blurred frames' in the blurred row). Gain: PSNR − the blurred frames'. A frame a run",
        "skipped (its exposure outside the log at the offset it used) is scored as its blurred frame.",
        "",
    ]
    for path in sorted(results.glob("*.json")):
        data = json.loads(path.read_text())
        lines += [f"## {path.stem}", "", data["setting"], ""]
        rows = []
        for method, entry in data["methods"].items():
            frames = entry["frames"]
            mean = {key: float(np.mean([f[key] for f in frames])) for key in ("psnr", "edge_f_sigma1", "edge_f_sigma2")}
            gain = mean["psnr"] - data["blurred_psnr"]
            skipped = sum(bool(f.get("skipped")) for f in frames)
            rows.append(
                [
                    method if not skipped else f"{method} ({skipped} of {len(frames)} skipped: scored as blurred)",
                    round(mean["psnr"], 2),
                    f"{gain:+.2f}",
                    round(mean["edge_f_sigma1"], 4),
                    round(mean["edge_f_sigma2"], 4),
                    round(entry["residual_blur"], 3),
                    f"{1000 * entry['time_offset_s']:.1f}",
                    round(entry["seconds"], 1),
                    _burst_gain(entry),
                ]
            )
        header = [
            "method",
            "PSNR",
            "gain",
            "edge F σ=1",
            "edge F σ=2",
            "residual blur",
            "offset found (ms)",
            "run s",
            "burst edge F gain (still scene)",
        ]
        lines += markdown_table(header, rows) + [""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("capture", choices=sorted(CAPTURES))
    parser.add_argument("--methods", nargs="+", default=["blurred", "tls", "hl", "wiener", "fstep"])
    parser.add_argument("--offset", default="auto", help="time_offset of the runs (auto: estimated, as by default)")
    parser.add_argument(
        "--truth-offset",
        type=float,
        default=None,
        help="the twin's time offset, s (default: the capture's tls report in experiments/results/real)",
    )
    parser.add_argument(
        "--offset-error",
        type=float,
        default=None,
        help="the runs get time_offset = the truth + this, s (instead of --offset)",
    )
    parser.add_argument(
        "--scale-error", type=float, default=1.0, help="factor on the gyro scale the twin's calibration gives"
    )
    parser.add_argument(
        "--exposure-error", type=float, default=1.0, help="factor on the exposures the twin's frames give"
    )
    parser.add_argument(
        "--bias-error",
        type=float,
        nargs=3,
        default=[0.0, 0.0, 0.0],
        help="rad/s added to the twin's rates, camera axes x y z",
    )
    parser.add_argument(
        "--static", action="store_true", help="one still scene for every frame, and the burst consistency of every run"
    )
    parser.add_argument("--gain", type=float, default=1.0, help="light x this before the blur: highlights clip")
    parser.add_argument(
        "--full-size", action="store_true", help="frames at the photo's own size, procedural scenes (dead leaves)"
    )
    parser.add_argument("--twins", type=Path, default=Path("outputs/twins"))
    parser.add_argument("--results", type=Path, default=ROOT / "experiments/results/real_twins")
    parser.add_argument("--name", default=None, help="result name (default: the capture)")
    parser.add_argument(
        "--set", nargs="*", default=[], help="imuedge-deblur overrides of every run, e.g. options.hl.lam=1000"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    truth = args.truth_offset
    if truth is None:
        report = ROOT / "experiments/results/real" / args.capture / "tls.json"
        truth = json.loads(report.read_text())["time_offset_s"] if report.is_file() else 0.0
    name = args.name or args.capture
    folder = args.twins / name
    started = time.perf_counter()
    errors = {"scale": args.scale_error, "exposure": args.exposure_error, "bias": tuple(args.bias_error)}
    twin = make_twin(
        args.capture, folder, truth, errors=errors, static=args.static, gain=args.gain, full_size=args.full_size
    )
    if args.offset_error is not None:
        args.offset = f"{truth + args.offset_error:.6f}"
    print(
        f"twin of {args.capture}: {len(twin['frames'])} frames {twin['working_size']}, "
        f"noise σ {twin['noise_sigma']:.4f}, "
        f"offset {1000 * truth:.1f} ms, made in {time.perf_counter() - started:.0f} s"
    )
    methods = {}
    for method in args.methods:
        began = time.perf_counter()
        report = run_method(folder, method, args.offset, folder / "out" / method, args.set, args.static)
        frames = score(folder / "out" / method, twin["sharp"], skipped_as=folder / "images")
        key = "blurred" if method == "blurred" else method
        methods[method] = {
            "frames": frames,
            "residual_blur": report["residual_blur_mean"][key],
            "time_offset_s": report["time_offset_s"],
            "seconds": time.perf_counter() - began,
            "settings": report["settings"],
            "motion_refinement": report.get("motion_refinement"),
            "burst_consistency_mean": report.get("burst_consistency_mean"),
            "burst_consistency_gain": report.get("burst_consistency_gain"),
            "prediction_mean": report.get("prediction_mean"),
            "prediction_gain": report.get("prediction_gain"),
            "residual_blur_per_frame": [frame["residual_blur"] for frame in report["frames"]],
        }
        print(
            f"{method}: PSNR {np.mean([f['psnr'] for f in frames]):.2f} dB, edge F σ1 "
            f"{np.mean([f['edge_f_sigma1'] for f in frames]):.4f} "
            f"σ2 {np.mean([f['edge_f_sigma2'] for f in frames]):.4f}, "
            f"residual blur {methods[method]['residual_blur']:.3f}"
        )
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT
    ).stdout.strip()
    blurred = {"frames": score(folder / "images", twin["sharp"], ".png")}  # the twin's own frames
    setting = (
        f"{len(twin['frames'])} frames ({', '.join(r['bsds'] for r in next(iter(methods.values()))['frames'])}) "
        f"at {'the photo' if args.full_size else 'the working'} size {twin['working_size']} "
        f"(working scale {twin['scale']} of {args.capture}), noise σ "
        f"{twin['noise_sigma']:.4f} (8-bit), gyro scale {twin['gyro_scale']}, true offset {1000 * truth:.1f} ms, "
        f"runs with time_offset={args.offset} {' '.join(args.set)}; "
        f"errors told to the runs: {describe_errors(errors, args.offset_error)}; light x {args.gain:g}; "
        f"commit {commit}, {time.perf_counter() - started:.0f} s."
    )
    result = {
        "capture": args.capture,
        "setting": setting,
        "twin": {k: v for k, v in twin.items() if k != "sharp"},
        "blurred_psnr": float(np.mean([f["psnr"] for f in blurred["frames"]])),
        "methods": methods,
        "commit": commit,
    }
    args.results.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.results / f"{name}.json") as tmp:
        tmp.write_text(json.dumps(result, indent=1) + "\n")
    with atomic_path(args.results / "README.md") as tmp:
        tmp.write_text(table(args.results))
    print(table(args.results))


if __name__ == "__main__":
    main()
