"""``imuedge-deblur`` end to end on a real capture: today's path against the per-tile reference (issue 24, item 3).

Runs :func:`imuedge.real.deblur_capture` on one capture (default the DeepGyro SHIELD burst at its
calibration file's ¼ scale) twice in this process, with the shipped model:

* **reference**: every tile through the network on its own, every Fourier solve on the exact
  padded grid (``fast_fft=False``), frames in float64: the path before issue 24;
* **today, exact grids** (the default since 2026-12-20): the tiles of one crop size as one batch, batch
  norm folded into the convolutions, frames in float32, the Fourier solves on the reference's exact
  grids (transposed where that is faster, :func:`imuedge.deconv.timed_fft_layouts`);
* **today, fast grids** (``fast_fft=true``): the same, the solves padded to fast FFT sizes.

and reports each run's wall time (and the report's own split of it), and how far each run's
deblurred frames are from the reference's (mean and max absolute difference, in [0, 1] units, of
the written 8-bit frames), with the burst-consistency numbers of each. It needs ``../shared/real``
(the captures are not in the repository). Run with
``python experiments/benchmarks/benchmark_real.py [--capture deepgyro_shield] [--threads 2] [key=value ...]``
(extra ``imuedge-deblur`` settings, e.g. ``scale=1.0`` for full size); the table is printed and
written to ``experiments/results/real_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import torch
from hydra import compose, initialize_config_module

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
from tools.result_files import current_commit

import imuedge.real.capture as capture_module
from imuedge.deconv import timed_fft_layouts
from imuedge.io import atomic_path, markdown_table
from imuedge.threads import check_threads

ROOT = Path(__file__).resolve().parents[2]
RESULTS = Path(__file__).resolve().parents[1] / "results"
CAPTURES = {
    "deepgyro_shield": ("deepgyro-shield", "experiments/real/deepgyro_shield.yaml"),
    "mars_logger": ("mars-logger", "experiments/real/mars_logger.yaml"),
}


DEFAULT_PATH = "today, exact grids"  # what imuedge-deblur runs without settings (fast_fft: false)


@contextmanager
def reference_path():
    """The path before issue 24: one tile per network call, exact FFT grids in the image's layout, batch norm
    as its own layer, frames deblurred in float64 (so the chroma Wiener filter too)."""
    original = capture_module.make_restorer
    original_frame = capture_module.deblur_frame

    def in_float64(image: torch.Tensor, *args, **kwargs) -> torch.Tensor:
        return original_frame(image.double(), *args, **kwargs).float()

    def per_tile(*args, **kwargs):
        restore = original(*args, **{**kwargs, "fast_fft": False, "fuse_batch_norm": False})

        def one_by_one(crops: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
            return torch.cat([restore(crop[None], kernel[None]) for crop, kernel in zip(crops, kernels, strict=True)])

        return one_by_one

    original_layouts = capture_module.timed_fft_layouts
    capture_module.make_restorer, capture_module.deblur_frame = per_tile, in_float64
    capture_module.timed_fft_layouts = functools.partial(timed_fft_layouts, False)  # every grid as it is
    try:
        yield
    finally:
        capture_module.make_restorer, capture_module.deblur_frame = original, original_frame
        capture_module.timed_fft_layouts = original_layouts


def run(real: Path, capture: str, out: Path, extra: list[str], reference: bool) -> tuple[dict, float]:
    folder, calibration = CAPTURES[capture]
    overrides = [f"input={real / folder}", f"calibration={ROOT / calibration}", f"out={out}", "method=tls", *extra]
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("deblur", overrides=overrides)
    start = time.perf_counter()
    if reference:
        with reference_path():
            report = capture_module.deblur_capture(cfg)
    else:
        report = capture_module.deblur_capture(cfg)
    return report, time.perf_counter() - start


def frame_difference(a: Path, b: Path) -> tuple[float, float]:
    diffs = []
    for path in sorted(a.glob("*_deblurred.png")):
        one = cv2.imread(str(path), cv2.IMREAD_UNCHANGED).astype(np.float64)
        two = cv2.imread(str(b / path.name), cv2.IMREAD_UNCHANGED).astype(np.float64)
        diffs.append(np.abs(one - two) / (255.0 if one.max() <= 255 else 65535.0))
    return float(np.mean([d.mean() for d in diffs])), float(max(d.max() for d in diffs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--real", type=Path, default=ROOT.parent / "shared" / "real")
    parser.add_argument("--capture", choices=sorted(CAPTURES), default="deepgyro_shield")
    parser.add_argument("--threads", default="2", help="torch threads, or auto (imuedge-deblur's default)")
    parser.add_argument("settings", nargs="*", help="extra imuedge-deblur settings, e.g. scale=1.0")
    args = parser.parse_args()
    if not (args.real / CAPTURES[args.capture][0]).is_dir():
        parser.error(f"--real {args.real}: no {CAPTURES[args.capture][0]}/ capture there (../shared/real)")
    # None for auto: the command's own policy (the free cores, counted before every frame).
    threads = check_threads(args.threads if args.threads == "auto" else int(args.threads))
    if threads is not None:
        torch.set_num_threads(threads)
    load_before = os.getloadavg()
    rows, reports = [], {}
    paths = {
        "reference": ["fast_fft=false"],
        "today, exact grids": ["fast_fft=false"],
        "today, fast grids": ["fast_fft=true"],
    }
    with tempfile.TemporaryDirectory() as scratch:
        outs = {name: Path(scratch) / f"path{i}" for i, name in enumerate(paths)}
        for name, settings in paths.items():
            extra = [f"threads={args.threads}", *args.settings, *settings]
            report, wall = run(args.real, args.capture, outs[name], extra, name == "reference")
            reports[name] = report
            consistency = report["burst_consistency_mean"]["tls"]
            frames = len(report["frames"])
            rows.append(
                {
                    "path": name,
                    "wall_s": round(wall, 1),
                    "offset_search_s": report["timing_s"]["time_offset"],
                    "frames": frames,
                    "s_per_frame": round(wall / frames, 1),
                    "burst_ncc": round(consistency["ncc"], 4),
                    "burst_edge_f": round(consistency["edge_f"], 4),
                }
            )
        for row in rows:
            row["vs_reference"] = round(row["wall_s"] / rows[0]["wall_s"], 2)
            mean, largest = frame_difference(outs[row["path"]], outs["reference"])
            row["mean_abs_diff"], row["max_abs_diff"] = round(mean, 6), round(largest, 4)
    default = next(row for row in rows if row["path"] == DEFAULT_PATH)  # the default's, for the json
    mean_diff, max_diff = default["mean_abs_diff"], default["max_abs_diff"]
    columns = list(rows[0])
    lines = markdown_table(columns, ([r.get(c) for c in columns] for r in rows))
    print("\n".join(lines))
    meta = {
        "capture": args.capture,
        "settings": args.settings,
        "threads": args.threads,
        "cores": os.cpu_count(),
        "working_size": reports[DEFAULT_PATH]["working_size"],
        "output_size": reports[DEFAULT_PATH]["output_size"],
        "kernel_size": reports[DEFAULT_PATH]["kernel_size"],
        "grid": reports[DEFAULT_PATH]["grid"],
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "date": time.strftime("%Y-%m-%d"),
        "commit": current_commit(),
        "default_path": DEFAULT_PATH,
        "mean_abs_diff": mean_diff,
        "max_abs_diff": max_diff,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    stem = (
        "real_benchmark"
        if not args.settings
        else "real_benchmark_" + "_".join(s.replace("=", "") for s in args.settings)
    )
    with atomic_path(RESULTS / f"{stem}.json") as tmp:
        tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    header = [
        f"# imuedge-deblur on {args.capture}: today's path against the per-tile reference ({meta['date']})",
        "",
        f"`python experiments/benchmarks/benchmark_real.py --capture {args.capture} --threads {args.threads}"
        + "".join(f" {s}" for s in args.settings)
        + f"`: shipped model, working size {meta['working_size']}, "
        f"output {meta['output_size']}, tiles {meta['grid']}, kernel {meta['kernel_size']} px; "
        f"{args.threads} thread(s) on {meta['cores']} cores, load average {load_before[0]:.2f} before. "
        "Wall time of the whole `deblur_capture` (offset search, kernels, deblurring, native-size output, "
        "burst consistency); imports excluded.",
        "",
    ]
    footer = [
        "",
        "Differences: the deblurred frames of each path against the reference's (8-bit frames, "
        "[0, 1] units; one 8-bit step is 0.0039). The exact grids compute what the reference does "
        "(batching, the folded batch norm, float32 frames and transposed grids change only rounding); "
        "the fast FFT grids change the solution slightly near each tile's border.",
    ]
    with atomic_path(RESULTS / f"{stem}.md") as tmp:
        tmp.write_text("\n".join(header + lines + footer) + "\n")


if __name__ == "__main__":
    main()
