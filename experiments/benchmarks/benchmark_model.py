"""Cost of the TLS deblurring network: parameters, training-step time and memory, inference time.

Measures, on this machine, each case in a fresh process (so its peak memory is its own):

* parameter counts of the ``paper`` and ``small`` presets, and a structural check that the paper
  preset is the stated architecture (DnCNN: 17 convolutions, 64 channels, BN in the 15 middle
  layers; DP-UNet: two encoders 64-128-256-256, decoder 12c → 2c, 4c → c, 2c → c; N = 4 stages);
* one training step (forward to all N + 1 estimates, eq. 12 loss, backward, Adam step) at batch 4
  of grayscale 128 × 128 and 256 × 256 patches with 31 × 31 kernels;
* inference (eval, no gradient) of one 321 × 481 grayscale image (a BSDS test image);
* peak resident memory of each case's process, and its growth over the built model.

The paper preset's step at 256 × 256 would need ~20 GB here (the growth measured at 128 × 128, × 4),
more than a shared 23 GB machine should give one run, so by default it is extrapolated from
128 × 128 (convolution cost and activations grow with the pixel count); ``--paper-256`` runs it.
From the small preset's step times the script estimates an epoch: the paper's 48,000 patches at
batch 4 (12,000 steps of 256 × 256) and a CPU-sized one of 2,000 steps of 128 × 128.

The small preset is also timed with one thread: on a 2-core machine shared with other jobs, a
second OpenMP thread that waits for a busy core can make a step slower, not faster.

Run with ``python experiments/benchmarks/benchmark_model.py [--threads 2] [--repeats 5]``; the table is
printed and written to ``experiments/results/model_benchmark.{md,json}``. Times are medians of the
repeats after one warm-up step; the machine is shared, so the load average is recorded too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table
from torch import nn

from imuedge.deconv import TLSDeblur
from imuedge.io import atomic_path, markdown_table
from imuedge.losses import ImageLoss

RESULTS = Path(__file__).resolve().parents[1] / "results"
KERNEL_SIZE = 31
PAPER_EPOCH_STEPS = 48_000 // 4  # §3.4: 48,000 patches of 256 × 256, batch 4
CPU_EPOCH_STEPS = 2_000  # a CPU-sized "epoch" of 128 × 128 patches


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def check_paper_architecture(net: TLSDeblur) -> list[str]:
    """Differences between ``net`` and the paper / Nan & Ji architecture; empty when it matches."""
    problems = []
    if net.num_iters != 4 or net.lambdas != (0.005, 0.5, 0.5, 0.5, 0.5):
        problems.append(f"stages {net.num_iters}, lambdas {net.lambdas}: expected 4 stages, (0.005, 0.5 × 4)")
    for index, stage in enumerate(net.stages):
        convs = [m for m in stage.denoiser.modules() if isinstance(m, nn.Conv2d)]
        norms = [m for m in stage.denoiser.modules() if isinstance(m, nn.BatchNorm2d)]
        if len(convs) != 17 or [c.out_channels for c in convs[:-1]] != [64] * 16 or len(norms) != 15:
            problems.append(f"stage {index} DnCNN: {len(convs)} convs, {len(norms)} BN; expected 17 × 64 ch, 15 BN")
        unet = stage.corrector
        for name in ("residual_path", "image_path"):
            encoder = getattr(unet, name)
            widths = [encoder.inc[-3].out_channels] + [d[-3].out_channels for d in encoder.downs]
            if widths != [64, 128, 256, 256]:
                problems.append(f"stage {index} DP-UNet {name} widths {widths}; expected [64, 128, 256, 256]")
        ups = [(u.conv[0].in_channels, u.conv[-3].out_channels) for u in (unet.up1, unet.up2, unet.up3)]
        if ups != [(768, 128), (256, 64), (128, 64)] or unet.out.out_channels != 1:
            problems.append(f"stage {index} DP-UNet decoder {ups}; expected 12c→2c, 4c→c, 2c→c (c = 64), 1 ch out")
    return problems


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def run_case(case: dict, threads: int) -> dict:
    """One measurement in this process: ``case = {preset, task, size, batch, repeats}``."""
    torch.manual_seed(0)
    torch.set_num_threads(1)  # building: the orthogonal init's QR is slow under thread contention
    net = TLSDeblur.from_preset(case["preset"])
    torch.set_num_threads(threads)
    height, width = case["size"]
    blurred = torch.rand(case["batch"], 1, height, width)
    sharp = torch.rand_like(blurred)
    kernel = torch.rand(case["batch"], 1, KERNEL_SIZE, KERNEL_SIZE)
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    if case["task"] == "train":
        net.train()
        optimizer = torch.optim.Adam(net.parameters(), lr=1e-4)
        loss_fn = ImageLoss()

        def step() -> None:
            loss = loss_fn(net(blurred, kernel), sharp)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    else:
        net.eval()

        def step() -> None:
            with torch.no_grad():
                net(blurred, kernel)

    before = _rss_mb()
    step()  # warm-up (allocator, oneDNN primitives)
    times = []
    for _ in range(case["repeats"]):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    peak = _rss_mb()
    return {
        **case,
        "median_s": statistics.median(times),
        "min_s": min(times),
        "peak_rss_mb": round(peak),
        "step_mb": round(peak - before),
    }


def _in_subprocess(case: dict) -> dict:
    command = [sys.executable, __file__, "--threads", str(case["threads"]), "--case", json.dumps(case)]
    done = subprocess.run(command, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(threads: int, repeats: int, paper_256: bool) -> tuple[list[dict], dict]:
    with torch.device("meta"):  # counts and structure need no initialisation
        paper, small = TLSDeblur.from_preset("paper"), TLSDeblur.from_preset("small")
    problems = check_paper_architecture(paper)
    models = {
        "paper_parameters": parameter_count(paper),
        "small_parameters": parameter_count(small),
        "paper_per_stage": {
            "dncnn": parameter_count(paper.stages[0].denoiser),
            "dp_unet": parameter_count(paper.stages[0].corrector),
        },
        "small_per_stage": {
            "dncnn": parameter_count(small.stages[0].denoiser),
            "dp_unet": parameter_count(small.stages[0].corrector),
        },
        "paper_matches_stated_architecture": not problems,
        "architecture_problems": problems,
    }
    small_threads = [threads] if threads == 1 else [threads, 1]
    cases = []
    for count in small_threads:
        cases += [
            {"preset": "small", "task": "train", "size": [128, 128], "batch": 4, "threads": count, "repeats": repeats},
            {"preset": "small", "task": "train", "size": [256, 256], "batch": 4, "threads": count, "repeats": repeats},
            {"preset": "small", "task": "infer", "size": [321, 481], "batch": 1, "threads": count, "repeats": repeats},
        ]
    cases += [
        {"preset": "paper", "task": "train", "size": [128, 128], "batch": 4, "threads": threads, "repeats": 2},
        {"preset": "paper", "task": "infer", "size": [321, 481], "batch": 1, "threads": threads, "repeats": 2},
    ]
    if paper_256:
        cases.append(
            {"preset": "paper", "task": "train", "size": [256, 256], "batch": 4, "threads": threads, "repeats": 1}
        )
    rows = []
    for case in cases:
        print(
            f"measuring {case['preset']} {case['task']} {case['size']} × {case['batch']}, {case['threads']} thr",
            flush=True,
        )
        rows.append({**_in_subprocess(case), "measured": True})
    if not paper_256:
        base = next(r for r in rows if r["preset"] == "paper" and r["task"] == "train")
        rows.append(
            {
                **base,
                "size": [256, 256],
                "repeats": 0,
                "median_s": 4 * base["median_s"],
                "min_s": 4 * base["min_s"],
                "peak_rss_mb": base["peak_rss_mb"] + 3 * base["step_mb"],
                "step_mb": 4 * base["step_mb"],
                "measured": False,
            }
        )
    estimates = {}
    for count in small_threads:

        def step_s(size: int, count: int = count) -> float:
            return next(
                r["median_s"]
                for r in rows
                if r["preset"] == "small"
                and r["task"] == "train"
                and r["size"] == [size, size]
                and r["threads"] == count
            )

        estimates[f"{count}_thread" + ("s" if count > 1 else "")] = {
            "paper_epoch_steps_256": PAPER_EPOCH_STEPS,
            "paper_epoch_hours": round(PAPER_EPOCH_STEPS * step_s(256) / 3600, 2),
            "cpu_epoch_steps_128": CPU_EPOCH_STEPS,
            "cpu_epoch_minutes": round(CPU_EPOCH_STEPS * step_s(128) / 60, 1),
        }
    models["small_epoch_estimate"] = estimates
    return rows, models


def _cells(row: dict) -> list[str]:
    size = f"{row['batch']} × {row['size'][0]}×{row['size'][1]}"
    task = "train step (fwd+bwd+Adam)" if row["task"] == "train" else "inference (no grad)"
    how = "measured" if row["measured"] else "extrapolated ×4 from 128×128"
    cells = [row["preset"], task, size, str(row["threads"]), f"{row['median_s']:.2f}", f"{row['min_s']:.2f}"]
    return cells + [str(row["peak_rss_mb"]), str(row["step_mb"]), how]


HEADER = ["preset", "task", "batch × size", "threads", "median s", "min s", "peak RSS MB", "growth MB", "how"]


def _epoch_lines(models: dict) -> list[str]:
    lines = []
    for label, epoch in models["small_epoch_estimate"].items():
        lines.append(
            f"Small preset, {label.replace('_', ' ')}: a paper epoch ({epoch['paper_epoch_steps_256']:,} steps of "
            f"4 × 256²) ≈ {epoch['paper_epoch_hours']} h; {epoch['cpu_epoch_steps_128']:,} steps of 4 × 128² ≈ "
            f"{epoch['cpu_epoch_minutes']} min."
        )
    return lines


def write(rows: list[dict], models: dict, meta: dict) -> None:
    lines = [
        f"# Model benchmark ({meta['date']}, torch {meta['torch']}, {meta['machine']}, {meta['cpu_count']} CPUs)",
        "",
        f"Parameters: paper preset {models['paper_parameters']:,} (per stage DnCNN "
        f"{models['paper_per_stage']['dncnn']:,} + DP-UNet {models['paper_per_stage']['dp_unet']:,}), small preset "
        f"{models['small_parameters']:,} (per stage {models['small_per_stage']['dncnn']:,} + "
        f"{models['small_per_stage']['dp_unet']:,}). Paper preset matches the stated architecture: "
        f"{models['paper_matches_stated_architecture']}.",
        "",
        f"Kernels {KERNEL_SIZE}×{KERNEL_SIZE}; times are medians after a warm-up step; load average "
        f"{meta['load_before']} before, {meta['load_after']} after (shared machine).",
        "",
        *markdown_table(HEADER, (_cells(row) for row in rows)),
    ]
    lines += [""] + _epoch_lines(models)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "model_benchmark.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_path(RESULTS / "model_benchmark.json") as tmp:
        tmp.write_text(json.dumps({"meta": meta, "models": models, "rows": rows}, indent=2) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads (default 2)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats of the small preset (paper: 2)")
    parser.add_argument("--paper-256", action="store_true", help="run the paper preset's 256×256 step (~20 GB)")
    parser.add_argument("--case", help=argparse.SUPPRESS)  # internal: one measurement, JSON in and out
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(json.loads(args.case), args.threads)))
        return
    load_before = [round(x, 2) for x in os.getloadavg()]
    rows, models = run(args.threads, args.repeats, args.paper_256)
    meta = {
        "threads": args.threads,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d"),
        "load_before": load_before,
        "load_after": [round(x, 2) for x in os.getloadavg()],
    }
    table = Table(title="imuedge TLSDeblur cost")
    for column in HEADER:
        table.add_column(column)
    for row in rows:
        table.add_row(*_cells(row))
    console = Console()
    console.print(
        f"parameters: paper {models['paper_parameters']:,}, small {models['small_parameters']:,}; "
        f"paper preset matches the stated architecture: {models['paper_matches_stated_architecture']}"
    )
    for problem in models["architecture_problems"]:
        console.print(f"  [red]{problem}[/red]")
    console.print(table)
    for line in _epoch_lines(models):
        console.print(line)
    write(rows, models, meta)
    print(f"wrote {RESULTS / 'model_benchmark.md'} and .json")


if __name__ == "__main__":
    main()
