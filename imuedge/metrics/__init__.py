"""Evaluation: the BSDS500 boundary benchmark (ODS, OIS, AP, R50) and alignment of deblurred images.

Independent of the model code: it reads edge maps and BSDS ground truth from files or arrays.
"""

from imuedge.metrics.align import Alignment, align_images, apply_alignment, crop_border, ncc
from imuedge.metrics.bsds import (
    BenchmarkRun,
    BenchmarkSummary,
    ImageCounts,
    average_precision,
    evaluate_files,
    evaluate_folder,
    evaluate_image,
    max_f,
    recall_at_precision,
    run_benchmark,
    summarize,
    thresholds,
)
from imuedge.metrics.io import read_counts, read_ground_truth, read_prediction, write_counts, write_eval_files
from imuedge.metrics.matching import correspond_pixels
from imuedge.metrics.plots import plot_pr_curves
from imuedge.metrics.thinning import bwmorph_thin, seg_to_boundaries

__all__ = [
    "Alignment",
    "BenchmarkRun",
    "BenchmarkSummary",
    "ImageCounts",
    "align_images",
    "apply_alignment",
    "average_precision",
    "bwmorph_thin",
    "correspond_pixels",
    "crop_border",
    "evaluate_files",
    "evaluate_folder",
    "evaluate_image",
    "max_f",
    "ncc",
    "plot_pr_curves",
    "read_counts",
    "read_ground_truth",
    "read_prediction",
    "recall_at_precision",
    "run_benchmark",
    "seg_to_boundaries",
    "summarize",
    "thresholds",
    "write_counts",
    "write_eval_files",
]
