"""Cost of recovering the camera–IMU delay from one 321 × 481 BSDS500 image (issue 22).

Measures, on this machine and in one run, seconds per image of :func:`imuedge.delay.estimate_delay`
for every criterion and refinement, on the first validation images (calibrated `handshake`
shake, error level 1, the data's search of ±75 ms), against the in-run reference of one
Hyper-Laplacian deconvolution of the same image (the cheapest method that uses the kernel).
Target (issue 22): ≤ 1 s per image on 2 cores. Needs ``../shared/BSDS500``.

    python experiments/benchmarks/benchmark_delay.py [--threads 2] [--images 5]

The table is printed and written to ``experiments/results/delay_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import torch

from imuedge.baselines import hyper_laplacian_deconv
from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.delay import estimate_delay
from imuedge.io import atomic_path, markdown_table

RESULTS = Path(__file__).resolve().parents[1] / "results"
VARIANTS = (("consistency", "grid"), ("consistency", "none"), ("consistency", "gradient"), ("likelihood", "grid"))
TARGET_S = 1.0


def _seconds(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def run(images: int) -> list[dict[str, object]]:
    dataset = SyntheticBlurDataset(source="bsds500", split="val", imu="handshake", kernel_size=129)
    items = [dataset[i] for i in range(images)]
    search = dataset.delay_estimator["search"]

    def estimate(item, **options):
        log = (item["log_timestamps"], item["log_gyro"], item["log_accel"], item["intrinsics"])
        return estimate_delay(
            item["blurred"][None], *log, item["exposure_measured"], search=search, depth=2.0, **options
        )

    estimate(items[0])  # warm-up
    reference = statistics.median(
        _seconds(lambda it=it: hyper_laplacian_deconv(it["blurred"][None], it["kernel"][None])) for it in items
    )
    rows = []
    for criterion, refine in VARIANTS:
        options = {"criterion": criterion, "refine": refine}
        times = [_seconds(lambda it=it, o=options: estimate(it, **o)) for it in items]
        seconds = statistics.median(times)
        rows.append(
            {
                "variant": f"{criterion} + {refine}",
                "s_per_image": round(seconds, 3),
                "max_s": round(max(times), 3),
                "vs_hl": round(seconds / reference, 2),
                "meets_target": seconds <= TARGET_S,
            }
        )
    rows.append(
        {
            "variant": "HL deconvolution (reference)",
            "s_per_image": round(reference, 3),
            "max_s": None,
            "vs_hl": 1.0,
            "meets_target": None,
        }
    )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--images", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rows = run(args.images)
    meta = {
        "threads": args.threads,
        "images": args.images,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "date": time.strftime("%Y-%m-%d"),
    }
    header = ["variant", "s / image (median)", "max s", "× one HL deconvolution", "≤ 1 s"]
    keys = ("variant", "s_per_image", "max_s", "vs_hl", "meets_target")
    lines = [
        f"# Delay estimation benchmark ({meta['date']}, {args.threads} threads, {args.images} BSDS500 val images "
        f"321 × 481, torch {meta['torch']})",
        "",
        "Search ±75 ms (the data's at error level 1), coarse step 5 ms, 2 × 3 tiles of 192². "
        "`× one HL deconvolution` = this time / HL's on the same images, in the same run.",
        "",
        *markdown_table(header, ([row[k] for k in keys] for row in rows)),
    ]
    text = "\n".join(lines) + "\n"
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "delay_benchmark.md") as tmp:
        tmp.write_text(text)
    with atomic_path(RESULTS / "delay_benchmark.json") as tmp:
        tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(text)


if __name__ == "__main__":
    main()
