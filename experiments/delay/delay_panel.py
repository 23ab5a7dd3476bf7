"""The README's "visibly sharper" panel (issue 22): blurred / ours with today's estimated kernel /
ours with the recovered kernel / HL with the recovered kernel / sharp, each with a 2× crop, on
dead-leaves scenes (procedural, so the figure may be published).

The network is the shipped ``imuedge.pretrained("small")`` (trained on estimated kernels); with
``--checkpoint`` a column of that network (e.g. one trained on recovered kernels) is added, given the
recovered kernel. HL needs no training, so its column shows what the recovered kernel alone does.
The scenes are dead-leaves test items of 256² blurred with the calibrated ``handshake`` shake
(error level 1, kernel support 129); each output is aligned to the sharp image as the benchmark
aligns it (the estimated kernel's delay moves the output by pixels), and the PSNR of the aligned
image is printed under each panel. The items shown are the first ones whose true kernel reaches
at most ``--max-extent`` px from its centre (a rule on the blur alone, not on the outcome; the
data's median extent is 29 px), cropped around the image centre, the pixel whose kernel every
method is given.

    python experiments/delay/delay_panel.py [--items 2] [--max-extent 25] [--checkpoint CKPT] [--out PNG]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib
import numpy as np
import torch

import imuedge
from imuedge.baselines import hyper_laplacian_deconv
from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.io import atomic_path
from imuedge.metrics import align_images
from imuedge.quality import psnr

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _aligned(image: np.ndarray, sharp: np.ndarray) -> tuple[np.ndarray, float]:
    estimate, reference, _ = align_images(image, sharp, max_shift=10, subpixel=True, border=15)
    return estimate, float(psnr(torch.from_numpy(estimate)[None, None], torch.from_numpy(reference)[None, None]))


def _extent(kernel: torch.Tensor) -> float:
    # Farthest pixel with mass from the kernel's centre (shutter-open position), px.
    rows, cols = torch.nonzero(kernel > 1e-4, as_tuple=True)
    centre = (kernel.shape[-1] - 1) / 2
    return float(torch.hypot(rows - centre, cols - centre).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--items", type=int, default=2)
    parser.add_argument("--max-extent", type=float, default=25.0, help="largest true-kernel reach shown, px")
    parser.add_argument("--checkpoint", default=None, help="an imuedge-train checkpoint for one more column")
    parser.add_argument("--label", default="retrained on recovered", help="that column's title")
    parser.add_argument("--out", default=str(ROOT / "docs" / "assets" / "delay_panel.png"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    common = {"source": "deadleaves", "split": "test", "imu": "handshake", "kernel_size": 129, "image_size": 256}
    estimated = SyntheticBlurDataset(**common)
    recovered = SyntheticBlurDataset(**common, kernel_source="recovered")
    model = imuedge.pretrained("small")
    extra = None
    if args.checkpoint:
        from imuedge.lit import load_module

        extra = load_module(args.checkpoint, map_location="cpu")
    count = 6 if extra is not None else 5
    figure, axes = plt.subplots(2 * args.items, count, figsize=(3 * count, 6.2 * args.items))
    chosen = [i for i in range(len(estimated)) if _extent(estimated[i]["kernel_true"][0]) <= args.max_extent]
    for row, index in enumerate(chosen[: args.items]):
        item, item_recovered = estimated[index], recovered[index]
        sharp = item["sharp"][0].numpy()
        with torch.no_grad():
            today = model(item["blurred"][None], item["kernel"][None])[-1].clamp(0, 1)[0, 0].numpy()
            ours = model(item["blurred"][None], item_recovered["kernel"][None])[-1].clamp(0, 1)[0, 0].numpy()
            retrained = None if extra is None else extra(item["blurred"][None], item_recovered["kernel"][None])[-1]
            hl = hyper_laplacian_deconv(item["blurred"][None], item_recovered["kernel"][None]).clamp(0, 1)[0, 0].numpy()
        columns = [
            ("blurred", item["blurred"][0].numpy()),
            ("shipped, estimated kernel (today)", today),
            (
                f"shipped, recovered (delay {float(item_recovered['delay_recovered']) * 1e3:.0f} ms, "
                f"true {float(item['delay']) * 1e3:.0f})",
                ours,
            ),
            *([] if retrained is None else [(f"{args.label}, recovered kernel", retrained.clamp(0, 1)[0, 0].numpy())]),
            ("HL, recovered kernel", hl),
            ("sharp", sharp),
        ]
        for column, (title, image) in enumerate(columns):
            aligned, value = _aligned(image, sharp)
            height, width = aligned.shape
            top, left = (height - height // 4) // 2, (width - width // 4) // 2
            crop = aligned[top : top + height // 4, left : left + width // 4]
            whole, zoom = axes[2 * row, column], axes[2 * row + 1, column]
            whole.imshow(aligned, cmap="gray", vmin=0, vmax=1)
            whole.add_patch(plt.Rectangle((left, top), width // 4, height // 4, fill=False, color="red", lw=1.2))
            whole.set_title(f"item {index}: {title}" if column == 0 else title, fontsize=8)
            zoom.imshow(np.kron(crop, np.ones((2, 2))), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
            zoom.set_title("2× crop" + ("" if column == count - 1 else f"; whole image {value:.2f} dB"), fontsize=8)
            for axis in (whole, zoom):
                axis.set_xticks([])
                axis.set_yticks([])
    figure.suptitle(
        "Ours on dead-leaves test scenes (calibrated hand shake, error level 1); 'shipped' is "
        "imuedge.pretrained('small'), trained on estimated kernels; PSNR of the aligned image"
    )
    figure.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        figure.savefig(tmp, dpi=80, format="png")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
