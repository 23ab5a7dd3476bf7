"""The BSDS500 boundary benchmark: per-image counts and the dataset summary (ODS, OIS, AP, R50).

Per image (``evaluation_bdry_image.m``), at each threshold ``t`` of
``linspace(1/(n+1), 1 - 1/(n+1), n)``: the machine map ``pb >= t`` is thinned
(``bwmorph thin``), matched one-to-one against every annotator on its own within
``0.0075 ×`` the image diagonal (:mod:`imuedge.metrics.matching`), and counted as

* ``sumR = Σ_g nnz(GT_g)`` and ``cntR = Σ_g`` matched GT pixels (summed over annotators);
* ``sumP = nnz(bmap)`` and ``cntP = nnz(∪_g matched machine pixels)``.

The summary (``collect_eval_bdry.m``; R50 from Dollár's ``edgesEvalDir.m``):

* ODS: the counts summed over images give R, P per threshold; the best F with linear
  interpolation between neighbouring thresholds (100 steps, the first strict maximum wins);
* OIS: per image the first threshold of largest (discrete) F; its counts are summed over images;
* AP: ``interp1(unique(R), P, 0:0.01:1)``, NaN → 0, summed × 0.01;
* R50: the recall at precision ``max(min P, 0.5)`` on the dataset curve (NaN when P never reaches it).
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from imuedge.metrics.counts import ImageCounts
from imuedge.metrics.io import (
    find_pairs,
    read_ground_truth,
    read_prediction,
    write_counts,
    write_eval_files,
    write_summary_json,
)
from imuedge.metrics.matching import DEFAULT_MAX_DIST, PixelMatcher, dilate_disc, pixel_coordinates, resolve_solver
from imuedge.metrics.thinning import bwmorph_thin

DEFAULT_NTHRESH = 99


def thresholds(nthresh: int = DEFAULT_NTHRESH) -> np.ndarray:
    """The benchmark's thresholds, MATLAB ``linspace(1/(n+1), 1-1/(n+1), n)`` bit for bit.

    MATLAB computes ``d1 + (k·(d2-d1))/(n-1)`` and sets the ends exactly; NumPy's ``linspace``
    multiplies by the step instead, which can differ in the last bit, and 8-bit maps hit some
    thresholds exactly (51/255 = 0.2), so the order of operations matters.

    Returns:
        ``(nthresh,)`` float64 array (0.01 … 0.99 for the default 99).
    """
    if isinstance(nthresh, bool) or not isinstance(nthresh, int | np.integer) or nthresh < 1:
        raise ValueError(f"nthresh must be a positive int, got {nthresh!r}")
    d1 = 1.0 / (nthresh + 1)
    d2 = 1.0 - 1.0 / (nthresh + 1)
    if nthresh == 1:
        return np.array([d2])  # MATLAB linspace(a, b, 1) is b
    n1 = nthresh - 1
    out = d1 + (np.arange(nthresh, dtype=np.float64) * (d2 - d1)) / n1
    out[0], out[-1] = d1, d2
    return out


def f_measure(recall, precision):
    """``2PR / (P + R)``, 0 where ``P + R = 0`` (as the original's ``fmeasure``)."""
    recall = np.asarray(recall, dtype=np.float64)
    precision = np.asarray(precision, dtype=np.float64)
    total = precision + recall
    return 2 * precision * recall / (total + (total == 0))


def rates(cnt: np.ndarray, total: np.ndarray) -> np.ndarray:
    """``cnt / total`` with 0 for an empty total (the original's ``cnt./(sum+(sum==0))``)."""
    cnt = np.asarray(cnt, dtype=np.float64)
    total = np.asarray(total, dtype=np.float64)
    return cnt / (total + (total == 0))


def max_f(thresh: np.ndarray, recall: np.ndarray, precision: np.ndarray) -> tuple[float, float, float, float]:
    """The original's ``maxF``: best F along the PR curve, linearly interpolated between thresholds.

    Starts from the first threshold, then walks every neighbouring pair with
    ``d = linspace(0, 1, 100)``; a point replaces the best only when its F is strictly larger.

    Returns:
        ``(threshold, recall, precision, f)`` at the best point.
    """
    thresh = np.asarray(thresh, dtype=np.float64)
    recall = np.asarray(recall, dtype=np.float64)
    precision = np.asarray(precision, dtype=np.float64)
    if thresh.size == 0:
        raise ValueError("thresh must not be empty")
    d = np.linspace(0.0, 1.0, 100)
    t = np.concatenate([thresh[:1], (thresh[1:, None] * d + thresh[:-1, None] * (1 - d)).ravel()])
    r = np.concatenate([recall[:1], (recall[1:, None] * d + recall[:-1, None] * (1 - d)).ravel()])
    p = np.concatenate([precision[:1], (precision[1:, None] * d + precision[:-1, None] * (1 - d)).ravel()])
    f = f_measure(r, p)
    best = int(np.argmax(f))  # the first maximum = the sequential scan with a strict '>'
    return float(t[best]), float(r[best]), float(p[best]), float(f[best])


def average_precision(recall: np.ndarray, precision: np.ndarray) -> float:
    """The original's ``Area_PR``: precision interpolated on recall 0, 0.01, …, 1 (0 outside), summed × 0.01."""
    r_unique, first = np.unique(np.asarray(recall, dtype=np.float64), return_index=True)
    if r_unique.size <= 1:
        return 0.0
    p_unique = np.asarray(precision, dtype=np.float64)[first]
    grid = np.linspace(0.0, 1.0, 101)
    return float(np.interp(grid, r_unique, p_unique, left=0.0, right=0.0).sum() * 0.01)


def recall_at_precision(recall: np.ndarray, precision: np.ndarray, level: float = 0.5) -> float:
    """Dollár's R50: the recall where the curve, walked from its largest recall, first reaches
    precision ``level`` (linear in precision between the two points about it); the largest recall
    when every point is at or above ``level``; NaN when none is. Points with recall 0 (no boundary
    found, whatever precision the benchmark gives them) are no point of the curve."""
    recall = np.asarray(recall, dtype=np.float64)
    precision = np.asarray(precision, dtype=np.float64)
    order = np.argsort(-recall, kind="stable")
    recall, precision = recall[order], precision[order]
    found = recall > 0
    recall, precision = recall[found], precision[found]
    reached = np.flatnonzero(precision >= level)
    if reached.size == 0:
        return float("nan")
    i = int(reached[0])
    if i == 0:
        return float(recall[0])
    share = (level - precision[i - 1]) / (precision[i] - precision[i - 1])
    return float(recall[i - 1] + share * (recall[i] - recall[i - 1]))


@dataclass
class BenchmarkSummary:
    """The dataset summary of ``collect_eval_bdry`` (plus R50); curve arrays of shape ``(n,)``."""

    ods_threshold: float
    ods_recall: float
    ods_precision: float
    ods_f: float
    ois_recall: float
    ois_precision: float
    ois_f: float
    ap: float
    r50: float
    thresholds: np.ndarray
    recall: np.ndarray
    precision: np.ndarray
    f: np.ndarray
    names: list[str] = field(default_factory=list)
    image_best: list[tuple[float, float, float, float]] = field(default_factory=list)

    @property
    def ods(self) -> float:
        return self.ods_f

    @property
    def ois(self) -> float:
        return self.ois_f


def summarize(counts: Sequence[ImageCounts]) -> BenchmarkSummary:
    """Combine per-image counts into ODS, OIS, AP and R50 exactly as ``collect_eval_bdry.m``.

    Images are taken in the given order (the original's is its file listing, i.e. by name).
    """
    if len(counts) == 0:
        raise ValueError("counts must hold at least one image")
    thresh = counts[0].thresholds
    for c in counts:
        if c.thresholds.shape != thresh.shape or not np.allclose(c.thresholds, thresh, rtol=0, atol=1e-12):
            raise ValueError(f"counts of {c.name} use other thresholds than those of {counts[0].name}")
    totals = {key: np.zeros(thresh.shape, dtype=np.int64) for key in ("cnt_r", "sum_r", "cnt_p", "sum_p")}
    best_counts = np.zeros(4, dtype=np.int64)
    image_best = []
    for c in counts:
        r = rates(c.cnt_r, c.sum_r)
        p = rates(c.cnt_p, c.sum_p)
        image_best.append(max_f(thresh, r, p))
        for key in totals:
            totals[key] += getattr(c, key)
        k = int(np.argmax(f_measure(r, p)))  # ff(1): the first threshold of largest F
        best_counts += (c.cnt_r[k], c.sum_r[k], c.cnt_p[k], c.sum_p[k])
    recall = rates(totals["cnt_r"], totals["sum_r"])
    precision = rates(totals["cnt_p"], totals["sum_p"])
    ods_t, ods_r, ods_p, ods_f = max_f(thresh, recall, precision)
    ois_r = float(rates(best_counts[0], best_counts[1]))
    ois_p = float(rates(best_counts[2], best_counts[3]))
    return BenchmarkSummary(
        ods_threshold=ods_t,
        ods_recall=ods_r,
        ods_precision=ods_p,
        ods_f=ods_f,
        ois_recall=ois_r,
        ois_precision=ois_p,
        ois_f=float(f_measure(ois_r, ois_p)),
        ap=average_precision(recall, precision),
        r50=recall_at_precision(recall, precision),
        thresholds=np.asarray(thresh, dtype=np.float64).copy(),
        recall=recall,
        precision=precision,
        f=f_measure(recall, precision),
        names=[c.name for c in counts],
        image_best=image_best,
    )


def ods_gain(
    counts: Sequence[ImageCounts],
    reference: Sequence[ImageCounts],
    resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> dict:
    """ODS of ``counts`` minus ODS of ``reference`` on the same images, with a paired bootstrap interval.

    Each resample draws the images with replacement and recomputes both ODS from the drawn images'
    summed counts (ODS is a ratio of sums, not a mean over images), so the interval holds the
    spread of the images a benchmark happened to have. Returns ``{"gain", "interval", "level",
    "images", "verdict"}``, ``verdict`` ``"above"`` / ``"below"`` only where the percentile interval
    excludes 0, else ``"within the spread"``.
    """
    if len(counts) != len(reference) or len(counts) == 0:
        raise ValueError(f"counts and reference must score the same images, got {len(counts)} and {len(reference)}")
    names, reference_names = [c.name for c in counts], [c.name for c in reference]
    if names != reference_names:
        odd = next(a for a, b in zip(names, reference_names, strict=True) if a != b)
        raise ValueError(f"counts and reference must list the same images in the same order; first apart: {odd}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    thresh = counts[0].thresholds
    draws = np.random.default_rng(seed).integers(0, len(counts), (resamples, len(counts)))
    weights = np.stack([np.bincount(row, minlength=len(counts)) for row in draws]).astype(np.float64)

    def ods(sets: Sequence[ImageCounts], weight: np.ndarray) -> np.ndarray:
        totals = {
            key: weight @ np.stack([getattr(c, key) for c in sets]).astype(np.float64)
            for key in ("cnt_r", "sum_r", "cnt_p", "sum_p")
        }
        recall, precision = rates(totals["cnt_r"], totals["sum_r"]), rates(totals["cnt_p"], totals["sum_p"])
        return np.array([max_f(thresh, r, p)[3] for r, p in zip(recall, precision, strict=True)])

    gain = float(summarize(counts).ods_f - summarize(reference).ods_f)
    spread = ods(counts, weights) - ods(reference, weights)
    low, high = (float(v) for v in np.quantile(spread, [(1 - level) / 2, (1 + level) / 2]))
    verdict = "above" if low > 0 else "below" if high < 0 else "within the spread"
    return {"gain": gain, "interval": [low, high], "level": level, "images": len(counts), "verdict": verdict}


def evaluate_image(
    pb: np.ndarray,
    ground_truth: Sequence[np.ndarray],
    nthresh: int = DEFAULT_NTHRESH,
    max_dist: float = DEFAULT_MAX_DIST,
    thin: bool = True,
    solver: str = "auto",
    name: str = "",
) -> ImageCounts:
    """Count matches of one edge map at every threshold (``evaluation_bdry_image.m``).

    Args:
        pb: ``(H, W)`` edge strength in [0, 1].
        ground_truth: the annotators' ``(H, W)`` boundary maps (non-zero = boundary).
        nthresh: number of thresholds (:func:`thresholds`).
        max_dist: match tolerance as a fraction of the image diagonal.
        thin: thin each thresholded map first, as the benchmark does (default).
        solver: matching solver, ``"auto"``, ``"numba"`` or ``"scipy"``.
        name: the image's name, kept in the result.

    Returns:
        :class:`ImageCounts` with arrays of shape ``(nthresh,)``.
    """
    start = time.perf_counter()
    pb = np.asarray(pb, dtype=np.float64)
    if pb.ndim != 2:
        raise ValueError(f"pb must be a 2-D edge map, got shape {pb.shape}")
    if len(ground_truth) == 0:
        raise ValueError("ground_truth must hold at least one annotator")
    matchers = []
    for k, g in enumerate(ground_truth):
        g = np.asarray(g)
        if g.shape != pb.shape:
            raise ValueError(f"ground_truth[{k}] has shape {g.shape} but pb has {pb.shape}")
        matchers.append(PixelMatcher(g != 0, max_dist, solver=solver))
    thresh = thresholds(nthresh)
    n = thresh.size
    cnt_r = np.zeros(n, dtype=np.int64)
    cnt_p = np.zeros(n, dtype=np.int64)
    sum_p = np.zeros(n, dtype=np.int64)
    sum_r = np.full(n, sum(m.n_ref for m in matchers), dtype=np.int64)
    label = np.full(pb.shape, -1, dtype=np.int64)
    previous = None
    for t in range(n):
        bmap = pb >= thresh[t]
        if thin:
            bmap = bwmorph_thin(bmap)
        pred_yx = pixel_coordinates(bmap)  # the benchmark's 99 thresholds: argwhere was ~15 % of an image
        if previous is not None and np.array_equal(pred_yx, previous):
            # Same machine map as at the previous threshold: the same (deterministic) counts.
            cnt_r[t], cnt_p[t], sum_p[t] = cnt_r[t - 1], cnt_p[t - 1], sum_p[t - 1]
            continue
        if previous is not None:
            label[previous[:, 0], previous[:, 1]] = -1
        label[pred_yx[:, 0], pred_yx[:, 1]] = np.arange(len(pred_yx))
        near = dilate_disc(bmap, matchers[0].offsets)
        matched = np.zeros(len(pred_yx), dtype=bool)
        for matcher in matchers:
            pred_partner, ref_partner = matcher.match(pred_yx, label, near)
            matched |= pred_partner >= 0  # a machine pixel may match in any annotator
            cnt_r[t] += np.count_nonzero(ref_partner >= 0)
        cnt_p[t] = np.count_nonzero(matched)
        sum_p[t] = len(pred_yx)
        previous = pred_yx
    return ImageCounts(name, thresh, cnt_r, sum_r, cnt_p, sum_p, seconds=time.perf_counter() - start)


def evaluate_files(
    pred_path: str | os.PathLike,
    gt_path: str | os.PathLike,
    nthresh: int = DEFAULT_NTHRESH,
    max_dist: float = DEFAULT_MAX_DIST,
    thin: bool = True,
    solver: str = "auto",
    name: str | None = None,
) -> ImageCounts:
    """:func:`evaluate_image` on an edge-map file and a ground-truth file (see :mod:`imuedge.metrics.io`)."""
    pred_path, gt_path = Path(pred_path), Path(gt_path)
    pb = read_prediction(pred_path)
    ground_truth = read_ground_truth(gt_path)
    if ground_truth[0].shape != pb.shape:
        raise ValueError(
            f"edge map {pred_path} has shape {pb.shape} but ground truth {gt_path} has {ground_truth[0].shape}"
        )
    return evaluate_image(pb, ground_truth, nthresh, max_dist, thin, solver, name or pred_path.stem)


def _evaluate_task(task: tuple) -> ImageCounts:
    name, pred_path, gt_path, nthresh, max_dist, thin, solver = task
    return evaluate_files(pred_path, gt_path, nthresh, max_dist, thin, solver, name)


def evaluate_folder(
    pred_dir: str | os.PathLike,
    gt_dir: str | os.PathLike,
    nthresh: int = DEFAULT_NTHRESH,
    workers: int = 1,
    max_dist: float = DEFAULT_MAX_DIST,
    thin: bool = True,
    solver: str = "auto",
    allow_missing: bool = False,
    progress: bool | Callable[[int, int], None] = False,
) -> list[ImageCounts]:
    """Evaluate every edge map of ``pred_dir`` against the ground truth of the same name in ``gt_dir``.

    Args:
        pred_dir, gt_dir: folders (see :func:`~imuedge.metrics.io.find_pairs`).
        nthresh: number of thresholds.
        workers: processes; 1 evaluates in this process.
        max_dist, thin, solver: as :func:`evaluate_image`.
        allow_missing: score only the names present in both folders.
        progress: ``True`` for a progress bar on the terminal, or a callback ``(done, total)``.

    Returns:
        :class:`ImageCounts` per image, sorted by name.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    thresholds(nthresh)  # validate before starting any process
    pairs = find_pairs(pred_dir, gt_dir, allow_missing=allow_missing)
    tasks = [(name, str(p), str(g), nthresh, max_dist, thin, solver) for name, p, g in pairs]
    results: dict[str, ImageCounts] = {}
    bar = None
    callback = progress if callable(progress) else None
    if progress is True:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

        bar = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=Console(stderr=True),
        )
        bar_task = bar.add_task("BSDS boundary benchmark", total=len(tasks))
        bar.start()

    def done(counts: ImageCounts) -> None:
        results[counts.name] = counts
        if bar is not None:
            bar.update(bar_task, advance=1)
        if callback is not None:
            callback(len(results), len(tasks))

    try:
        if workers == 1 or len(tasks) == 1:
            for task in tasks:
                done(_evaluate_task(task))
        else:
            # spawn: the workers never inherit the parent's threads (torch, BLAS) through fork().
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=context) as pool:
                pending = {pool.submit(_evaluate_task, task) for task in tasks}
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_EXCEPTION)
                    for future in finished:
                        error = future.exception()
                        if error is not None:
                            for other in pending:
                                other.cancel()
                            raise error
                        done(future.result())
    finally:
        if bar is not None:
            bar.stop()
    return [results[name] for name in sorted(results)]


@dataclass
class BenchmarkRun:
    """What :func:`run_benchmark` produced: the summary, the per-image counts and the written files."""

    summary: BenchmarkSummary
    counts: list[ImageCounts]
    files: dict[str, Path]
    seconds: float


def run_benchmark(
    pred_dir: str | os.PathLike,
    gt_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    nthresh: int = DEFAULT_NTHRESH,
    workers: int = 1,
    max_dist: float = DEFAULT_MAX_DIST,
    thin: bool = True,
    solver: str = "auto",
    allow_missing: bool = False,
    save_counts: bool = False,
    progress: bool | Callable[[int, int], None] = False,
    label: str | None = None,
) -> BenchmarkRun:
    """Evaluate a folder of edge maps and write the benchmark's reports to ``out_dir``.

    Writes ``eval_bdry.txt``, ``eval_bdry_img.txt``, ``eval_bdry_thr.txt`` (the original's formats),
    ``eval_bdry.json`` (summary, curve, per-image bests and the run's settings), ``pr_curve.png``
    and, with ``save_counts``, every image's ``<name>_ev1.txt``. Arguments as :func:`evaluate_folder`.
    """
    from imuedge.metrics.plots import plot_pr_curves  # matplotlib: imported only when a run writes its plot

    start = time.perf_counter()
    counts = evaluate_folder(
        pred_dir, gt_dir, nthresh, workers, max_dist, thin, solver, allow_missing=allow_missing, progress=progress
    )
    summary = summarize(counts)
    seconds = time.perf_counter() - start
    out_dir = Path(out_dir)
    files = write_eval_files(summary, out_dir)
    if save_counts:
        for c in counts:
            files[f"{c.name}_ev1.txt"] = write_counts(c, out_dir)
    files["eval_bdry.json"] = write_summary_json(
        out_dir / "eval_bdry.json",
        summary,
        settings={
            "pred_dir": str(Path(pred_dir).resolve()),
            "gt_dir": str(Path(gt_dir).resolve()),
            "nthresh": nthresh,
            "max_dist": max_dist,
            "thin": thin,
            "solver": resolve_solver(solver),
            "workers": workers,
        },
        timing={"seconds": seconds, "seconds_per_image": seconds / len(counts)},
    )
    files["pr_curve.png"] = plot_pr_curves([summary], out_dir / "pr_curve.png", labels=[label or Path(pred_dir).name])
    return BenchmarkRun(summary, counts, files, seconds)
