"""Where ours' training step goes, and what the optimised route saves (issue 24, item 1).

Five things, each in this one run (the machine is shared, so only ratios within a run count):

1. **Steps inside a Lightning Trainer** (what ``imuedge-train`` runs), each route in a fresh process,
   interleaved round by round:
   ours (``model=small``) on the *reference* route (every f-step computes its own kernel and filter
   spectra, contiguous convolution weights, the edge loss's blur and Sobel as Kornia's convolutions,
   Adam's plain loop: the code before issue 24), ours on the optimised route (one
   :func:`imuedge.deconv.fstep_plan` per batch shared by the five f-steps, channels-last weights,
   the blur and Sobel from shifted slices, fused Adam), and FDN's small preset (fused Adam
   and channels-last weights too, as every method's networks have since 2026-12-20:
   ``imuedge.nets.init.channels_last``; a joint step through all stages), the reference that issue 24
   measures against, also with the contiguous weights it was timed with before; and two different
   networks, each judged on validation apart: ours without batch norm
   (``+model.overrides.batch_norm=false``) and ours with three stages instead of four
   (``+model.overrides.num_iters=3``). Batch 4 × 1 × 128², kernel 33² (the fixed batch of
   ``benchmark_competitors.py``); ours with learned λ and f-steps padded by 64 px, as issue 24
   measures it and every BSDS500 run trains it.
2. **By stage**: forward + backward of each part of ours' step on the same batch (the f-steps
   with their plan, the four DnCNNs, the four DP-UNets, the four residual convolutions).
3. **By operator**: a ``torch.profiler`` table of the optimised step (self CPU time).
4. **Step by step in one process**: ours (optimised) and FDN small outside the Trainer, one step of
   each in turn, at the run's thread count and at one thread: both see the same load, but FDN runs
   after ours in the same process (item 1 runs each alone, as a user's training does).
5. **Arithmetic**: the floating-point operations of each network's step (convolutions and matrix
   products, forward and backward, ``torch.utils.flop_counter``) and the rate each route reaches.

Run with ``python experiments/benchmarks/benchmark_train_step.py [--threads 1] [--rounds 3] [--steps 6]``;
tables are printed and written to ``experiments/results/train_step_benchmark.{md,json}``.
The float64 equality of the two routes is a test (``tests/test_tls.py``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager, nullcontext
from pathlib import Path

import lightning as L
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
from benchmarks.benchmark_competitors import BATCH, KERNEL_SIZE, SIZE, FixedBatches, StepTimer
from benchmarks.benchmark_physics import median_seconds
from hydra import compose, initialize_config_module
from rich.console import Console
from tools.result_files import current_commit
from torch.profiler import ProfilerActivity, profile
from torch.utils.data import DataLoader
from torch.utils.flop_counter import FlopCounterMode

import imuedge.deconv.tls as tls_module
import imuedge.edges as edges_module
import imuedge.lit as lit_module
from imuedge.deconv import fft_convolve, fft_deconv, fstep_plan
from imuedge.io import atomic_path, markdown_table
from imuedge.lit import build_module
from imuedge.nets import channels_last

RESULTS = Path(__file__).resolve().parents[1] / "results"
# Ours as issue 24 measures it and every BSDS500 run trains it: learned λ, f-steps padded by 64 px
# (a 256² grid on 128² crops). FDN without its greedy phase: every step is a joint one, its dearest.
OVERRIDES = {
    "ours": ["model=small", "+model.overrides.learn_lambdas=true", "+model.overrides.padding=64"],
    "fdn": ["model=fdn", "model.greedy_steps=0"],
}
# A smaller network, not the same one: batch norm off in both of ours' networks (a candidate that has to
# be judged on validation: experiments/results/lr_grid/bsds500_val_batch_norm).
OVERRIDES["ours_no_bn"] = [*OVERRIDES["ours"], "+model.overrides.batch_norm=false"]
# Another: three stages instead of four (experiments/results/lr_grid/bsds500_val_num_iters).
OVERRIDES["ours_3_stages"] = [*OVERRIDES["ours"], "+model.overrides.num_iters=3"]
FAMILY = {
    "ours, reference route": "ours",
    "ours, optimised": "ours",
    "ours, optimised, no batch norm": "ours_no_bn",
    "ours, optimised, 3 stages": "ours_3_stages",
    "FDN small": "fdn",
    "FDN small, contiguous weights (before)": "fdn",
}
ROUTES = tuple(FAMILY)  # timed in this order


def build(family: str) -> L.LightningModule:
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        return build_module(compose("train", overrides=OVERRIDES[family]))


@contextmanager
def contiguous_weights(module: torch.nn.Module):
    """The module's convolution weights contiguous, as every network had them before issue 24."""
    module.to(memory_format=torch.contiguous_format)
    try:
        yield
    finally:
        channels_last(module)


