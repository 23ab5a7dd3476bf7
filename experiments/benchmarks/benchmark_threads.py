"""Ours' training step on a quiet machine and beside two CPU-burning neighbours (issue 24, item 2).

For each condition (no neighbours; two neighbour processes that this script starts, each a busy
Python loop) the step of ours (``TLSDeblur`` small, learned λ, f-steps padded by 64 px: batch
4 × 128², kernel 33², forward to every estimate, eq. 12 loss, backward, Adam) is timed with

* one torch thread,
* torch's default (one thread per core),
* ``threads: auto`` (:mod:`imuedge.threads`: the cores the neighbours leave free, re-counted as
  the run goes, what ``imuedge-train`` and ``imuedge-eval`` do by default).

Issue 24 asks that the default setting's step beside two busy neighbours be at most 1.5 × the
one-thread step. Run with ``python experiments/benchmarks/benchmark_threads.py [--steps 6]``; the table is
printed and written to ``experiments/results/threads_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
from tools.result_files import current_commit

from imuedge.deconv import TLSDeblur
from imuedge.io import atomic_path, markdown_table
from imuedge.threads import ThreadFollower, resolve_threads

RESULTS = Path(__file__).resolve().parents[1] / "results"
SETTINGS = ("1 thread", "torch default", "threads: auto")


def step_times(setting: str, steps: int) -> tuple[list[float], int]:
    torch.manual_seed(0)
    net = TLSDeblur.from_preset("small", learn_lambdas=True, padding=64)
    optimiser = torch.optim.Adam(net.parameters(), 1e-4)
    gen = torch.Generator().manual_seed(0)
    blurred, sharp = torch.rand(4, 1, 128, 128, generator=gen), torch.rand(4, 1, 128, 128, generator=gen)
    kernel = torch.rand(4, 1, 33, 33, generator=gen)
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    follower = ThreadFollower("auto" if setting == "threads: auto" else 1, every=2)
    threads = {"1 thread": 1, "torch default": os.cpu_count(), "threads: auto": None}[setting]
    torch.set_num_threads(threads if threads is not None else resolve_threads("auto"))
    times = []
    for index in range(steps + 1):
        follower.tick()
        start = time.perf_counter()
        loss = sum((e - sharp).square().mean() for e in net(blurred, kernel))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if index:  # the first step warms up
            times.append(time.perf_counter() - start)
    return times, torch.get_num_threads()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=6)
    parser.add_argument("--neighbours", type=int, default=2)
    args = parser.parse_args()
    os.environ.pop("OMP_NUM_THREADS", None)  # threads: auto honours it; this benchmark measures the policy
    rows = []
    load_before = os.getloadavg()
    for neighbours in (0, args.neighbours):
        burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(neighbours)]
        try:
            time.sleep(1.0 if neighbours else 0.0)
            for setting in SETTINGS:
                times, threads = step_times(setting, args.steps)
                median, slowest = round(statistics.median(times), 3), round(max(times), 3)
                rows.append(
                    {
                        "neighbours": neighbours,
                        "setting": setting,
                        "threads_used": threads,
                        "median_step_s": median,
                        "max_step_s": slowest,
                    }
                )
        finally:
            for burner in burners:
                burner.kill()
                burner.wait()
    for row in rows:
        one = next(r for r in rows if r["neighbours"] == row["neighbours"] and r["setting"] == "1 thread")
        row["vs_1_thread"] = round(row["median_step_s"] / one["median_step_s"], 2)
    columns = list(rows[0])
    lines = markdown_table(columns, ([r[c] for c in columns] for r in rows))
    print("\n".join(lines))
    meta = {
        "cores": os.cpu_count(),
        "torch": torch.__version__,
        "steps": args.steps,
        "date": time.strftime("%Y-%m-%d"),
        "commit": current_commit(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "threads_benchmark.json") as tmp:
        tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    header = [
        f"# Ours' training step beside busy neighbours ({meta['date']}, {meta['cores']} cores, torch {meta['torch']})",
        "",
        f"`python experiments/benchmarks/benchmark_threads.py --steps {args.steps} "
        f"--neighbours {args.neighbours}`: the TLS small "
        "step (learned λ, padding 64, batch 4 × 128², kernel 33²), median of the steps after one warm-up, with no "
        f"neighbour and with {args.neighbours} busy-loop processes started by the script; load average "
        f"{load_before[0]:.2f} before (other work on the machine counts as neighbours too).",
        "",
    ]
    with atomic_path(RESULTS / "threads_benchmark.md") as tmp:
        tmp.write_text("\n".join(header + lines) + "\n")


if __name__ == "__main__":
    main()
