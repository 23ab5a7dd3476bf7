"""Oracle rows that tell the TLS network's failures apart (issue 11), scored like every other row.

Each row deblurs the BSDS500 validation split (calibrated ``handshake`` blur, estimated kernel)
and is scored by :func:`imuedge.evaluation.evaluate_method` (align, Canny, BSDS benchmark), then
written with :func:`imuedge.evaluation.write_row` into ``--out`` beside the trained rows that
``imuedge-eval method=checkpoint results_dir=<out> split=val`` adds. Rows:

* ``blurred``, ``sharp``: the two references;
* ``f0_lam<λ>``: the initial f-step alone at several ``λ⁽⁰⁾``, with the estimated kernel, and
  ``f0_true_lam<λ>`` with the true kernel (what kernel error alone costs);
* ``fstep_z_sharp``: the f-step with the *sharp* image as prior ``z`` and ``u = 0``: the best any
  denoiser can do without the kernel-error term;
* ``fstep_z_sharp_u_oracle``: the same with the oracle correction ``u* = g − k̂ ⊛ f``: what the
  u-step could give if it were perfect;
* ``untrained_orthogonal`` / ``untrained_zero_init``: an untrained small ``TLSDeblur`` with Nan &
  Ji's orthogonal initialisation everywhere, and with zero-initialised last layers.

    python experiments/diagnostics/diagnose_tls.py --out experiments/results/diagnostics/bsds500_val

``--kernel-source recovered`` scores the same rows with the kernels of the delay recovered from
each image (issue 22: which λ⁽⁰⁾ suits a kernel that is no longer wrong).

(The rows committed were made while ``handshake`` was still ``handshake_mild``, with
``--gyro-scale 5``: the same shake as today's ``handshake`` with ``--gyro-scale 1``.)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.deconv import TLSDeblur, fft_convolve, fft_deconv
from imuedge.evaluation import evaluate_method, result_row, write_row
from imuedge.imu.presets import load_preset
from imuedge.paths import delay_cache_dir


def scaled_preset(name: str, gyro_scale: float):
    """An IMU preset with its gyro σ scaled (the calibration knob of issue 11)."""
    preset = load_preset(name).as_dict()
    preset["gyro_std"] = [value * gyro_scale for value in preset["gyro_std"]]
    return preset


def rows() -> dict:
    """Name → ``method(blurred, kernel, sharp)`` of every row scored with the estimated kernel."""

    def f0(lam):
        return lambda blurred, kernel, sharp: fft_deconv(blurred, kernel, lam=lam)

    def untrained(zero_init):
        torch.manual_seed(0)
        net = TLSDeblur.from_preset("small", zero_init=zero_init).eval()
        return lambda blurred, kernel, sharp: net(blurred, kernel)[-1]

    def z_sharp(oracle_u, lam=0.5):
        def method(blurred, kernel, sharp):
            u = blurred - fft_convolve(sharp, kernel, "replicate") if oracle_u else None
            return fft_deconv(blurred, kernel, u, sharp, lam)

        return method

    table = {"blurred": lambda blurred, kernel, sharp: blurred, "sharp": lambda blurred, kernel, sharp: sharp}
    for lam in (0.005, 0.05, 0.5, 2, 8):
        table[f"f0_lam{lam:g}"] = f0(lam)
    table["fstep_z_sharp"] = z_sharp(False)
    table["fstep_z_sharp_u_oracle"] = z_sharp(True)
    table["fstep_z_sharp_lam8"] = z_sharp(False, 8.0)  # a perfect prior pulled harder: kernel error left in u
    table["untrained_orthogonal"] = untrained(False)
    table["untrained_zero_init"] = untrained(True)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--imu", default="handshake", help="IMU preset (conf/imu)")
    parser.add_argument("--gyro-scale", type=float, default=1.0, help="× the preset's gyro σ")
    parser.add_argument("--kernel-size", type=int, default=129)
    parser.add_argument("--split", default="val")
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--only", nargs="*", default=None, help="row names to run (default: all)")
    parser.add_argument("--cache", default=None, help="dataset cache folder (shared by the rows)")
    parser.add_argument(
        "--kernel-source",
        default="estimated",
        help="the kernel of the rows that are not true-kernel oracles (estimated, recovered, …)",
    )
    parser.add_argument("--out", type=Path, default=Path("experiments/results/diagnostics/bsds500_val"))
    parser.add_argument("--sigmas", type=float, nargs="*", default=[1.0], help="Canny σ of the edge maps (1: protocol)")
    parser.add_argument("--delay-cache", default=str(delay_cache_dir()), help="recovered delays ('': none)")
    args = parser.parse_args()
    common = {
        "source": "bsds500",
        "split": args.split,
        "imu": scaled_preset(args.imu, args.gyro_scale),
        "kernel_size": args.kernel_size,
        "cache_dir": args.cache,
        "delay_cache_dir": args.delay_cache or None,
    }
    estimated = SyntheticBlurDataset(**common, kernel_source=args.kernel_source)
    exact = SyntheticBlurDataset(**common, kernel_source="exact")
    table = rows()
    true_rows = {f"f0_true_lam{lam:g}": lambda b, k, s, lam=lam: fft_deconv(b, k, lam=lam) for lam in (0.005, 0.05)}
    jobs = [(name, estimated, method) for name, method in table.items()]
    jobs += [(name, exact, method) for name, method in true_rows.items()]
    for name, dataset, method in jobs:
        if args.only and name not in args.only:
            continue
        for sigma in args.sigmas:
            summary, extra = evaluate_method(
                dataset, method, args.limit, workers=args.workers, progress=False, edge_sigma=sigma
            )
            row = result_row(
                name + ("" if sigma == 1 else f"_s{sigma:g}"),
                "diagnostic",
                dataset,
                summary,
                extra,
                imu=args.imu,
                gyro_scale=args.gyro_scale,
                kernel=dataset.kernel_source,
            )
            write_row(args.out, row, summary)
            print(" ".join(f"{k}={v}" for k, v in row.items()), flush=True)


if __name__ == "__main__":
    main()
