"""``imuedge-bsds``: the BSDS500 boundary benchmark on a folder of edge maps.

Example::

    imuedge-bsds --pred results/edges --gt ../shared/BSDS500/data/groundTruth/test --out results/bsds --workers 2

Edge maps are ``<id>.png`` (8/16-bit), ``<id>.npy`` (floats in [0, 1]) or ``<id>.mat`` (BSDS ``ucm2``),
one per ground-truth ``<id>.mat``. Writes ``eval_bdry.txt``, ``eval_bdry_img.txt``,
``eval_bdry_thr.txt`` (the original's formats), ``eval_bdry.json`` and ``pr_curve.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from imuedge.cli.errors import OneLineParser


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="imuedge-bsds",
        description="BSDS500 boundary benchmark (ODS, OIS, AP, R50) of a folder of edge maps, "
        "faithful to the original MATLAB benchmark.",
    )
    parser.add_argument("--pred", required=True, type=Path, metavar="DIR", help="folder of edge maps (png/npy/mat)")
    parser.add_argument("--gt", required=True, type=Path, metavar="DIR", help="folder of BSDS ground-truth .mat files")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="folder for the reports")
    parser.add_argument("--nthresh", type=int, default=99, metavar="N", help="number of thresholds (default 99)")
    parser.add_argument(
        "--workers", type=int, default=_default_workers(), metavar="N", help="processes (default: the usable CPUs)"
    )
    parser.add_argument(
        "--max-dist", type=float, default=0.0075, metavar="F", help="match tolerance, fraction of the diagonal"
    )
    parser.add_argument("--no-thin", action="store_true", help="do not thin the thresholded maps")
    parser.add_argument(
        "--solver", choices=("auto", "numba", "scipy"), default="auto", help="matching solver (same optimum)"
    )
    parser.add_argument("--allow-missing", action="store_true", help="score only the names with an edge map")
    parser.add_argument("--save-counts", action="store_true", help="also write <name>_ev1.txt per image")
    parser.add_argument("--label", default=None, help="legend name in the PR figure (default: the --pred folder)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.pred.is_dir():
        parser.error(f"argument --pred: folder {args.pred} does not exist")
    if not args.gt.is_dir():
        parser.error(f"argument --gt: folder {args.gt} does not exist")
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"argument --out: {args.out} exists and is not a folder")
    if args.nthresh < 1:
        parser.error(f"argument --nthresh: must be >= 1, got {args.nthresh}")
    if args.workers < 1:
        parser.error(f"argument --workers: must be >= 1, got {args.workers}")
    if not 0 < args.max_dist < 1:
        parser.error(f"argument --max-dist: must be in (0, 1), got {args.max_dist}")

    from imuedge.metrics.bsds import run_benchmark
    from imuedge.metrics.io import find_pairs

    try:
        pairs = find_pairs(args.pred, args.gt, allow_missing=args.allow_missing)
    except ValueError as error:
        message = str(error)
        for name, flag in (("pred_dir", "--pred"), ("gt_dir", "--gt")):
            if message.startswith(name + ":"):
                message = f"argument {flag}:" + message[len(name) + 1 :]
        parser.error(message.replace("pass allow_missing", "pass --allow-missing"))
    try:
        run = run_benchmark(
            args.pred,
            args.gt,
            args.out,
            nthresh=args.nthresh,
            workers=args.workers,
            max_dist=args.max_dist,
            thin=not args.no_thin,
            solver=args.solver,
            allow_missing=args.allow_missing,
            save_counts=args.save_counts,
            progress=not args.quiet and sys.stderr.isatty(),
            label=args.label,
        )
    except (OSError, ValueError, ImportError) as error:
        print(f"imuedge-bsds: error: {error}", file=sys.stderr)
        return 1
    if not args.quiet:
        from rich.console import Console
        from rich.table import Table

        s = run.summary
        table = Table(title=f"BSDS boundary benchmark: {len(pairs)} images, {args.nthresh} thresholds")
        for column in ("ODS", "OIS", "AP", "R50", "ODS threshold", "seconds", "s/image"):
            table.add_column(column, justify="right")
        table.add_row(
            f"{s.ods_f:.4f}",
            f"{s.ois_f:.4f}",
            f"{s.ap:.4f}",
            f"{s.r50:.4f}",
            f"{s.ods_threshold:.3f}",
            f"{run.seconds:.1f}",
            f"{run.seconds / len(run.counts):.2f}",
        )
        console = Console()
        console.print(table)
        console.print(f"reports in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
