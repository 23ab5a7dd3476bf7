"""Speed of the BSDS boundary benchmark on the whole BSDS500 test split, and its agreement.

Edge maps: the Canny non-maximum-suppressed gradient magnitude of every sharp test image
(``kornia.filters.canny`` with its defaults, 5 × 5 Gaussian, σ = 1, on the grey image), divided
by its maximum so it lies in [0, 1], saved as ``.npy`` in a scratch folder outside the repository
(BSDS500 is under a research licence). These maps are dense at low thresholds (about a quarter of
the pixels survive at 0.01), the hard case for the matcher.

Each repeat runs the benchmark exactly as ``imuedge-bsds`` does (:func:`run_benchmark`: 200 images,
99 thresholds, ``--workers`` processes) and times it from start to the written reports. The load
average is recorded before and after each repeat, since other processes share the cores. The run
also re-scores the benchmark's own 5-image example (PNG, nthresh 5) against ``test_2`` and, on a
few test images, compares the fast solver with the scipy reference solver, so the speed is never
bought with agreement.

Run: ``python experiments/benchmarks/benchmark_bsds.py [--workers 2] [--repeats 2] [--limit N]``; the table is
printed and written to ``experiments/results/bsds_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from imuedge.io import atomic_path, markdown_table
from imuedge.metrics.bsds import evaluate_files, run_benchmark, summarize
from imuedge.paths import bsds500_root, bsds_bench_dir

RESULTS = Path(__file__).resolve().parents[1] / "results"
TARGET_SECONDS = 60.0  # issue 24 (issue 2 asked for 180 s)


def canny_edge_maps(image_dir: Path, out_dir: Path, names: list[str]) -> float:
    """Write ``<name>.npy`` NMS-magnitude maps in [0, 1] for the images; return the seconds spent."""
    import cv2
    import kornia
    import torch

    start = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in names:
        target = out_dir / f"{name}.npy"
        if target.exists():
            continue
        grey = cv2.imread(str(image_dir / f"{name}.jpg"), cv2.IMREAD_GRAYSCALE)
        if grey is None:
            raise FileNotFoundError(f"BSDS500 image {image_dir / f'{name}.jpg'} is missing or unreadable")
        tensor = torch.from_numpy(grey.astype(np.float32) / 255.0)[None, None]
        magnitude, _ = kornia.filters.canny(tensor)  # the first output is the NMS-thinned magnitude
        edges = magnitude[0, 0].double().numpy()
        edges /= max(float(edges.max()), 1e-12)
        with atomic_path(target) as tmp:
            np.save(tmp, edges)
    return time.perf_counter() - start


def reference_agreement() -> dict:
    """Re-score the benchmark's PNG example (nthresh 5) and compare with ``test_2/eval_bdry.txt``."""
    data = bsds_bench_dir() / "data"
    with tempfile.TemporaryDirectory() as tmp:
        run = run_benchmark(data / "png", data / "groundTruth", tmp, nthresh=5, workers=1)
    expected = np.loadtxt(data / "test_2" / "eval_bdry.txt")
    s = run.summary
    ours = np.array([s.ods_f, s.ois_f, s.ap])
    ref = expected[[3, 6, 7]]
    return {
        "ods_ois_ap": ours.tolist(),
        "expected": ref.tolist(),
        "max_abs_difference": float(np.abs(ours - ref).max()),
    }


def solver_agreement(pred_dir: Path, gt_dir: Path, names: list[str], nthresh: int) -> dict:
    """Per-threshold counts of the fast solver against the scipy reference solver on a few images."""
    rows = []
    for name in names:
        fast = evaluate_files(pred_dir / f"{name}.npy", gt_dir / f"{name}.mat", nthresh, solver="numba")
        ref = evaluate_files(pred_dir / f"{name}.npy", gt_dir / f"{name}.mat", nthresh, solver="scipy")
        rows.append(
            {
                "name": name,
                "cnt_r_equal": bool(np.array_equal(fast.cnt_r, ref.cnt_r)),
                "max_cnt_p_difference": int(np.abs(fast.cnt_p - ref.cnt_p).max()),
                "ods_fast": summarize([fast]).ods_f,
                "ods_scipy": summarize([ref]).ods_f,
                "seconds_fast": fast.seconds,
                "seconds_scipy": ref.seconds,
            }
        )
    return {"images": rows, "max_ods_difference": max(abs(r["ods_fast"] - r["ods_scipy"]) for r in rows)}


