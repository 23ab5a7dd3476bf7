"""Training throughput of every method ``imuedge-train`` trains: ours (TLS) and the competitors.

For each family (``tls``, ``ircnn``, ``fdn``, ``deblurgan_v2``) and its ``small`` preset, built by
``imuedge-train``'s own ``build_module`` from ``conf/``, the script measures

* parameter counts of the ``small`` and ``paper`` presets (DeblurGAN-v2: generator + discriminator);
* the time of one training step (one batch) inside a Lightning ``Trainer``, what ``imuedge-train``
  runs: the method's own ``training_step``, backward, optimiser step(s); for DeblurGAN-v2 one D and
  one G step; for FDN a joint step through all stages, its dearest. Batch 4 of grey 128 × 128
  patches with 33 × 33 kernels; median over the steps after two warm-up steps, and the ratio to
  ours measured in the same run (the machine is shared);
* inference (eval, no gradient) of one 321 × 481 grey image (a BSDS test image size).

Run with ``python experiments/benchmarks/benchmark_competitors.py [--threads 2] [--steps 8]``; the table is
printed and written to ``experiments/results/competitors_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import lightning as L
import torch
from hydra import compose, initialize_config_module
from rich.console import Console
from rich.table import Table
from torch.utils.data import DataLoader, Dataset

from imuedge.io import atomic_path, markdown_table
from imuedge.lit import build_module

RESULTS = Path(__file__).resolve().parents[1] / "results"
FAMILIES = {"tls": "small", "ircnn": "ircnn", "fdn": "fdn", "deblurgan_v2": "deblurgan_v2"}  # family → conf/model
BATCH, SIZE, KERNEL_SIZE = 4, 128, 33


class FixedBatches(Dataset):
    """The same random batch every step: the step time is the model's, not the data's."""

    def __init__(self, steps: int):
        gen = torch.Generator().manual_seed(0)
        kernel = torch.rand(BATCH, 1, KERNEL_SIZE, KERNEL_SIZE, generator=gen)
        self.batch = {
            "blurred": torch.rand(BATCH, 1, SIZE, SIZE, generator=gen),
            "sharp": torch.rand(BATCH, 1, SIZE, SIZE, generator=gen),
            "edges": (torch.rand(BATCH, 1, SIZE, SIZE, generator=gen) > 0.9).float(),
            "kernel": kernel / kernel.sum(dim=(-2, -1), keepdim=True),
        }
        self.steps = steps

    def __len__(self) -> int:
        return self.steps

    def __getitem__(self, index: int) -> dict:
        return self.batch


class StepTimer(L.Callback):
    def __init__(self):
        self.times: list[float] = []

    def on_train_batch_start(self, trainer, module, batch, batch_idx):
        self._start = time.perf_counter()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        self.times.append(time.perf_counter() - self._start)


def build(config: str, preset: str):
    # FDN: no greedy phase, so every timed step is a joint step through all stages (the dearest).
    extra = ["model.greedy_steps=0"] if config == "fdn" else []
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"model={config}", f"model.preset={preset}", *extra])
    return build_module(cfg)


def measure(family: str, steps: int) -> dict:
    torch.manual_seed(0)
    module = build(FAMILIES[family], "small")
    sizes = {p: sum(t.numel() for t in build(FAMILIES[family], p).parameters()) for p in ("small", "paper")}
    timer = StepTimer()
    # One epoch of steps + 2 batches (not max_steps: DeblurGAN-v2's D and G steps count 2 per batch).
    trainer = L.Trainer(
        accelerator="cpu",
        max_epochs=1,
        limit_val_batches=0,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        callbacks=[timer],
        num_sanity_val_steps=0,
    )
    loader = DataLoader(FixedBatches(steps + 2), batch_size=None)
    trainer.fit(module, train_dataloaders=loader)
    step = statistics.median(timer.times[2:])
    module.eval()
    image, kernel = torch.rand(1, 1, 321, 481), torch.full((1, 1, KERNEL_SIZE, KERNEL_SIZE), 1 / KERNEL_SIZE**2)
    with torch.no_grad():
        module(image, kernel)  # warm-up
        start = time.perf_counter()
        module(image, kernel)
        inference = time.perf_counter() - start
    return {
        "family": family,
        "params_small": sizes["small"],
        "params_paper": sizes["paper"],
        "step_s": round(step, 3),
        "patches_per_s": round(BATCH / step, 1),
        "inference_s": round(inference, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=8, help="timed training steps per method")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rows = [measure(family, args.steps) for family in FAMILIES]
    reference = rows[0]["step_s"]
    for row in rows:
        row["step_vs_tls"] = round(row["step_s"] / reference, 2)
    columns = ["family", "params_small", "params_paper", "step_s", "step_vs_tls", "patches_per_s", "inference_s"]
    table = Table(title=f"training step, small presets, batch {BATCH} × 1 × {SIZE}², kernel {KERNEL_SIZE}")
    for column in columns:
        table.add_column(column)
    for row in rows:
        table.add_row(*(f"{row[c]:,}" if isinstance(row[c], int) else str(row[c]) for c in columns))
    Console(width=150).print(table)
    meta = {
        "threads": args.threads,
        "steps": args.steps,
        "torch": torch.__version__,
        "cpu": platform.processor(),
        "cores": os.cpu_count(),
        "load_average": os.getloadavg(),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "competitors_benchmark.json") as tmp:
        tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    lines = [
        f"Training step of each method's small preset inside a Lightning Trainer (batch {BATCH} × 1 × "
        f"{SIZE}², kernel {KERNEL_SIZE}², median of {args.steps} steps after 2 warm-up), {args.threads} "
        f"threads, load average {meta['load_average'][0]:.2f}; inference of one 321 × 481 image.",
        "",
        *markdown_table(columns, ([r[c] for c in columns] for r in rows)),
    ]
    with atomic_path(RESULTS / "competitors_benchmark.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
