"""Is data generation ever the bottleneck of training?

For each source (dead leaves 128 × 128; BSDS500 256 × 256 patches when the data set is present)
it measures, in one run on this machine:

* data only: training items per second from ``BlurEdgeDataModule`` with 0 and 2 workers;
* model only: training steps per second of the small ``TLSDeblur`` (forward, MSE on every stage,
  backward, Adam) on one fixed batch of 4;
* both: steps per second when the same loop is fed live by the DataModule, with 0 and 2 workers.

Data is not the bottleneck when "both" runs at the model-only rate (ratio ≈ 1). On 2 cores the
worker processes compete with the training process for the same cores, so in-process loading
(0 workers) can be the faster choice there. Run
``python experiments/benchmarks/benchmark_data.py [--steps 30]``; the table is printed and written to
``experiments/results/data_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from imuedge.data import BlurEdgeDataModule
from imuedge.deconv import TLSDeblur
from imuedge.io import atomic_path, markdown_table
from imuedge.paths import bsds500_root

RESULTS = Path(__file__).resolve().parents[1] / "results"


def _module(source: str, workers: int) -> BlurEdgeDataModule:
    lengths = {"train": 4096, "val": 4, "test": 4}
    module = BlurEdgeDataModule(source=source, batch_size=4, num_workers=workers, lengths=lengths, image_size=128)
    module.setup("fit")
    return module


def _data_rate(source: str, workers: int, batches: int) -> float:
    iterator = iter(_module(source, workers).train_dataloader())
    next(iterator)  # worker start-up is not throughput
    start = time.perf_counter()
    for _ in range(batches):
        next(iterator)
    return 4 * batches / (time.perf_counter() - start)


def _train_step(net, optimizer, batch) -> None:
    outputs = net(batch["blurred"], batch["kernel"])
    loss = sum(torch.nn.functional.mse_loss(out, batch["sharp"]) for out in outputs)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()


def _step_rates(source: str, steps: int) -> tuple[float, float, float]:
    """Training steps/s on a fixed batch, then fed live with 0 and with 2 workers."""
    torch.manual_seed(0)
    net = TLSDeblur.from_preset("small")
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-4)
    fixed = next(iter(_module(source, 0).train_dataloader()))
    _train_step(net, optimizer, fixed)  # warm-up
    start = time.perf_counter()
    for _ in range(steps):
        _train_step(net, optimizer, fixed)
    rates = [steps / (time.perf_counter() - start)]
    for workers in (0, 2):
        iterator = iter(_module(source, workers).train_dataloader())
        next(iterator)
        start = time.perf_counter()
        for _ in range(steps):
            _train_step(net, optimizer, next(iterator))
        rates.append(steps / (time.perf_counter() - start))
    return rates[0], rates[1], rates[2]


def run(steps: int) -> list[dict]:
    sources = ["deadleaves"] + (["bsds500"] if (bsds500_root() / "data" / "images").is_dir() else [])
    rows = []
    for source in sources:
        data0 = _data_rate(source, 0, steps)
        data2 = _data_rate(source, 2, steps)
        model_only, live0, live2 = _step_rates(source, steps)
        rows.append(
            {
                "source": source,
                "data_items_per_s_0_workers": round(data0, 1),
                "data_items_per_s_2_workers": round(data2, 1),
                "model_items_per_s": round(4 * model_only, 1),
                "live_items_per_s_0_workers": round(4 * live0, 1),
                "live_items_per_s_2_workers": round(4 * live2, 1),
                "live_over_model_0_workers": round(live0 / model_only, 2),
                "live_over_model_2_workers": round(live2 / model_only, 2),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=30, help="timed batches/steps per case (batch 4)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads of the training process")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rows = run(args.steps)
    columns = list(rows[0])
    table = Table(title="training items per second (batch 4, small TLSDeblur, 2 cores)")
    for column in columns:
        table.add_column(column)
    for row in rows:
        table.add_row(*(str(row[c]) for c in columns))
    Console().print(table)
    lines = [
        f"# Data vs training throughput ({time.strftime('%Y-%m-%d')}, {args.threads} threads, {args.steps} steps)",
        "",
        *markdown_table(columns, ([row[c] for c in columns] for row in rows)),
    ]
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "data_benchmark.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_path(RESULTS / "data_benchmark.json") as tmp:
        tmp.write_text(json.dumps(rows, indent=2) + "\n")
    print(f"wrote {RESULTS / 'data_benchmark.md'} and .json")


if __name__ == "__main__":
    main()
