"""Why the SHIELD frames hold less of the gyro kernels' signature than their twin: the blur, or the scene?

    python experiments/real/residual_by_texture.py [--capture deepgyro_shield]

Scores every tile of every frame of the real capture and of its synthetic twin (``outputs/twins/<capture>``,
made by ``experiments/real/real_twin.py``) with the residual-blur score of the *blurred* frames
(:func:`imuedge.blur_spectra.residual_blur`, the offset search's consistency of a tile with its
gyro kernel), beside each tile's texture (RMS of its grey gradient). The kernels: the run's
(the time offset and kernel support of ``outputs/real/<capture>/hl/report.json``, the calibration
file's gyro scale, scale and grid). If the kernels were wrong, textured real tiles would score below
the twin's; if the scene is to blame, textured real tiles score as the twin's and flat ones lower.

Writes ``experiments/results/real/residual_by_texture.md`` (numbers only).
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

import numpy as np
import torch

from imuedge.blur_spectra import residual_blur, square_tiles, tile_centres
from imuedge.imu.io import load_capture, remap_axes, scale_rates
from imuedge.io import atomic_path, markdown_table
from imuedge.paths import shared_dir
from imuedge.real.calibration import Calibration, luminance, read_frame
from imuedge.real.rolling import tile_kernels

ROOT = Path(__file__).resolve().parents[2]
SOURCES = {"deepgyro_shield": "deepgyro-shield", "mars_logger": "mars-logger"}


def tile_scores(calibration: Calibration, folder: Path, scale: float, frames, offset: float, kernel_size: int, grid):
    """``(residual blur, texture)`` of every tile of ``frames`` of the capture in ``folder``."""
    capture = load_capture(folder, calibration.readout_s, calibration.readout_direction)
    log = scale_rates(remap_axes(capture.imu, calibration.axes or "XYZ"), calibration.gyro_scale)
    scores, textures = [], []
    for index in frames:
        grey = luminance(calibration.undistort(read_frame(capture.images[index], scale))).double()
        size = tuple(grey.shape[-2:])
        tile = max(128, 32 * -(-kernel_size // 32))
        kernels = tile_kernels(
            log, capture.frames, index, calibration.intrinsics(size), size, grid, kernel_size, offset
        )
        scores.append(residual_blur(grey, kernels, tile).flatten().numpy())
        tiles, _ = square_tiles(grey, tile_centres(*size, *grid), tile)
        gy, gx = torch.gradient(tiles[:, 0], dim=(-2, -1))
        textures.append((gx.square() + gy.square()).mean((-2, -1)).sqrt().numpy())
    return np.concatenate(scores), np.concatenate(textures)


def summary(name: str, scores: np.ndarray, textures: np.ndarray) -> list:
    order = np.argsort(textures)
    third = len(order) // 3
    low, high = order[:third], order[-third:]
    correlation = float(np.corrcoef(scores, textures)[0, 1])
    thirds = [float(values[part].mean()) for part in (low, high) for values in (scores, textures)]
    return [
        name,
        len(scores),
        *np.percentile(scores, [10, 50, 90]).round(3),
        round(correlation, 2),
        *(round(value, 3 if i % 2 == 0 else 4) for i, value in enumerate(thirds)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--capture", default="deepgyro_shield", choices=sorted(SOURCES))
    parser.add_argument("--out", type=Path, default=ROOT / "experiments/results/real/residual_by_texture.md")
    args = parser.parse_args()
    torch.set_num_threads(1)
    report = json.loads((Path("outputs/real") / args.capture / "hl" / "report.json").read_text())
    frames, offset, kernel_size = [f["frame"] for f in report["frames"]], report["time_offset_s"], report["kernel_size"]
    grid = tuple(report["grid"])
    real = Calibration.from_yaml(ROOT / f"experiments/real/{args.capture}.yaml")
    twin_folder = Path("outputs/twins") / args.capture
    twin = Calibration.from_yaml(twin_folder / "device.yaml")
    rows = [
        summary(
            "real frames",
            *tile_scores(
                real, shared_dir() / "real" / SOURCES[args.capture], report["scale"], frames, offset, kernel_size, grid
            ),
        ),
        summary("synthetic twin", *tile_scores(twin, twin_folder, 1.0, range(len(frames)), offset, kernel_size, grid)),
    ]
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT)
    header = [
        "frames",
        "tiles",
        "p10",
        "median",
        "p90",
        "corr. with texture",
        "flattest third: score",
        "texture",
        "most textured third: score",
        "texture",
    ]
    lines = [
        f"# Residual blur of the blurred {args.capture} frames, tile by tile, against texture",
        "",
        f"`python experiments/real/residual_by_texture.py --capture {args.capture}` "
        f"(commit {commit.stdout.strip()}): the",
        "blurred frames' residual-blur score per tile (the gyro kernels' spectral signature; high: the kernel",
        "explains the tile's blur) and the tile's texture (RMS grey gradient per pixel), over the frames and tiles",
        f"of the hl report's run (offset {1000 * offset:.1f} ms, kernel support {kernel_size} px, grid {list(grid)}).",
        "",
        *markdown_table(header, rows),
        "",
    ]
    with atomic_path(args.out) as tmp:
        tmp.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
