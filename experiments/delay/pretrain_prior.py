"""A z-step prior pretrained outside the unrolled loop (issue 36, item 4b), the plug-and-play way.

    python experiments/delay/pretrain_prior.py --minutes 10 --out logs/priors/prior_keep1.pt

The first stage's DnCNN learns to map the first f-step ``f⁰`` (λ⁽⁰⁾ = 0.5, recovered kernels, the
training data of ``experiments/delay/issue36_variants.sh``: BSDS500 train patches, the calibrated shake,
128² crops) to the sharp patch, with the loss the f-step sees: the f-step uses ``z`` only through
its framelet high-pass channels (``λ Σ_j ‖γ_j ⊛ (f − z)‖²``, each filter weighted ``1 / Σ|γ_j|``), so
the loss is that weighted sum for ``z − sharp``. The rest of the network (the corrector, λ) stays at
its zero initialisation, so the saved ``TLSDeblur`` state dict is the untrained network of
``--overrides`` with a pretrained prior: score it stage by stage with ``diagnose_stages.py
--checkpoint untrained --overrides ... --weights FILE``, fine-tune it with ``model.init_weights=FILE``.
Prints the loss every ``--every`` steps beside the identity's (``z = f⁰``, where training starts).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_module
from hydra.utils import instantiate
from torch.nn import functional as F

from imuedge.deconv import TLSDeblur
from imuedge.deconv.framelets import framelet_filters, framelet_weights
from imuedge.io import atomic_path

#: The single-stage recipe of issue36_variants.sh (keep, λ 0.5, padding 64, learned λ).
OVERRIDES = {"num_iters": 1, "keep_estimate": True, "lambdas": [0.5, 0.5], "padding": 64, "learn_lambdas": True}


def high_pass_error(z: torch.Tensor, sharp: torch.Tensor, filters: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """``Σ_j w_j ‖γ_j ⊛ (z − sharp)‖²`` per pixel: what the f-step's prior term sees of ``z``'s error."""
    response = F.conv2d(z - sharp, filters[:, None].to(z.dtype), padding=filters.shape[-1] // 2)
    return (weights.to(z.dtype)[None, :, None, None] * response.square()).sum(1).mean()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--every", type=int, default=100)
    parser.add_argument("--overrides", default=json.dumps(OVERRIDES), help="TLSDeblur arguments (JSON)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--data", nargs="*", default=[], help="imuedge-train data overrides")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    with initialize_config_module(version_base="1.3", config_module="imuedge.conf"):
        data = [
            "experiment=bsds_cpu",
            "data.kernel_source=recovered",
            "data.recenter_kernel=true",
            "data.num_workers=0",
        ]
        cfg = compose("train", overrides=[*data, *args.data])
    datamodule = instantiate(cfg.data, _convert_="all")
    datamodule.setup("fit")
    overrides = json.loads(args.overrides)
    network = TLSDeblur.from_preset("small", **overrides)
    denoiser = network.stages[0].denoiser
    # f⁰ alone: the same first f-step without the stages, whose forward pass would be wasted here.
    first_step = TLSDeblur.from_preset("small", **{**overrides, "num_iters": 0})
    optimizer = torch.optim.Adam(denoiser.parameters(), lr=args.lr)
    filters = framelet_filters(dtype=torch.float32)
    weights = framelet_weights(filters)
    started, step, running, identity = time.perf_counter(), 0, 0.0, 0.0
    while time.perf_counter() - started < 60 * args.minutes:
        for batch in datamodule.train_dataloader():
            with torch.no_grad():
                (first,) = first_step(batch["blurred"], batch["kernel"])
            loss = high_pass_error(denoiser(first), batch["sharp"], filters, weights)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            step += 1
            running += float(loss.detach())
            identity += float(high_pass_error(first, batch["sharp"], filters, weights))
            if step % args.every == 0:
                elapsed = time.perf_counter() - started
                mean, start = running / args.every, identity / args.every
                print(f"step {step}: loss {mean:.3e} (z = f0: {start:.3e}), {elapsed:.0f} s", flush=True)
                running = identity = 0.0
            if time.perf_counter() - started >= 60 * args.minutes:
                break
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out) as tmp:
        torch.save(network.state_dict(), tmp)
    print(f"wrote {args.out} after {step} steps in {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
