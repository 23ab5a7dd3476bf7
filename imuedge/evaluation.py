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
   threshold, no hysteresis, for every method alike. The detector's scale is a setting
   (``edge_sigma``, ``edge_kernel_size``; the protocol is Kornia's default σ = 1 on a 5-px
   Gaussian): at σ = 1 Canny fires in texture, which rewards smoothing, at σ = 2 (the scale of the
   BSDS benchmark's own Canny) it does not, so a headline row is scored at both. By default
   (``edge_scale=None``) a map at another σ is divided by that detector's own unit-step response
   (:func:`detector_scale`);
4. the benchmark (:mod:`imuedge.metrics`) scores the maps against every annotator: ODS, OIS, AP,
   R50; PSNR is that of the aligned, cropped estimate.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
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

from imuedge._checks import check_choice, check_number, check_odd_size
from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.io import atomic_path, markdown_table
from imuedge.methods import EVAL_METHODS, make_restorer
from imuedge.metrics import BenchmarkSummary, align_images, apply_alignment, crop_border, evaluate_image, summarize
from imuedge.quality import psnr
from imuedge.threads import ThreadFollower

METHODS = EVAL_METHODS
UNIT_STEP_MAGNITUDE = 2.59
#: The protocol's detector: Kornia's Canny default (σ = 1, a 5-px Gaussian).
EDGE_SIGMA, EDGE_KERNEL_SIZE = 1.0, 5


def detector_kernel_size(sigma: float, kernel_size: int | None = None) -> int:
    """The Gaussian support of the edge map: ``kernel_size``, or 5 at σ = 1 (the protocol) and
    ``2⌈3σ⌉ + 1`` at any other σ when it is ``None``.

    Examples:
        >>> detector_kernel_size(1.0), detector_kernel_size(2.0), detector_kernel_size(2.0, 9)
        (5, 13, 9)
    """
    check_number("edge_sigma", sigma)
    if kernel_size is None:
        return EDGE_KERNEL_SIZE if sigma == EDGE_SIGMA else 2 * math.ceil(3 * sigma) + 1
    return check_odd_size("edge_kernel_size", kernel_size)


def detector_scale(sigma: float = EDGE_SIGMA, kernel_size: int | None = None) -> float:
    """What an edge map is divided by when ``edge_scale`` is ``None``: the protocol's 2.59 for the
    protocol's detector (σ = 1, 5 px; every committed row), else that detector's unit-step response.

    Examples:
        >>> detector_scale(), round(detector_scale(2.0), 3)
        (2.59, 1.504)
    """
    size = detector_kernel_size(sigma, kernel_size)
    if (sigma, size) == (EDGE_SIGMA, EDGE_KERNEL_SIZE):
        return UNIT_STEP_MAGNITUDE
    return unit_step_magnitude(sigma, size)


@functools.lru_cache(maxsize=32)
def unit_step_magnitude(sigma: float = EDGE_SIGMA, kernel_size: int | None = None) -> float:
    """Canny's NMS magnitude on an ideal unit step at this detector scale (2.587 at σ = 1, 5 px).

    Examples:
        >>> round(unit_step_magnitude(), 3), round(unit_step_magnitude(2.0), 3)
        (2.587, 1.504)
    """
    size = detector_kernel_size(sigma, kernel_size)
    step = torch.zeros(1, 1, 4 * size, 4 * size, dtype=torch.float64)
    step[..., 2 * size :] = 1
    magnitude, _ = canny(step, 0.1, 0.2, kernel_size=(size, size), sigma=(sigma, sigma))
    return float(magnitude.max())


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


def edge_map(
    image: torch.Tensor,
    edge_scale: float | None = None,
    edge_sigma: float = EDGE_SIGMA,
    edge_kernel_size: int | None = None,
) -> np.ndarray:
    """Canny NMS magnitude of ``(1, 1, H, W)`` as an ``(H, W)`` map in [0, 1] (module docstring).

    ``edge_sigma`` and ``edge_kernel_size`` set the detector's Gaussian (:func:`detector_kernel_size`);
    ``edge_scale=None`` divides by :func:`detector_scale` (2.59 for the protocol's detector).
    """
    size = detector_kernel_size(edge_sigma, edge_kernel_size)
    scale = detector_scale(edge_sigma, size) if edge_scale is None else edge_scale
    magnitude, _ = canny(
        image.clamp(0, 1).float(),
        low_threshold=0.1,
        high_threshold=0.2,
        kernel_size=(size, size),
        sigma=(edge_sigma, edge_sigma),
    )
    return np.clip(magnitude[0, 0].numpy() / scale, 0, 1)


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
    edge_scale: float | None = None,
    progress: bool = True,
    threads: object = None,
    edge_sigma: float = EDGE_SIGMA,
    edge_kernel_size: int | None = None,
) -> tuple[BenchmarkSummary, dict]:
    """Deblur, align, detect edges and score ``dataset`` (module docstring).

    ``edge_sigma``, ``edge_kernel_size`` and ``edge_scale`` are the edge detector's (:func:`edge_map`);
    the settings used are returned in ``extra["detector"]`` and become columns of :func:`result_row`.

    ``threads="auto"`` re-counts every 5 images the cores that other processes (the scoring
    workers among them) leave free and deblurs with that many torch threads
    (:class:`imuedge.threads.ThreadFollower`); ``None`` or a number leaves torch's setting alone.

    Returns the benchmark summary and ``{"psnr", "psnr_per_image", "shifts", "seconds", "examples"}``
    where ``examples`` holds the first item's blurred image, estimate and edge maps.
    """
    align = {"max_shift": 10, "subpixel": True, "border": 15, **dict(align or {})}
    size = detector_kernel_size(edge_sigma, edge_kernel_size)
    scale = detector_scale(edge_sigma, size) if edge_scale is None else float(edge_scale)
    detector = {"edge_sigma": float(edge_sigma), "edge_kernel_size": size, "edge_scale": round(scale, 4)}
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
            edges = apply_alignment(edge_map(estimate, scale, edge_sigma, size), alignment, order=1)
            # The ground truth is in the sharp image's frame: it is cropped, not shifted.
            truths = [crop_border(t, alignment.crop) for t in _ground_truth(dataset, index, item)]
            psnrs.append(float(psnr(torch.from_numpy(aligned)[None], torch.from_numpy(reference)[None])))
            shifts.append(list(alignment.shift))
            futures.append(pool.submit(evaluate_image, edges, truths, nthresh, name=str(item["image_id"])))
            if index == 0:
                examples = {
                    "blurred": item["blurred"][0].numpy(),
                    "estimate": estimate[0, 0].clamp(0, 1).numpy(),
                    "edges": edges,
                    "truth": truths[0],
                }
        counts = [future.result() for future in futures]
    summary = summarize(counts)
    extra = {
        "psnr": float(np.mean(psnrs)),
        "psnr_per_image": psnrs,
        "shifts": shifts,
        "seconds": round(time.perf_counter() - start, 1),
        "examples": examples,
        "detector": detector,
    }
    return summary, extra


