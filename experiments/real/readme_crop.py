"""The README's crop at 2×: a rolling-shutter photo blurred by a known shake, beside imuedge-deblur's default output.

    python experiments/real/readme_crop.py [--out docs/assets/readme_crop.png]

Neither shared capture may be published (no licence) and images made from them may not be
committed, so the picture is a synthetic capture made here from the project's own data: a
dead-leaves scene (:mod:`imuedge.data.deadleaves`, grey) 270 × 480 px, the SHIELD capture's geometry at
its working scale (f = 390 px, 24.5 ms rolling-shutter readout top to bottom, 33 ms exposures),
blurred exactly line by line (:func:`imuedge.real.rolling.frame_blur`) by a smooth hand shake written
here (sums of sines at 5–13 Hz, about 2 rad/s), stored as 8-bit PNG with the SHIELD frames' noise
(σ 0.0022), 3 frames. ``imuedge-deblur`` runs on that folder as a user would (its defaults: HL,
time offset estimated, rolling shutter rectified; ``scale=1``: the frames are already at the working
size). The crop (the frame's 120 × 160 px with the most edges) is shown at 2× (nearest), blurred |
deblurred | sharp, with each whole frame's PSNR against the sharp scene (16-px border left out).

Writes the PNG and ``experiments/results/readme_crop.json`` (numbers, command, commit).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
from pathlib import Path

import cv2
import numpy as np
import torch
from hydra import compose, initialize_config_module

from imuedge.data.deadleaves import dead_leaves
from imuedge.imu.io import FrameTimes, IMULog, write_deepgyro_timing
from imuedge.io import atomic_path
from imuedge.real.calibration import Calibration
from imuedge.real.capture import deblur_capture
from imuedge.real.outputs import write_image
from imuedge.real.rolling import frame_blur

ROOT = Path(__file__).resolve().parents[2]
HEIGHT, WIDTH, FOCAL, READOUT, EXPOSURE, NOISE, FRAMES, BORDER = 270, 480, 390.0, 0.0245, 0.033, 0.0022, 3, 16
CROP = (120, 160)


def shake(duration: float = 0.6, rate_hz: float = 200.0) -> IMULog:
    """A smooth hand shake: each axis a sum of two sines (5–13 Hz), about 2 rad/s on x and y."""
    time = np.arange(0.0, duration, 1 / rate_hz)
    rates = np.stack(
        (
            1.6 * np.sin(2 * np.pi * 6 * time + 0.4) + 0.8 * np.sin(2 * np.pi * 11 * time),
            1.2 + 1.4 * np.sin(2 * np.pi * 8 * time + 1.3),
            0.3 * np.sin(2 * np.pi * 5 * time) + 0.15 * np.cos(2 * np.pi * 13 * time),
        ),
        axis=1,
    )
    return IMULog(time, rates)


def write_capture(folder: Path, seed: int = 3) -> dict[str, np.ndarray]:
    """A DeepGyro-layout capture in ``folder`` (module docstring); returns each frame's sharp scene."""
    rng = np.random.default_rng(seed)
    log = shake()
    frames = FrameTimes(0.12 + np.arange(FRAMES) * 0.12, EXPOSURE, READOUT)
    calibration = {
        "image_size": [HEIGHT, WIDTH],
        "fx": FOCAL,
        "fy": FOCAL,
        "cx": (WIDTH - 1) / 2,
        "cy": (HEIGHT - 1) / 2,
        "axes": "XYZ",
        "readout_s": READOUT,
    }
    intrinsics = Calibration.from_mapping(calibration).intrinsics((HEIGHT, WIDTH))
    sharp = {}
    for index in range(FRAMES):
        scene = dead_leaves(WIDTH, rng)[0][:HEIGHT].astype(np.float64)
        blurred = frame_blur(torch.from_numpy(scene)[None, None], log, frames, index, intrinsics)[0, 0].numpy()
        stem = f"{index + 1:04d}"
        write_image(folder / "images" / f"{stem}.png", blurred + rng.normal(0, NOISE, blurred.shape))
        sharp[stem] = scene
    write_deepgyro_timing(folder, frames, log)
    (folder / "device.yaml").write_text(json.dumps({**calibration, "deblur": {"scale": 1.0}}) + "\n")
    return sharp


