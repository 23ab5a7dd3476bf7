"""Oracle: can the small TLS network fit ONE batch? (issue 11: tells optimisation failures apart)

Trains ``DeblurEdgeModule``'s network with eq. (12) on a single fixed batch of BSDS500 training
crops (calibrated ``handshake`` blur, estimated kernel re-centred as in training) and prints the
PSNR of the last stage on that batch every few steps, next to the blurred input and ``f⁰``. A
network that cannot climb well above ``f⁰`` here cannot learn the task at all; one that can
fits, and what it lacks on the validation split is data and steps.

    python experiments/diagnostics/overfit_one_batch.py --steps 200 \
        --out experiments/results/diagnostics/overfit_one_batch.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.deconv import TLSDeblur
from imuedge.io import atomic_path
from imuedge.losses import ImageLoss
from imuedge.quality import psnr


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--out", type=Path, default=Path("experiments/results/diagnostics/overfit_one_batch.json"))
    args = parser.parse_args()
    torch.manual_seed(0)
    data = SyntheticBlurDataset("bsds500", "train", crop_size=128, recenter_kernel=True)
    items = [data[i * 997] for i in range(args.batch)]
    blurred, kernel, sharp = (torch.stack([item[k] for item in items]) for k in ("blurred", "kernel", "sharp"))
    net = TLSDeblur.from_preset("small", padding=64, lambdas=(2.0, 0.5))
    optimizer = torch.optim.Adam(net.parameters(), lr=args.lr)
    loss_fn = ImageLoss()
    curve, start = [], time.perf_counter()
    with torch.no_grad():
        reference = {"blurred": psnr(blurred, sharp).item(), "f0": psnr(net(blurred, kernel)[0], sharp).item()}
    for step in range(1, args.steps + 1):
        estimates = net(blurred, kernel)
        loss = loss_fn(estimates, sharp)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % 20 == 0 or step == 1:
            curve.append({"step": step, "psnr_last_stage": psnr(estimates[-1].detach(), sharp).item()})
            print(curve[-1], flush=True)
    record = {
        "reference": reference,
        "curve": curve,
        "lr": args.lr,
        "batch": args.batch,
        "seconds": round(time.perf_counter() - start, 1),
    }
    with atomic_path(args.out) as tmp:
        tmp.write_text(json.dumps(record, indent=1) + "\n")
    print(reference, f"wrote {args.out}")


if __name__ == "__main__":
    main()