def coordinates_comparison(pred_dir: Path, gt_dir: Path, names: list[str], nthresh: int, rounds: int = 3) -> dict:
    """Issue 24's change in the same run: the pixel listing of today (``pixel_coordinates``) against ``np.argwhere``.

    One process, the two routes interleaved image by image ``rounds`` times (so a change of load
    hits both alike); the counts must be identical.
    """
    import imuedge.metrics.bsds as bsds_module

    today = bsds_module.pixel_coordinates

    def argwhere(bmap: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.argwhere(bmap), dtype=np.int64)

    seconds = {"pixel_coordinates": 0.0, "argwhere": 0.0}
    identical = True
    try:
        for _ in range(rounds):
            for name in names:
                counts = {}
                for label, route in (("pixel_coordinates", today), ("argwhere", argwhere)):
                    bsds_module.pixel_coordinates = route
                    start = time.perf_counter()
                    counts[label] = evaluate_files(pred_dir / f"{name}.npy", gt_dir / f"{name}.mat", nthresh)
                    seconds[label] += time.perf_counter() - start
                a, b = counts["pixel_coordinates"], counts["argwhere"]
                identical &= bool(np.array_equal(a.cnt_r, b.cnt_r) and np.array_equal(a.cnt_p, b.cnt_p))
    finally:
        bsds_module.pixel_coordinates = today
    images = rounds * len(names)
    return {
        "images": len(names),
        "rounds": rounds,
        "seconds_per_image": {label: value / images for label, value in seconds.items()},
        "ratio": seconds["pixel_coordinates"] / seconds["argwhere"],
        "counts_identical": identical,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="test", choices=("train", "val", "test"))
    parser.add_argument("--nthresh", type=int, default=99)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--limit", type=int, default=None, help="only the first N images (quick runs)")
    parser.add_argument("--check", type=int, default=3, help="images cross-checked against the scipy solver")
    parser.add_argument("--compare", type=int, default=10, help="images timed with argwhere too (same run)")
    parser.add_argument(
        "--edges", type=Path, default=Path(tempfile.gettempdir()) / "imuedge_bsds_canny", help="scratch folder"
    )
    args = parser.parse_args()

    root = bsds500_root() / "data"
    gt_dir = root / "groundTruth" / args.split
    if not gt_dir.is_dir():
        raise SystemExit(f"BSDS500 ground truth not found at {gt_dir} (set IMUEDGE_BSDS500)")
    names = sorted(p.stem for p in gt_dir.glob("*.mat"))[: args.limit]
    pred_dir = args.edges / args.split
    edge_seconds = canny_edge_maps(root / "images" / args.split, pred_dir, names)
    if args.limit is not None:  # score exactly the chosen images: a folder of links to their maps
        subset = Path(tempfile.mkdtemp(prefix="imuedge_bsds_subset_"))
        for name in names:
            (subset / f"{name}.npy").symlink_to(pred_dir / f"{name}.npy")
        pred_dir = subset

    # Compile/load the numba kernels once in this process, outside the timings.
    evaluate_files(pred_dir / f"{names[0]}.npy", gt_dir / f"{names[0]}.mat", nthresh=2)

    runs = []
    for repeat in range(args.repeats):
        load_before = os.getloadavg()
        with tempfile.TemporaryDirectory() as out:
            run = run_benchmark(
                pred_dir,
                gt_dir,
                out,
                nthresh=args.nthresh,
                workers=args.workers,
                allow_missing=args.limit is not None,
            )
        load_after = os.getloadavg()
        per_image = np.array([c.seconds for c in run.counts])
        runs.append(
            {
                "repeat": repeat + 1,
                "images": len(run.counts),
                "seconds_total": run.seconds,
                "seconds_per_image_wall": run.seconds / len(run.counts),
                "seconds_per_image_worker_mean": float(per_image.mean()),
                "seconds_per_image_worker_max": float(per_image.max()),
                "load_1min_before": load_before[0],
                "load_1min_after": load_after[0],
                "ods": run.summary.ods_f,
                "ois": run.summary.ois_f,
                "ap": run.summary.ap,
                "r50": run.summary.r50,
            }
        )
        print(f"repeat {repeat + 1}: {run.seconds:.1f} s, load {load_before[0]:.2f} -> {load_after[0]:.2f}")

    agreement = reference_agreement()
    solvers = solver_agreement(pred_dir, gt_dir, names[: args.check], args.nthresh) if args.check else None
    listing = coordinates_comparison(pred_dir, gt_dir, names[: args.compare], args.nthresh) if args.compare else None
    record = {
        "split": args.split,
        "nthresh": args.nthresh,
        "workers": args.workers,
        "edge_maps": "kornia.filters.canny NMS magnitude of the grey sharp image / its max",
        "edge_map_seconds": edge_seconds,
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "target_seconds": TARGET_SECONDS,
        "runs": runs,
        "reference_png_example": agreement,
        "solver_cross_check": solvers,
        "pixel_listing_same_run": listing,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "bsds_benchmark.json") as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n")

    table = Table(title=f"BSDS benchmark speed: {args.split} split, {args.nthresh} thresholds, {args.workers} workers")
    columns = ("repeat", "images", "total s", "s/image (wall)", "s/image/worker", "max s/image", "load 1 min", "ODS")
    for column in columns:
        table.add_column(column, justify="right")
    cell_rows = []
    for r in runs:
        cells = [
            str(r["repeat"]),
            str(r["images"]),
            f"{r['seconds_total']:.1f}",
            f"{r['seconds_per_image_wall']:.3f}",
            f"{r['seconds_per_image_worker_mean']:.3f}",
            f"{r['seconds_per_image_worker_max']:.2f}",
            f"{r['load_1min_before']:.2f} → {r['load_1min_after']:.2f}",
            f"{r['ods']:.4f}",
        ]
        table.add_row(*cells)
        cell_rows.append(cells)
    console = Console()
    console.print(table)
    best = min(r["seconds_total"] for r in runs)
    verdict = "meets" if best <= TARGET_SECONDS else "misses"
    lines = [
        f"# BSDS boundary benchmark speed ({args.split} split)",
        "",
        f"Edge maps: {record['edge_maps']}. {args.nthresh} thresholds, {args.workers} worker processes, "
        f"{os.cpu_count()} CPUs shared with other work (load averages in the table).",
        "",
        *markdown_table(columns, cell_rows),
        "",
        f"Best total {best:.1f} s: {verdict} the target of {TARGET_SECONDS:.0f} s for 200 images.",
        "",
        f"Agreement on the benchmark's PNG example (nthresh 5), ODS/OIS/AP: ours "
        f"{', '.join(f'{v:.6f}' for v in agreement['ods_ois_ap'])} vs expected "
        f"{', '.join(f'{v:.6f}' for v in agreement['expected'])} "
        f"(max |diff| {agreement['max_abs_difference']:.6f}).",
    ]
    if solvers:
        lines.append(
            f"Fast vs scipy reference solver on {len(solvers['images'])} images: cntR identical "
            f"{all(r['cnt_r_equal'] for r in solvers['images'])}, largest ODS difference "
            f"{solvers['max_ods_difference']:.2e} (ties between equally good matchings)."
        )
    if listing:
        per_image = listing["seconds_per_image"]
        lines.append(
            f"Pixel listing, same run, one process, {listing['images']} images × {listing['rounds']} interleaved: "
            f"pixel_coordinates {per_image['pixel_coordinates']:.3f} s/image vs np.argwhere "
            f"{per_image['argwhere']:.3f} s/image (ratio {listing['ratio']:.3f}); counts identical "
            f"{listing['counts_identical']}."
        )
    with atomic_path(RESULTS / "bsds_benchmark.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    console.print("\n".join(lines[-4:]))


if __name__ == "__main__":
    main()