@contextmanager
def reference_route(module: torch.nn.Module):
    """Ours as before issue 24: no shared plan (each f-step makes its own), contiguous weights, the edge
    head's blur and Sobel as Kornia's convolutions, Adam's plain loop."""
    originals = (tls_module.fstep_plan, edges_module._blurred_sobel, lit_module.adam)
    tls_module.fstep_plan = lambda *args, **kwargs: None
    edges_module._blurred_sobel = edges_module.kornia_blurred_sobel
    lit_module.adam = lambda params, **settings: torch.optim.Adam(params, foreach=False, **settings)
    try:
        with contiguous_weights(module):
            yield
    finally:
        tls_module.fstep_plan, edges_module._blurred_sobel, lit_module.adam = originals


#: Routes timed as they were before issue 24; every other route runs the code as it is.
BEFORE = {"ours, reference route": reference_route, "FDN small, contiguous weights (before)": contiguous_weights}


def time_steps(route: str, steps: int) -> list[float]:
    torch.manual_seed(0)
    module = build(FAMILY[route])
    timer = StepTimer()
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
    with BEFORE.get(route, nullcontext)(module):
        trainer.fit(module, train_dataloaders=loader)
    return timer.times[2:]


def _time_steps_with_threads(route: str, steps: int, threads: int) -> list[float]:
    torch.set_num_threads(threads)
    return time_steps(route, steps)


def time_steps_alone(route: str, steps: int, threads: int) -> list[float]:
    """:func:`time_steps` in a fresh process, as a user's training runs: in one process shared with the
    other routes, FDN's step (sensitive to the allocator's state: page faults) swung 0.21-0.49 s."""
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(_time_steps_with_threads, route, steps, threads).result()


def stage_times(net: torch.nn.Module, batch: dict) -> list[dict]:
    """Forward + backward of each part of the step, on the network's own intermediate estimates."""
    blurred, kernel = batch["blurred"], batch["kernel"]
    with torch.no_grad():
        estimates = net(blurred, kernel)
    inputs = [e.detach().requires_grad_() for e in estimates[:-1]]

    def backward(outputs):
        sum(o.sum() for o in outputs).backward()

    def f_steps():
        local = fstep_plan(blurred, kernel, None, net.boundary, net.padding, net.num_tapers)
        outs = [fft_deconv(blurred, kernel, lam=net.initial_lambda(), plan=local)]
        outs += [
            fft_deconv(blurred, kernel, x, x, s.lam_weight(), plan=local)
            for s, x in zip(net.stages, inputs, strict=True)
        ]
        backward(outs)

    def denoisers():
        backward([s.denoiser(x) for s, x in zip(net.stages, inputs, strict=True)])

    def correctors():
        backward([s.corrector(x, x) for s, x in zip(net.stages, inputs, strict=True)])

    def residuals():
        backward([blurred - fft_convolve(x, kernel, "replicate") for x in inputs])

    parts = {
        "f-steps (5 solves, one plan)": f_steps,
        "DnCNN z-steps (4)": denoisers,
        "DP-UNet u-steps (4)": correctors,
        "residual convolutions (4)": residuals,
    }
    rows = [{"part": name, "fwd_bwd_s": round(median_seconds(fn, 5), 4)} for name, fn in parts.items()]
    total = sum(r["fwd_bwd_s"] for r in rows)
    for row in rows:
        row["share"] = f"{100 * row['fwd_bwd_s'] / total:.0f} %"
    return rows


def trainer_free_step(module: L.LightningModule, batch: dict):
    """One training step as the Trainer runs it (the module's loss and optimiser), without a Trainer."""
    optimiser = module.configure_optimizers()
    module.log = lambda *args, **kwargs: None  # no Trainer to log to

    def step() -> None:
        loss = module.training_step(batch, 0)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    return step


def operator_table(module: L.LightningModule, batch: dict, top: int = 12) -> list[dict]:
    """A profile of :func:`trainer_free_step`, by operator."""
    step = trainer_free_step(module, batch)

    step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(3):
            step()
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events)
    return [
        {
            "operator": e.key,
            "self_cpu_ms_per_step": round(e.self_cpu_time_total / 3e3, 1),
            "share": f"{100 * e.self_cpu_time_total / total:.1f} %",
            "calls_per_step": e.count // 3,
        }
        for e in events[:top]
    ]


def step_gflop(family: str, batch: dict) -> float:
    """The arithmetic of one training step of ``family`` in GFLOP: convolutions and matrix products, forward
    and backward (``torch.utils.flop_counter``; FFTs and elementwise operations are not counted)."""
    step = trainer_free_step(build(family), batch)
    with FlopCounterMode(display=False) as counter:
        step()
    return counter.get_total_flops() / 1e9


