"""Canny's hysteresis on 1080p frames: Kornia's loop of dilations against one labelling, in one run.

:class:`imuedge.CannyEdgeHead` tracks its binary edges on the CPU with
:func:`imuedge.edges.track_edges` (:func:`scipy.ndimage.label`); Kornia's own hysteresis repeats a
3 × 3 dilation until nothing changes, once per pixel of the longest weak chain. Both run here on the
same frames, ``--repeats`` times alternating: dead-leaves scenes at 1920 × 1080 (sharp, and blurred
by a 31-px line, whose long soft edges make long weak chains), and with ``--shared`` the first
frames of the shared captures. Each row: the median seconds of the whole binary map (blur, Sobel,
suppression, thresholds, hysteresis) both ways, and whether the maps are equal.

    python experiments/benchmarks/benchmark_hysteresis.py [--repeats 3] [--threads 1] [--shared]

Writes ``experiments/results/hysteresis_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from kornia.filters import canny

from imuedge import CannyEdgeHead, kernel_blur
from imuedge.data.deadleaves import dead_leaves
from imuedge.io import atomic_path, markdown_table
from imuedge.paths import shared_dir

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "experiments" / "results"


def _frames(shared: bool) -> dict[str, torch.Tensor]:
    scene = torch.from_numpy(dead_leaves(1920, np.random.default_rng(0))[0][:1080]).float()[None, None]
    line = torch.zeros(1, 1, 31, 31)
    line[..., 15, :] = 1 / 31
    frames = {"dead leaves, sharp": scene, "dead leaves, 31-px blur": kernel_blur(scene, line)}
    if shared:
        import cv2

        for name, path in (
            ("SHIELD 0004", shared_dir() / "real/deepgyro-shield/images/0004.jpg"),
            ("MARS frame 5", shared_dir() / "real/mars-logger/video_frames/frame5.jpg"),
        ):
            if path.is_file():
                rgb = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
                frames[name] = torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 255
    return frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--shared", action="store_true", help="also the first frames of ../shared/real")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    head = CannyEdgeHead()
    settings = (head.low_threshold, head.high_threshold, head.kernel_size, head.sigma)
    rows, load = [], os.getloadavg()[0]
    for name, frame in _frames(args.shared).items():
        loop, labelled, equal = [], [], True
        for _ in range(args.repeats):
            started = time.perf_counter()
            reference = canny(frame, *settings, hysteresis=True, eps=head.eps)[1]
            loop.append(time.perf_counter() - started)
            started = time.perf_counter()
            tracked = head.binary(frame)
            labelled.append(time.perf_counter() - started)
            equal = equal and bool(torch.equal(reference, tracked))
        fast, slow = statistics.median(labelled), statistics.median(loop)
        rows.append(
            {"frame": name, "size": list(frame.shape[-2:]), "kornia_s": slow, "labelled_s": fast, "equal": equal}
        )
        print(rows[-1], flush=True)
    table = markdown_table(
        ["frame", "size", "Kornia's loop (s)", "labelled (s)", "speed-up", "same map"],
        [
            [r["frame"], "x".join(map(str, r["size"][::-1])), f"{r['kornia_s']:.3f}", f"{r['labelled_s']:.3f}"]
            + [f"{r['kornia_s'] / r['labelled_s']:.1f}x", "yes" if r["equal"] else "NO"]
            for r in rows
        ],
    )
    head_text = (
        f"# Canny hysteresis, 1080p\n\n`python experiments/benchmarks/benchmark_hysteresis.py --repeats {args.repeats}"
        f" --threads {args.threads}{' --shared' if args.shared else ''}`: median of {args.repeats}, "
        f"{args.threads} torch thread(s), load average {load:.2f} before.\n"
    )
    print("\n".join(table))
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "hysteresis_benchmark.md") as path:
        path.write_text(head_text + "\n" + "\n".join(table) + "\n")
    with atomic_path(RESULTS / "hysteresis_benchmark.json") as path:
        path.write_text(json.dumps({"load": load, "threads": args.threads, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
