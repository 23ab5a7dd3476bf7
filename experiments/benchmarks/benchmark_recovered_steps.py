"""Training throughput with recovered kernels (issue 36, item 3): items per second and steps in a budget.

Two measurements, both printed and written to ``experiments/results/recovered_steps_benchmark.{md,json}``:

1. **Items**, in one process: seconds per BSDS500 training item (256² patch blurred whole, 128²
   crop, calibrated ``handshake`` shake, kernel support 129) with the estimated kernel (the
   reference), with a recovered kernel searched for (no cache), and with a recovered kernel read
   from the delay cache (``data.delay_cache_dir``); the same items in the three rows.
2. **Runs**: steps and wall time of finished ``imuedge-train`` runs (``metrics.json`` and
   ``.hydra/overrides.yaml`` of each run folder given), e.g. the 30-minute runs of
   ``experiments/delay/issue36_variants.sh``. Issue 36 asks for ≥ 1,800 steps in 30 minutes with
   recovered kernels, the step count of the estimated-kernel rows of 2026-12-20 (ours ``loss=none``,
   one thread, two runs at once: 1,800 and 1,769).

    python experiments/benchmarks/benchmark_recovered_steps.py [--items 12] [--threads 1] [RUN_FOLDER ...]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path

import torch
import yaml

from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.io import atomic_path, markdown_table

RESULTS = Path(__file__).resolve().parents[1] / "results"
TARGET_STEPS = 1800
DATA = {
    "source": "bsds500",
    "split": "train",
    "imu": "handshake",
    "kernel_size": 129,
    "crop_size": 128,
    "recenter_kernel": True,
}


def item_rows(count: int) -> list[dict]:
    # Item indices far from the start of epoch 0's order, so no stored delay of a real run is reused.
    indices = [47_000 + 37 * i for i in range(count)]
    with tempfile.TemporaryDirectory() as cache:
        routes = {
            "estimated kernel (reference)": SyntheticBlurDataset(**DATA),
            "recovered, searched (no cache)": SyntheticBlurDataset(**DATA, kernel_source="recovered"),
            "recovered, from the delay cache": SyntheticBlurDataset(
                **DATA, kernel_source="recovered", delay_cache_dir=cache
            ),
        }
        routes["recovered, from the delay cache"].fill_delay_cache(indices, progress=False)
        SyntheticBlurDataset(**DATA)[0]  # warm-up
        times = {name: [] for name in routes}
        for index in indices:  # interleaved, so a change of load hits every route alike
            for name, dataset in routes.items():
                start = time.perf_counter()
                dataset[index]
                times[name].append(time.perf_counter() - start)
    reference = statistics.median(times["estimated kernel (reference)"])
    return [
        {
            "route": name,
            "items": count,
            "s_per_item": round(statistics.median(values), 4),
            "x_reference": round(statistics.median(values) / reference, 2),
        }
        for name, values in times.items()
    ]


def run_rows(folders: list[Path]) -> list[dict]:
    rows = []
    for folder in folders:
        metrics = json.loads((folder / "metrics.json").read_text())
        overrides = yaml.safe_load((folder / ".hydra" / "overrides.yaml").read_text())
        setting = {key: value for key, _, value in (o.partition("=") for o in overrides)}
        minutes = float(metrics["wall_time_s"]) / 60
        rows.append(
            {
                "run": folder.name,
                "kernel_source": setting.get("data.kernel_source", "estimated"),
                "loss": setting.get("loss", "all"),
                "steps": int(metrics["global_step"]),
                "wall_min": round(minutes, 1),
                "steps_per_30_min": round(metrics["global_step"] * 30 / minutes),
                "target_met": metrics["global_step"] * 30 / minutes >= TARGET_STEPS,
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--items", type=int, default=12)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("runs", nargs="*", type=Path, help="finished imuedge-train run folders")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    items, runs = item_rows(args.items), run_rows(args.runs)
    lines = [
        f"# Training throughput with recovered kernels ({platform.node()}, {args.threads} thread(s))",
        "",
        "Seconds per BSDS500 training item, the same items in every row, interleaved:",
        "",
        *markdown_table(tuple(items[0]), ([row[c] for c in items[0]] for row in items)),
    ]
    if runs:
        lines += [
            "",
            f"Finished runs (issue 36's target: ≥ {TARGET_STEPS} steps in 30 minutes):",
            "",
            *markdown_table(tuple(runs[0]), ([row[c] for c in runs[0]] for row in runs)),
        ]
    text = "\n".join(lines) + "\n"
    print(text)
    with atomic_path(RESULTS / "recovered_steps_benchmark.md") as tmp:
        tmp.write_text(text)
    with atomic_path(RESULTS / "recovered_steps_benchmark.json") as tmp:
        tmp.write_text(json.dumps({"threads": args.threads, "items": items, "runs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