def alternating_steps(batch: dict, steps: int, threads: list[int]) -> list[dict]:
    """Median step of ours (optimised) and FDN small, one step of each in turn, at each thread count."""
    steps_of = {family: trainer_free_step(build(family), batch) for family in ("ours", "fdn")}

    def step(family: str) -> float:
        start = time.perf_counter()
        steps_of[family]()
        return time.perf_counter() - start

    rows, previous = [], torch.get_num_threads()
    try:
        for count in threads:
            torch.set_num_threads(count)
            times: dict[str, list[float]] = {"ours": [], "fdn": []}
            for index in range(steps + 2):
                for family in times:
                    seconds = step(family)
                    if index >= 2:  # two warm-up steps each
                        times[family].append(seconds)
            ours, fdn = (statistics.median(times[f]) for f in ("ours", "fdn"))
            rows.append(
                {
                    "threads": count,
                    "ours_median_s": round(ours, 3),
                    "fdn_median_s": round(fdn, 3),
                    "ours_vs_fdn": round(ours / fdn, 2),
                }
            )
    finally:
        torch.set_num_threads(previous)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the routes")
    parser.add_argument("--steps", type=int, default=6, help="timed steps per route and round (after 2 warm-up)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()
    times: dict[str, list[float]] = {route: [] for route in ROUTES}
    for _ in range(args.rounds):
        for route in ROUTES:
            times[route] += time_steps_alone(route, args.steps, args.threads)
    fdn = statistics.median(times["FDN small"])
    reference = statistics.median(times["ours, reference route"])
    medians = {route: statistics.median(t) for route, t in times.items()}
    fdn_before = statistics.median(times["FDN small, contiguous weights (before)"])
    steps = [
        {
            "route": route,
            "median_step_s": round(medians[route], 3),
            "min_step_s": round(min(t), 3),
            "vs_fdn": round(medians[route] / fdn, 2),
            "vs_fdn_contiguous": round(medians[route] / fdn_before, 2),
            "vs_reference": round(medians[route] / reference, 2),
            "steps_in_30_min": int(1800 / medians[route]),
        }
        for route, t in times.items()
    ]
    batch = FixedBatches(1).batch
    flops = {family: step_gflop(family, batch) for family in dict.fromkeys(FAMILY.values())}
    arithmetic = [
        {
            "route": route,
            "gflop_per_step": round(flops[FAMILY[route]], 2),
            "vs_fdn_gflop": round(flops[FAMILY[route]] / flops["fdn"], 2),
            "gflop_per_s": round(flops[FAMILY[route]] / medians[route], 1),
        }
        for route in ROUTES
    ]
    module = build("ours")
    stages = stage_times(module.net, batch)
    operators = operator_table(module, batch)
    alternating = alternating_steps(batch, 3 * args.steps, sorted({args.threads, 1}, reverse=True))
    meta = {
        "threads": args.threads,
        "rounds": args.rounds,
        "steps": args.steps,
        "torch": torch.__version__,
        "cpu": platform.processor(),
        "cores": os.cpu_count(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "commit": current_commit(),
        "date": time.strftime("%Y-%m-%d"),
        "batch": f"{BATCH} × 1 × {SIZE}²",
        "kernel": KERNEL_SIZE,
    }
    console = Console(width=150)
    tables = [
        (list(steps[0]), steps),
        (list(stages[0]), stages),
        (list(operators[0]), operators),
        (list(alternating[0]), alternating),
        (list(arithmetic[0]), arithmetic),
    ]
    for columns, rows in tables:
        console.print(*markdown_table(columns, ([r[c] for c in columns] for r in rows)), sep="\n")
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "train_step_benchmark.json") as tmp:
        tmp.write_text(
            json.dumps(
                {
                    "meta": meta,
                    "steps": steps,
                    "stages": stages,
                    "operators": operators,
                    "alternating": alternating,
                    "arithmetic": arithmetic,
                },
                indent=2,
            )
            + "\n"
        )
    lines = [
        f"# Ours' training step: reference route, optimised route (also without batch norm, with 3 stages), FDN small "
        "(channels-last, and contiguous as before) "
        f"({meta['date']}, commit {meta['commit']})",
        "",
        f"`python experiments/benchmarks/benchmark_train_step.py --threads {args.threads} --rounds {args.rounds} "
        f"--steps {args.steps}`; batch {meta['batch']}, kernel {KERNEL_SIZE}², "
        "`model=small` and `model=fdn` inside a Lightning Trainer, each route in a fresh process, "
        f"{args.rounds} interleaved rounds × {args.steps} steps; {args.threads} thread(s), load average "
        f"{load_before[0]:.2f} before, {meta['load_average_after'][0]:.2f} after "
        "(shared machine: ratios within this run count).",
        "",
        "## Steps",
        "",
        *markdown_table(tables[0][0], ([r[c] for c in tables[0][0]] for r in steps)),
        "",
        "## Ours by stage (forward + backward on the same batch)",
        "",
        *markdown_table(tables[1][0], ([r[c] for c in tables[1][0]] for r in stages)),
        "",
        "## Ours by operator (optimised route, torch.profiler, self CPU time)",
        "",
        *markdown_table(tables[2][0], ([r[c] for c in tables[2][0]] for r in operators)),
        "",
        f"## Ours against FDN small in one process, one step of each in turn outside the Trainer "
        f"({3 * args.steps} steps each)",
        "",
        *markdown_table(tables[3][0], ([r[c] for c in tables[3][0]] for r in alternating)),
        "",
        "## Arithmetic per step (convolutions and matrix products, forward and backward; torch.utils.flop_counter)",
        "",
        *markdown_table(tables[4][0], ([r[c] for c in tables[4][0]] for r in arithmetic)),
    ]
    with atomic_path(RESULTS / "train_step_benchmark.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
