"""One 1080p frame deblurred at the photo's own size against the working scale's path, in one run.

Runs :func:`imuedge.real.deblur_capture` on one frame of a capture (default the DeepGyro SHIELD
burst, 1920 × 1080, frame 3) with the default method and a given time offset (no search, no
burst scores), in these layouts, each ``--repeats`` times, alternating:

* ``bands`` (the defaults: ``deconvolve_at=bands``, ``kernel_fit=image``, ``fast_fft=true``): the
  working scale's output for the coarse band, a deconvolution at the photo's size for the fine one,
  each tile's kernel refitted to the frame first; and the same with the gyro's kernels
  (``kernel_fit=none``);
* ``native``: ``deconvolve_at=native``, kernels drawn at the photo's size, with fast and with exact
  FFT grids (``fast_fft=false``);
* ``working``: ``deconvolve_at=working``, the working scale's correction added to the photo.

It reports the median of each layout's per-frame deblur time (the report's ``deblur_s``: kernels,
rectification, deconvolution, clipped / flat handling) and of the whole call, with the load
average before. Needs ``../shared/real``. Run with
``python experiments/benchmarks/benchmark_native.py [--capture deepgyro_shield] [--frame 3] [--threads 2]
[--repeats 3]``;
the table is printed and written to ``experiments/results/native_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_module

from imuedge.deconv import timed_fft_layouts
from imuedge.io import atomic_path, markdown_table
from imuedge.real.capture import deblur_capture

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "experiments" / "results"
CAPTURES = {
    "deepgyro_shield": ("deepgyro-shield", "experiments/real/deepgyro_shield.yaml", 0.0206),
    "mars_logger": ("mars-logger", "experiments/real/mars_logger.yaml", 0.0),
}
LAYOUTS = {
    "bands (the default: kernel fit, fast grids)": [],
    "bands, the gyro's kernels": ["kernel_fit=none"],
    "native, exact grids": ["deconvolve_at=native", "fast_fft=false"],
    "native": ["deconvolve_at=native"],
    "working": ["deconvolve_at=working"],
}
TARGET_SECONDS = 20.0  # issue 43: a 1920 x 1080 frame with the default method, on 2 cores


def run_once(real: Path, capture: str, frame: int, out: Path, extra: list[str]) -> tuple[float, float]:
    folder, calibration, offset = CAPTURES[capture]
    overrides = [
        f"input={real / folder}",
        f"calibration={ROOT / calibration}",
        f"out={out}",
        f"frames=[{frame}]",
        f"time_offset={offset}",
        "consistency=false",
        *extra,
    ]
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("deblur", overrides=overrides)
    started = time.perf_counter()
    with timed_fft_layouts():
        report = deblur_capture(cfg)
    return float(report["frames"][0]["deblur_s"]), time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--real", type=Path, default=ROOT.parent / "shared" / "real")
    parser.add_argument("--capture", choices=sorted(CAPTURES), default="deepgyro_shield")
    parser.add_argument("--frame", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if not (args.real / CAPTURES[args.capture][0]).is_dir():
        parser.error(f"--real {args.real}: no {CAPTURES[args.capture][0]}/ capture there (../shared/real)")
    torch.set_num_threads(args.threads)
    load = os.getloadavg()[0]
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in LAYOUTS}
    with tempfile.TemporaryDirectory() as scratch:
        for repeat in range(args.repeats):
            for index, (name, extra) in enumerate(LAYOUTS.items()):
                out = Path(scratch) / f"layout{index}_{repeat}"
                times[name].append(
                    run_once(args.real, args.capture, args.frame, out, [*extra, f"threads={args.threads}"])
                )
                print(f"{name} #{repeat + 1}: deblur {times[name][-1][0]:.1f} s, call {times[name][-1][1]:.1f} s")
    rows = []
    for name, values in times.items():
        frame_s = statistics.median(v[0] for v in values)
        rows.append(
            {
                "layout": name,
                "deblur_s_median": round(frame_s, 1),
                "deblur_s_all": [round(v[0], 1) for v in values],
                "call_s_median": round(statistics.median(v[1] for v in values), 1),
                "target_met": frame_s <= TARGET_SECONDS if name != "working" else None,
            }
        )
    header = f"# One 1080p frame at the photo's own size ({args.capture} frame {args.frame})"
    command = (
        f"`python experiments/benchmarks/benchmark_native.py --capture {args.capture} --frame {args.frame} "
        f"--threads {args.threads} --repeats {args.repeats}`: {args.threads} thread(s), load average {load:.2f} "
        f"before; target ≤ {TARGET_SECONDS:g} s per frame for the default method."
    )
    table = markdown_table(list(rows[0]), [list(row.values()) for row in rows])
    text = "\n".join([header, "", command, "", *table]) + "\n"
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "native_benchmark.md") as path:
        path.write_text(text)
    with atomic_path(RESULTS / "native_benchmark.json") as path:
        path.write_text(json.dumps({"command": command, "load_average": load, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
