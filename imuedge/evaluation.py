"""Score a deblurring method on a synthetic test set with the BSDS boundary benchmark (paper §4).

Protocol, the same for every method (every row of a results table):

1. each test item (blurred image, estimated kernel, sharp image, ground-truth boundaries) is
   deblurred by the method (``sharp`` and ``blurred`` are the two references);
2. the estimate is aligned to the sharp image (integer then sub-pixel shift maximising the
   correlation, :func:`imuedge.metrics.align_images`) and a border is cut; the edge map and the
   ground truth get the same shift and crop;
3. the edge map is Kornia's Canny non-maximum-suppressed gradient magnitude divided by
   ``edge_scale`` (2.59 = the response to a unit step, so a map value is the contrast of the
   edge) and clipped to [0, 1]. The benchmark's thresholds then act as Canny's threshold: one
   threshold, no hysteresis, for every method alike;
4. the benchmark (:mod:`imuedge.metrics`) scores the maps against every annotator: ODS, OIS, AP,
   R50; PSNR is that of the aligned, cropped estimate.
"""

from __future__ import annotations

import dataclasses
import json
import time
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import torch
from kornia.filters import canny
from rich.progress import track

from imuedge._checks import check_choice
from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.io import atomic_path, markdown_table
from imuedge.methods import EVAL_METHODS, make_restorer
from imuedge.metrics import BenchmarkSummary, align_images, apply_alignment, crop_border, evaluate_image, summarize
from imuedge.quality import psnr
from imuedge.threads import ThreadFollower

METHODS = EVAL_METHODS
UNIT_STEP_MAGNITUDE = 2.59


def make_method(
    method: str,
    options: Mapping | None = None,
    checkpoint: str | None = None,
    checkpoint_overrides: Mapping | None = None,
) -> Callable:
    """A function ``(blurred (1,1,H,W), kernel (1,1,k,k), sharp) → estimate (1,1,H,W)``.

    ``sharp`` is the oracle row; every other method is the restorer of
    :func:`imuedge.methods.make_restorer` (``checkpoint_overrides`` replace hyperparameters stored
    in the checkpoint, e.g. ``{"final_sigma": 10}`` for IRCNN).
    """
    check_choice("method", method, METHODS)
    if method == "sharp":
        return lambda blurred, kernel, sharp: sharp
    restore = make_restorer(method, options, checkpoint, checkpoint_overrides)
    return lambda blurred, kernel, sharp: restore(blurred, kernel)


def edge_map(image: torch.Tensor, edge_scale: float = UNIT_STEP_MAGNITUDE) -> np.ndarray:
    """Canny NMS magnitude of ``(1, 1, H, W)`` as an ``(H, W)`` map in [0, 1] (module docstring)."""
    magnitude, _ = canny(image.clamp(0, 1).float(), low_threshold=0.1, high_threshold=0.2)
    return np.clip(magnitude[0, 0].numpy() / edge_scale, 0, 1)


def _ground_truth(dataset: SyntheticBlurDataset, index: int, item: dict) -> list[np.ndarray]:
    """Every annotator's boundary map (BSDS500), or the exact dead-leaves boundaries."""
    if dataset.source == "bsds500":
        from imuedge.data import bsds

        path = bsds.truth_path(dataset.root, dataset.split, dataset.ids[index])
        return list(bsds.read_boundaries(path))
    return [item["edges"][0].numpy() > 0.5]


def evaluate_method(
    dataset: SyntheticBlurDataset,
    method: Callable,
    limit: int | None = None,
    nthresh: int = 99,
    workers: int = 2,
    align: Mapping | None = None,
    edge_scale: float = UNIT_STEP_MAGNITUDE,
    progress: bool = True,
    threads: object = None,
) -> tuple[BenchmarkSummary, dict]:
    """Deblur, align, detect edges and score ``dataset`` (module docstring).

    ``threads="auto"`` re-counts every 5 images the cores that other processes (the scoring
    workers among them) leave free and deblurs with that many torch threads
    (:class:`imuedge.threads.ThreadFollower`); ``None`` or a number leaves torch's setting alone.

    Returns the benchmark summary and ``{"psnr", "psnr_per_image", "shifts", "seconds", "examples"}``
    where ``examples`` holds the first item's blurred image, estimate and edge maps.
    """
    align = {"max_shift": 10, "subpixel": True, "border": 15, **dict(align or {})}
    count = len(dataset) if limit is None else min(limit, len(dataset))
    start = time.perf_counter()
    psnrs, shifts, futures, examples = [], [], [], {}
    follower = ThreadFollower(threads, every=5)
    with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=get_context("spawn")) as pool:
        indices = range(count)
        for index in track(indices, description="deblurring + scoring") if progress else indices:
            follower.tick()
            item = dataset[index]
            with torch.no_grad():
                estimate = method(item["blurred"][None], item["kernel"][None], item["sharp"][None])
            estimate = estimate.detach().float().cpu()
            sharp = item["sharp"][0].numpy()
            aligned, reference, alignment = align_images(estimate[0, 0].numpy(), sharp, **align)
            edges = apply_alignment(edge_map(estimate, edge_scale), alignment, order=1)
            # The ground truth is in the sharp image's frame: it is cropped, not shifted.
            truths = [crop_border(t, alignment.crop) for t in _ground_truth(dataset, index, item)]  # fmt: skip
            psnrs.append(float(psnr(torch.from_numpy(aligned)[None], torch.from_numpy(reference)[None])))
            shifts.append(list(alignment.shift))
            futures.append(pool.submit(evaluate_image, edges, truths, nthresh, name=str(item["image_id"])))
            if index == 0:
                examples = {"blurred": item["blurred"][0].numpy(), "estimate": estimate[0, 0].clamp(0, 1).numpy(),
                            "edges": edges, "truth": truths[0]}  # fmt: skip
        counts = [future.result() for future in futures]
    summary = summarize(counts)
    extra = {"psnr": float(np.mean(psnrs)), "psnr_per_image": psnrs, "shifts": shifts,
             "seconds": round(time.perf_counter() - start, 1), "examples": examples}  # fmt: skip
    return summary, extra