def summary_to_dict(summary: BenchmarkSummary) -> dict:
    values = dataclasses.asdict(summary)
    return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in values.items()}


def summary_from_dict(values: Mapping) -> BenchmarkSummary:
    fields = {f.name for f in dataclasses.fields(BenchmarkSummary)}
    arrays = {"thresholds", "recall", "precision", "f"}
    return BenchmarkSummary(**{k: np.asarray(v) if k in arrays else v for k, v in values.items() if k in fields})


ROW_COLUMNS = (
    "name",
    "method",
    "source",
    "split",
    "error_level",
    "edge_sigma",
    "images",
    "ODS",
    "OIS",
    "AP",
    "R50",
    "PSNR",
)


def result_row(
    name: str, method: str, dataset: SyntheticBlurDataset, summary: BenchmarkSummary, extra: dict, **fields
) -> dict:
    """One results-table row (``ROW_COLUMNS``, the detector's settings and the run's seconds) of
    :func:`evaluate_method`'s output; ``fields`` add columns (e.g. the checkpoint overrides)."""
    row = {
        "name": name,
        "method": method,
        **fields,
        "source": dataset.source,
        "split": dataset.split,
        "error_level": dataset.error_level,
        "kernel_source": dataset.kernel_source,
        **extra["detector"],
        "images": len(summary.names),
        "ODS": round(summary.ods_f, 4),
        "OIS": round(summary.ois_f, 4),
        "AP": round(summary.ap, 4),
        "R50": round(summary.r50, 4),
        "PSNR": round(extra["psnr"], 2),
        "seconds": extra["seconds"],
    }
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
            warnings.warn(
                f"{path}: not an imuedge-eval row (no 'row' and 'summary'); left out of the table", stacklevel=2
            )
    return records


def _cell(column: str, value: object) -> object:
    # The sharp row's PSNR is infinite (stored as 100 dB, the 1e-10 MSE floor): "–" in the table.
    return "–" if column == "PSNR" and isinstance(value, int | float) and value >= 100 else value


def write_row(results_dir: Path, row: dict, summary: BenchmarkSummary) -> Path:
    """Store one method's row (and its curves) as ``<name>.json``; rebuild the folder's tables."""
    path = Path(results_dir) / f"{row['name']}.json"
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps({"row": row, "summary": summary_to_dict(summary)}, indent=1))
    # Rows written before the detector was a setting were all scored at the protocol's σ = 1.
    rows = [{"edge_sigma": EDGE_SIGMA, **record["row"]} for record in _stored_rows(results_dir)]
    lines = markdown_table(ROW_COLUMNS, ([_cell(c, r.get(c, "")) for c in ROW_COLUMNS] for r in rows))
    with atomic_path(Path(results_dir) / "results.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_path(Path(results_dir) / "results.csv") as tmp:
        tmp.write_text(
            "\n".join([",".join(ROW_COLUMNS)] + [",".join(str(r.get(c, "")) for c in ROW_COLUMNS) for r in rows]) + "\n"
        )
    return path


def load_summaries(results_dir: Path) -> tuple[list[BenchmarkSummary], list[str]]:
    stored = _stored_rows(results_dir)
    return [summary_from_dict(s["summary"]) for s in stored], [s["row"]["name"] for s in stored]
