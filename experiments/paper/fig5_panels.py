"""Fig. 5 at CPU scale: blurred / every Table 2 method / sharp, with their edges, on test images.

    python experiments/paper/fig5_panels.py                      # dead leaves: committable
    python experiments/paper/fig5_panels.py --source bsds500     # BSDS500 test images: kept local

Runs every method of Table 2 (the checkpoints of ``experiments/paper/table2_bsds_cpu.sh`` under
``logs/table2_bsds_cpu/<row>/``; a missing one is left out with a note) on the first ``--images``
test images of the data set the ``imuedge-eval`` protocol uses (calibrated ``handshake`` blur,
estimated kernels), and writes one figure: per image a row of estimates and a row of their edge
maps (Canny NMS magnitude, the benchmark's input), one column per method. Dead-leaves scenes are
procedural, so their figure is committed (``experiments/results/paper_suite/fig5_deadleaves.png``);
a BSDS500 figure is written to ``outputs/`` (research licence: never committed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import torch
from hydra import compose, initialize_config_module
from hydra.utils import instantiate

from imuedge.evaluation import edge_map, make_method
from imuedge.io import atomic_path
from imuedge.lit import column_labels

ROOT = Path(__file__).resolve().parents[2]
RUNS = ROOT / "logs" / "table2_bsds_cpu"
#: (column label, method, Table 2 run folder or None)
COLUMNS = [
    ("blurred", "blurred", None),
    ("Wiener", "wiener", None),
    ("HL", "hl", None),
    ("DeblurGAN-v2", "checkpoint", "deblurgan_v2"),
    ("FDN", "checkpoint", "fdn"),
    ("IRCNN", "checkpoint", "ircnn"),
    ("ours none", "checkpoint", "ours_none_lr3e-4"),
    ("ours all", "checkpoint", "ours_all"),
    ("sharp", "sharp", None),
]


def methods(runs: Path) -> list[tuple[str, object]]:
    chosen = []
    for label, method, run in COLUMNS:
        checkpoint = None if run is None else runs / run / "checkpoints" / "last.ckpt"
        if checkpoint is not None and not checkpoint.is_file():
            print(
                f"fig5: {label} left out ({checkpoint} does not exist; experiments/paper/table2_bsds_cpu.sh makes it)"
            )
            continue
        chosen.append((label, make_method(method, None, None if checkpoint is None else str(checkpoint))))
    return chosen


def figure(dataset, chosen: list[tuple[str, object]], count: int, tile: int) -> np.ndarray:
    rows = []
    for index in range(count):
        item = dataset[index]
        images, edges = [], []
        for _, method in chosen:
            with torch.no_grad():
                estimate = method(item["blurred"][None], item["kernel"][None], item["sharp"][None]).float()
            images.append(estimate[0, 0].clamp(0, 1).numpy())
            edges.append(1.0 - edge_map(estimate))  # dark edges on white
        for row in (images, edges):
            scaled = [
                cv2.resize(image, (tile, round(tile * image.shape[0] / image.shape[1])), interpolation=cv2.INTER_AREA)
                for image in row
            ]
            rows.append(np.concatenate(scaled, axis=1))
    labels = column_labels([label for label, _ in chosen], tile)
    return np.concatenate([labels, *rows], axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", choices=("deadleaves", "bsds500"), default="deadleaves")
    parser.add_argument("--images", type=int, default=3, help="test images, from the first (default 3)")
    parser.add_argument("--tile", type=int, default=160, help="width of each image in the figure, px")
    parser.add_argument("--out", type=Path, help="output PNG (default by --source, see above)")
    parser.add_argument("--runs", type=Path, default=RUNS, help="Table 2 run folders")
    args = parser.parse_args()
    default = (
        ROOT / "experiments" / "results" / "paper_suite" / "fig5_deadleaves.png"
        if args.source == "deadleaves"
        else ROOT / "outputs" / "fig5_bsds500.png"
    )
    out = args.out or default
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        cfg = compose("eval", overrides=[f"data={args.source}"])
    dataset = instantiate(cfg.data, _convert_="all").dataset("test")
    panel = figure(dataset, methods(args.runs), args.images, args.tile)
    with atomic_path(out) as tmp:
        cv2.imwrite(str(tmp), np.round(panel * 255).astype(np.uint8))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