def summary_to_dict(summary: BenchmarkSummary) -> dict:
    values = dataclasses.asdict(summary)
    return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in values.items()}


def summary_from_dict(values: Mapping) -> BenchmarkSummary:
    fields = {f.name for f in dataclasses.fields(BenchmarkSummary)}
    arrays = {"thresholds", "recall", "precision", "f"}
    return BenchmarkSummary(**{k: np.asarray(v) if k in arrays else v for k, v in values.items() if k in fields})


ROW_COLUMNS = ("name", "method", "source", "split", "error_level", "images", "ODS", "OIS", "AP", "R50", "PSNR")


def result_row(name: str, method: str, dataset: SyntheticBlurDataset, summary: BenchmarkSummary, extra: dict,
               **fields) -> dict:  # fmt: skip
    """One results-table row (``ROW_COLUMNS`` and the run's seconds) of :func:`evaluate_method`'s output;
    ``fields`` add columns (e.g. the checkpoint overrides)."""
    row = {"name": name, "method": method, **fields, "source": dataset.source, "split": dataset.split,
           "error_level": dataset.error_level, "images": len(summary.names),
           "ODS": round(summary.ods_f, 4), "OIS": round(summary.ois_f, 4), "AP": round(summary.ap, 4),
           "R50": round(summary.r50, 4), "PSNR": round(extra["psnr"], 2), "seconds": extra["seconds"]}  # fmt: skip
    return row


def _stored_rows(results_dir: Path) -> list[dict]:
    """The ``{"row", "summary"}`` records of a results folder, in name order.

    Not the hidden temporary files of a row being written by another job into the same folder,
    and not other JSON files kept there (they are left alone, with a warning).
    """
    records = []
    for path in sorted(Path(results_dir).glob("*.json")):
        if path.name.startswith("."):
            continue
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            record = None
        if isinstance(record, dict) and {"row", "summary"} <= set(record):
            records.append(record)
        else:
            warnings.warn(f"{path}: not an imuedge-eval row (no 'row' and 'summary'); left out of the table",
                          stacklevel=2)  # fmt: skip
    return records


def _cell(column: str, value: object) -> object:
    # The sharp row's PSNR is infinite (stored as 100 dB, the 1e-10 MSE floor): "–" in the table.
    return "–" if column == "PSNR" and isinstance(value, int | float) and value >= 100 else value


def write_row(results_dir: Path, row: dict, summary: BenchmarkSummary) -> Path:
    """Store one method's row (and its curves) as ``<name>.json``; rebuild the folder's tables."""
    path = Path(results_dir) / f"{row['name']}.json"
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps({"row": row, "summary": summary_to_dict(summary)}, indent=1))
    rows = [record["row"] for record in _stored_rows(results_dir)]
    lines = markdown_table(ROW_COLUMNS, ([_cell(c, r.get(c, "")) for c in ROW_COLUMNS] for r in rows))
    with atomic_path(Path(results_dir) / "results.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_path(Path(results_dir) / "results.csv") as tmp:
        tmp.write_text("\n".join([",".join(ROW_COLUMNS)] + [",".join(str(r.get(c, "")) for c in ROW_COLUMNS)
                                                            for r in rows]) + "\n")  # fmt: skip
    return path


def load_summaries(results_dir: Path) -> tuple[list[BenchmarkSummary], list[str]]:
    stored = _stored_rows(results_dir)
    return [summary_from_dict(s["summary"]) for s in stored], [s["row"]["name"] for s in stored]
