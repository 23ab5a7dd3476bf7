"""Does a score rank the kernels of one frame as a look does? A gyro-scale sweep, scored three ways.

    python experiments/real/echo_criterion.py INPUT CALIBRATION FRAME --scales 0.7 1.0 1.3 1.7 \
        [--offset 0] [--name mars_frame5]

Frame ``FRAME`` of a capture is deblurred with the default method (hyper-Laplacian, the run's
rectification and tiles) with the gyro rates × each scale, and each output is scored by
- the echoes (:func:`imuedge.real.echoes.tile_echoes`, lower is fewer; one reach for every scale),
- the residual blur (:func:`imuedge.blur_spectra.residual_blur` with each scale's own kernels, as
  the report computes it; nearer 0 is said to be sharper),
and the blurred frame's echoes as the baseline. Writes ``<results>/<name>.json`` and ``.md``
(numbers only: the frames of the shared captures have no licence).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

import torch

from imuedge.blur_spectra import residual_blur
from imuedge.imu.io import scale_rates
from imuedge.io import atomic_path, markdown_table
from imuedge.methods import make_restorer
from imuedge.real.calibration import luminance
from imuedge.real.capture import DeblurRequest, load_frames
from imuedge.real.deblur import frame_kernels, rectified_frame
from imuedge.real.echoes import tile_echoes
from imuedge.real.rolling import blend_tiles

ROOT = Path(__file__).resolve().parents[2]


def sweep(capture: str, calibration: str, frame: int, scales: list[float], offset: float, kernel_size: int) -> list:
    request = DeblurRequest.from_config({"input": capture, "calibration": calibration, "out": "unused"})
    request = DeblurRequest(**{**request.__dict__, "frames": (frame,)})
    loaded = load_frames(request)
    grid, restore, rows = tuple(loaded.settings["grid"]), make_restorer("hl", {}), []
    reach = kernel_size // 2
    for scale in scales:
        log = scale_rates(loaded.sensor_log, scale)
        kernels = frame_kernels(
            log, loaded.capture.frames, frame, loaded.intrinsics, loaded.size, grid, kernel_size, offset, True
        )
        source = rectified_frame(loaded.images[frame], log, loaded.capture.frames, frame, loaded.intrinsics, offset)
        grey = luminance(source).float()
        deblurred = blend_tiles(grey, kernels.float(), restore, kernel_size // 2 + 16).double()
        rows.append(
            {
                "gyro_scale": scale,
                "echoes": float(tile_echoes(deblurred, reach).mean()),
                "echoes_blurred": float(tile_echoes(grey.double(), reach).mean()),
                "residual_blur": float(residual_blur(deblurred, kernels, min(256, *loaded.size)).mean()),
                "residual_blur_blurred": float(residual_blur(grey.double(), kernels, min(256, *loaded.size)).mean()),
            }
        )
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("input")
    parser.add_argument("calibration")
    parser.add_argument("frame", type=int)
    parser.add_argument("--scales", type=float, nargs="+", default=[0.7, 1.0, 1.3, 1.7])
    parser.add_argument("--offset", type=float, default=0.0, help="time_offset, s")
    parser.add_argument("--kernel-size", type=int, default=81, help="kernel support at the working scale (odd)")
    parser.add_argument("--name", required=True)
    parser.add_argument("--results", type=Path, default=ROOT / "experiments/results/real_echoes")
    args = parser.parse_args()
    torch.set_num_threads(1)
    started = time.perf_counter()
    rows = sweep(args.input, args.calibration, args.frame, args.scales, args.offset, args.kernel_size)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT)
    record = {
        "command": "python experiments/real/echo_criterion.py "
        + " ".join([args.input, args.calibration, str(args.frame)])
        + f" --scales {' '.join(map(str, args.scales))} --offset {args.offset} --name {args.name}",
        "commit": commit.stdout.strip(),
        "seconds": round(time.perf_counter() - started, 1),
        "rows": rows,
    }
    args.results.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.results / f"{args.name}.json") as path:
        path.write_text(json.dumps(record, indent=1) + "\n")
    table = markdown_table(
        ["gyro scale", "echoes (hl)", "echoes (blurred)", "residual blur (hl)", "residual blur (blurred)"],
        [
            [r["gyro_scale"], round(r["echoes"], 1), round(r["echoes_blurred"], 1)]
            + [round(r["residual_blur"], 3), round(r["residual_blur_blurred"], 3)]
            for r in rows
        ],
    )
    text = [f"# {args.name}", "", f"`{record['command']}` (commit {record['commit']}, {record['seconds']} s)", ""]
    with atomic_path(args.results / f"{args.name}.md") as path:
        path.write_text("\n".join(text + table) + "\n")


if __name__ == "__main__":
    main()
