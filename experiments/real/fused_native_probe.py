"""Probe: the working scale's output for the coarse band, the photo-size deconvolution for the fine one.

    python experiments/real/fused_native_probe.py deepgyro_shield [--scale-error 1.1] [--lams 2000 500]

Makes the capture's full-size twin, runs HL with deconvolve_at=working and =native (native lam given
at the photo's size), then fuses offline: lowpass_σ(working) + (native − lowpass_σ(native)) for a few
σ (photo pixels), scored as real_twin.py scores (PSNR, edge F σ=1/2 against the sharp frames).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import real_twin  # noqa: E402

from imuedge.io import atomic_path  # noqa: E402


def lowpass(image: np.ndarray, sigma: float) -> np.ndarray:
    return cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("capture")
    parser.add_argument("--scale-error", type=float, default=1.1)
    parser.add_argument("--lams", type=float, nargs="+", default=[2000.0, 500.0])
    parser.add_argument("--sigmas", type=float, nargs="+", default=[2.0, 4.0, 8.0])
    parser.add_argument("--twins", type=Path, default=Path("outputs/twins"))
    parser.add_argument("--results", type=Path, default=Path("experiments/results/real_twins_fused"))
    args = parser.parse_args()
    folder = args.twins / f"{args.capture}_fused"
    errors = {"scale": args.scale_error, "exposure": 1.0, "bias": (0.0, 0.0, 0.0)}
    truth = json.loads((real_twin.ROOT / "experiments/results/real" / args.capture / "tls.json").read_text())
    twin = real_twin.make_twin(args.capture, folder, truth["time_offset_s"], errors=errors, full_size=True)
    scale = twin["scale"]
    rows, outputs = [], {}
    runs = {"working": ["deconvolve_at=working"]}
    for lam in args.lams:
        runs[f"native lam {lam:g}"] = ["deconvolve_at=native", f"+options.hl.lam={lam / scale**2:g}"]
    for name, extra in runs.items():
        out = folder / "out" / name.replace(" ", "_")
        began = time.perf_counter()
        real_twin.run_method(folder, "hl", "auto", out, extra + ["output_size=native"])
        seconds = time.perf_counter() - began
        frames = real_twin.score(out, twin["sharp"], skipped_as=folder / "images")
        rows.append({"run": name, "seconds": seconds, **_mean(frames)})
        print(rows[-1], flush=True)
        outputs[name] = out
    blurred = real_twin.score(folder / "images", twin["sharp"], ".png")
    rows.insert(0, {"run": "blurred", "seconds": 0, **_mean(blurred)})
    fused_dir = folder / "out" / "fused"
    for lam in args.lams:
        for sigma in args.sigmas:
            fused_dir.mkdir(parents=True, exist_ok=True)
            for stem in twin["sharp"]:
                work = cv2.imread(str(outputs["working"] / f"{stem}_deblurred.png")).astype(np.float32)
                path = outputs[f"native lam {lam:g}"] / f"{stem}_deblurred.png"
                native = cv2.imread(str(path)).astype(np.float32) if path.is_file() else work
                fused = lowpass(work, sigma) + native - lowpass(native, sigma)
                cv2.imwrite(str(fused_dir / f"{stem}_deblurred.png"), np.clip(fused, 0, 255).round().astype(np.uint8))
            frames = real_twin.score(fused_dir, twin["sharp"], skipped_as=folder / "images")
            rows.append({"run": f"fused lam {lam:g} sigma {sigma:g}", "seconds": 0, **_mean(frames)})
            print(rows[-1], flush=True)
    args.results.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.results / f"{args.capture}.json") as tmp:
        tmp.write_text(json.dumps({"scale_error": args.scale_error, "rows": rows}, indent=1) + "\n")


def _mean(frames: list[dict]) -> dict:
    return {
        key: round(float(np.mean([f[key] for f in frames])), 4) for key in ("psnr", "edge_f_sigma1", "edge_f_sigma2")
    }


if __name__ == "__main__":
    main()
