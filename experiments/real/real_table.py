"""The real-capture table (issues 12, 23) from imuedge-deblur reports: burst consistency of every method.

    python experiments/real/real_table.py experiments/results/real

Reads ``<capture>/<method>.json`` and writes ``results.md`` beside them: per capture, the blurred
frames' row (from the tls report) and one row per method, with the offset and gyro scale used, and
each method's gain over the blurred frames with its bootstrap interval over the pairs (a method
is said to beat the blurred frames only where that interval lies above 0).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from imuedge.io import atomic_path, markdown_table
from imuedge.real.capture import describe_offset

ORDER = ("blurred", "tls", "wiener", "hl", "fstep", "checkpoint")


def table(results: Path) -> str:
    lines = ["# Real captures: burst consistency (issues 12, 23)", ""]
    lines += [
        "Written by `python experiments/real/real_table.py` from the `imuedge-deblur` reports in this folder",
        "(`experiments/real/real_deblur.sh`). NCC of the overlap and edge F of consecutive frames, one registered",
        "onto the other (the registration of each report; `images`: ECC on the blurred frames, the same for",
        "every method); higher is more consistent. Gain: mean over the pairs of method − blurred, with a",
        '95 % bootstrap interval over the pairs; the verdict is "above" or "below" blurred only where',
        "the interval excludes 0. Residual blur: how much of the gyro kernels' spectral signature each",
        "output frame still holds (`imuedge.blur_spectra.residual_blur`, mean over the frames; about 0.5–0.8",
        "blurred, 0 once the blur is gone, below 0 where a deconvolution lifts the kernel's weak frequencies, noise,",
        "past the rest), and on how many frames the method's is nearer 0 than the blurred frame's.",
        "Next-frame prediction (reports from 2026-12-24 on; `imuedge.real.consistency.cross_frame_prediction`):",
        "each frame's output warped onto the next frame, blurred with that frame's own gyro kernels and",
        "compared with it as recorded (NCC of the detail band, a difference of Gaussians at 1 and 2 px);",
        "gain over the blurred frame put through the same steps. On a still-scene twin, where the truth is",
        "known, it ranks the methods as their edge F against the sharp frames does, where the burst",
        "consistency calls every deconvolution below blurred (docs/real-photos.md).",
        "",
    ]
    for capture in sorted(p for p in results.iterdir() if p.is_dir()):
        reports = {p.stem: json.loads(p.read_text()) for p in capture.glob("*.json")}
        if not reports:
            continue
        first = reports.get("tls") or next(iter(reports.values()))
        offset = f"time offset {describe_offset(first)}"
        scale = f"gyro scale {first['gyro_scale']:.3f} ({first['gyro_scale_source']})"
        frames = [frame["frame"] for frame in first["frames"]]
        lines += [f"## {capture.name}", ""]
        lines += [
            f"{offset}; {scale}; registration {first.get('registration', 'gyro')}; axes {first['axes']}; working "
            f"size {first['working_size']}, output size {first.get('output_size', first['working_size'])}; tiles "
            f"{first['grid']}, kernel support {first['kernel_size']} px; frames {frames}.",
            "",
        ]
        blurred = first["burst_consistency_mean"]["blurred"]
        residual = first.get("residual_blur_mean", {}).get("blurred")
        rows = [
            [
                "blurred",
                round(blurred["ncc"], 4),
                round(blurred["edge_f"], 4),
                "",
                "",
                "",
                "" if residual is None else round(residual, 3),
                "",
                "",
                "",
            ]
        ]
        for method in sorted(reports, key=lambda m: ORDER.index(m) if m in ORDER else len(ORDER)):
            report = reports[method]
            mean = report["burst_consistency_mean"][report["method"]]
            seconds = sum(frame["deblur_s"] for frame in report["frames"]) / len(report["frames"])
            gains = []
            for measure in ("ncc", "edge_f"):
                gain = report.get("burst_consistency_gain", {}).get(measure)
                if gain is None:
                    gains.append("")
                    continue
                spread = "" if gain["interval"] is None else " [{:+.4f}, {:+.4f}]".format(*gain["interval"])
                gains.append(f"{gain['mean']:+.4f}{spread} {gain['verdict']}")
            gain = report.get("prediction_gain", {}).get("detail")
            if gain is None:
                gains.append("")
            else:
                spread = "" if gain["interval"] is None else " [{:+.4f}, {:+.4f}]".format(*gain["interval"])
                gains.append(f"{gain['mean']:+.4f}{spread} {gain['verdict']}")
            residual = report.get("residual_blur_mean", {}).get(report["method"])
            lower = "" if residual is None else f"{report['residual_blur_smaller']} / {len(report['frames'])}"
            label = method
            if method == "blurred":  # the blurred frames through the run's steps: rectified when it rectifies
                label = "blurred, rectified (no deblur)" if report["settings"].get("rectify") else "blurred (output)"
            rows.append(
                [
                    label,
                    round(mean["ncc"], 4),
                    round(mean["edge_f"], 4),
                    *gains,
                    "" if residual is None else round(residual, 3),
                    lower,
                    round(seconds, 1),
                    round(report["timing_s"]["total"], 1),
                ]
            )
        header = [
            "method",
            "NCC",
            "edge F",
            "NCC gain over blurred",
            "edge F gain over blurred",
            "next-frame prediction detail gain",
            "residual blur",
            "frames with residual blur nearer 0",
            "deblur s / frame",
            "run s",
        ]
        lines += markdown_table(header, rows) + [""]
    return "\n".join(lines)


def main() -> None:
    results = Path(sys.argv[1] if len(sys.argv) > 1 else "experiments/results/real")
    text = table(results)
    with atomic_path(results / "results.md") as tmp:
        tmp.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
