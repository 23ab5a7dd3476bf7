"""Every stage of a TLS network scored like a row of Table 2: where does training help or hurt edges?

The unrolled network returns ``[f⁰, f¹, …, f^N]``; this scores each ``f^t`` on a BSDS500 split
(align, Canny, BSDS benchmark: :func:`imuedge.evaluation.evaluate_method`) and writes one row per
stage (``<name>_f<t>``) with :func:`imuedge.evaluation.write_row`. ``--checkpoint untrained``
scores the untrained network of ``--overrides`` (the zero-initialised preset: what training starts
from). One forward pass per image serves every stage and every detector scale (``--sigmas 1 2``:
rows ``<name>_f<t>`` at σ = 1, the protocol, and ``<name>_f<t>_s2`` at σ = 2). Recovered delays are
read from the data's delay cache (``--delay-cache``), so a second network on the same split
searches none.

    python experiments/diagnostics/diagnose_stages.py --checkpoint logs/table2_bsds_cpu/NAME/checkpoints/last.ckpt \\
        --name NAME --kernel-source recovered --limit 30 \\
        --out experiments/results/diagnostics/bsds500_val30_recovered
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.deconv import TLSDeblur
from imuedge.evaluation import evaluate_method, result_row, write_row
from imuedge.paths import delay_cache_dir


def load_network(checkpoint: str, overrides: dict, weights: Path | None = None) -> torch.nn.Module:
    """The TLS network of a checkpoint (or the shipped ``small``), or an untrained preset (with ``weights``:
    a saved state dict of it, e.g. a pretrained prior of ``pretrain_prior.py``)."""
    if checkpoint == "untrained":
        torch.manual_seed(0)
        network = TLSDeblur.from_preset("small", **overrides).eval()
        if weights is not None:
            network.load_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
        return network
    from imuedge.lit import load_module
    from imuedge.paths import existing_checkpoint

    return load_module(existing_checkpoint(checkpoint), map_location="cpu")


class StageCache:
    """``stage(t)`` → a method returning ``f^t``. The first pass runs the network and keeps every
    stage of every image (in the order evaluate_method visits them); later passes read them back."""

    def __init__(self, network: torch.nn.Module):
        self.network, self.outputs, self.calls = network, [], 0

    def stage(self, index: int):
        self.calls = 0

        def method(blurred, kernel, sharp):
            if self.calls == len(self.outputs):
                with torch.no_grad():
                    self.outputs.append([estimate.detach() for estimate in self.network(blurred, kernel)])
            estimate = self.outputs[self.calls][index]
            self.calls += 1
            return estimate

        return method


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", required=True, help="a checkpoint, 'small', or 'untrained'")
    parser.add_argument("--name", required=True, help="row name prefix")
    parser.add_argument("--overrides", default="{}", help="TLSDeblur arguments for 'untrained' (JSON)")
    parser.add_argument("--weights", type=Path, default=None, help="a TLSDeblur state dict for 'untrained'")
    parser.add_argument("--split", default="val")
    parser.add_argument("--limit", type=int, default=30)
    parser.add_argument("--kernel-source", default="recovered")
    parser.add_argument("--kernel-size", type=int, default=129)
    parser.add_argument("--stages", type=int, nargs="*", default=None, help="stage indices (default: all)")
    parser.add_argument("--cache", default=None, help="dataset cache folder (shared by runs)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--sigmas", type=float, nargs="*", default=[1.0], help="Canny σ of the edge maps (1: protocol)")
    parser.add_argument("--delay-cache", default=str(delay_cache_dir()), help="recovered delays ('': none)")
    parser.add_argument("--out", type=Path, default=Path("experiments/results/diagnostics/bsds500_val30_recovered"))
    args = parser.parse_args()
    network = load_network(args.checkpoint, json.loads(args.overrides), args.weights)
    num_stages = len(network(torch.rand(1, 1, 64, 64), torch.full((1, 1, 5, 5), 1 / 25)))
    tls = getattr(network, "net", network)
    if hasattr(tls, "current_lambdas"):  # what training did to the f-steps' weights
        print("lambdas", [round(value, 4) for value in tls.current_lambdas()], flush=True)
    dataset = SyntheticBlurDataset(
        source="bsds500",
        split=args.split,
        imu="handshake",
        kernel_size=args.kernel_size,
        kernel_source=args.kernel_source,
        cache_dir=args.cache,
        delay_cache_dir=args.delay_cache or None,
    )
    cache = StageCache(network)
    # One scoring pass per stage; the network runs in the first pass only (items are regenerated
    # in each pass, or read from --cache).
    for sigma in args.sigmas:
        for index in args.stages if args.stages is not None else range(num_stages):
            summary, extra = evaluate_method(
                dataset, cache.stage(index), args.limit, workers=args.workers, progress=False, edge_sigma=sigma
            )
            name = f"{args.name}_f{index}" + ("" if sigma == 1 else f"_s{sigma:g}")
            row = result_row(
                name, "diagnostic", dataset, summary, extra, kernel=dataset.kernel_source, checkpoint=args.checkpoint
            )
            write_row(args.out, row, summary)
            print(" ".join(f"{k}={v}" for k, v in row.items()), flush=True)


if __name__ == "__main__":
    main()