def _grey(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise FileNotFoundError(f"could not read {path}")
    return image.astype(np.float64) / 255


def psnr(image: np.ndarray, sharp: np.ndarray) -> float:
    inner = (slice(BORDER, -BORDER), slice(BORDER, -BORDER))
    return 10 * math.log10(1 / float(np.mean((image[inner] - sharp[inner]) ** 2)))


def busiest_crop(sharp: np.ndarray) -> tuple[int, int]:
    """Top-left corner of the ``CROP`` window of ``sharp`` with the most gradient energy (inside the border)."""
    gy, gx = np.gradient(sharp)
    energy = cv2.boxFilter(np.hypot(gx, gy), -1, (CROP[1], CROP[0]), normalize=True, borderType=cv2.BORDER_CONSTANT)
    half = (CROP[0] // 2, CROP[1] // 2)
    inner = energy[BORDER + half[0] : -BORDER - half[0], BORDER + half[1] : -BORDER - half[1]]
    y, x = np.unravel_index(int(np.argmax(inner)), inner.shape)
    return BORDER + int(y), BORDER + int(x)


def panel(columns: list[tuple[str, np.ndarray]], corner: tuple[int, int]) -> np.ndarray:
    top, left = corner
    tiles = []
    for title, image in columns:
        crop = image[top : top + CROP[0], left : left + CROP[1]]
        tile = cv2.resize(
            (np.clip(crop, 0, 1) * 255).round().astype(np.uint8), None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST
        )
        tile = cv2.cvtColor(tile, cv2.COLOR_GRAY2BGR)
        cv2.rectangle(tile, (0, 0), (tile.shape[1], 26), (0, 0, 0), -1)
        cv2.putText(tile, title, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(tile)
    gap = np.full((tiles[0].shape[0], 4, 3), 255, np.uint8)
    return np.concatenate([piece for tile in tiles for piece in (tile, gap)][:-1], axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs/assets/readme_crop.png")
    parser.add_argument("--work", type=Path, default=Path("outputs/readme_crop"))
    parser.add_argument("--results", type=Path, default=ROOT / "experiments/results/readme_crop.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    sharp = write_capture(args.work / "capture")
    overrides = [
        f"input={args.work / 'capture'}",
        f"calibration={args.work / 'capture' / 'device.yaml'}",
        f"out={args.work / 'out'}",
        "threads=1",
        "overwrite=true",  # a rerun replaces its own outputs
    ]
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        report = deblur_capture(compose("deblur", overrides=overrides))
    rows = []
    for stem, scene in sharp.items():
        blurred = _grey(args.work / "capture" / "images" / f"{stem}.png")
        deblurred = _grey(args.work / "out" / f"{stem}_deblurred.png")
        rows.append({"frame": stem, "blurred_psnr": psnr(blurred, scene), "deblurred_psnr": psnr(deblurred, scene)})
    shown = rows[0]["frame"]
    corner = busiest_crop(sharp[shown])
    picture = panel(
        [
            (f"blurred {rows[0]['blurred_psnr']:.1f} dB", _grey(args.work / "capture" / "images" / f"{shown}.png")),
            (
                f"imuedge-deblur ({report['method']}) {rows[0]['deblurred_psnr']:.1f} dB",
                _grey(args.work / "out" / f"{shown}_deblurred.png"),
            ),
            ("sharp", sharp[shown]),
        ],
        corner,
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out) as tmp:
        if not cv2.imwrite(str(tmp), picture):
            raise OSError(f"could not write {args.out}")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT)
    result = {
        "command": "python experiments/real/readme_crop.py",
        "commit": commit.stdout.strip(),
        "method": report["method"],
        "time_offset_s": report["time_offset_s"],
        "time_offset_observable": report.get("time_offset_observable"),
        "crop": {"frame": shown, "top_left": list(corner), "size": list(CROP)},
        "frames": rows,
        "blurred_psnr_mean": float(np.mean([r["blurred_psnr"] for r in rows])),
        "deblurred_psnr_mean": float(np.mean([r["deblurred_psnr"] for r in rows])),
        "run_s": report["timing_s"]["total"],
    }
    with atomic_path(args.results) as tmp:
        tmp.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "frames"}, indent=1))


if __name__ == "__main__":
    main()
