"""The real-capture table (issue 12) from imuedge-deblur reports: burst consistency of every method.

    python experiments/real_table.py experiments/results/real

Reads ``<capture>/<method>.json`` and writes ``results.md`` beside them: per capture, the blurred
frames' row (from the tls report) and one row per method, with the offset and gyro scale used.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from imuedge.cli.deblur_job import describe_offset
from imuedge.io import atomic_path, markdown_table

ORDER = ("tls", "wiener", "hl", "checkpoint")


def table(results: Path) -> str:
    lines = ["# Real captures: burst consistency (issue 12)", ""]
    lines += [
        "Written by `python experiments/real_table.py` from the `imuedge-deblur` reports in this folder",
        "(`experiments/real_deblur.sh`). NCC of the overlap and edge F of consecutive frames, one registered",
        "onto the other with the gyro rotation between their reference times; higher is more consistent.",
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
            f"{offset}, {scale}, axes {first['axes']}, working size "
            f"{first['working_size']}, tiles {first['grid']}, kernel support {first['kernel_size']} px, "
            f"frames {frames}.",
            "",
        ]
        rows = [["blurred", round(first["burst_consistency_mean"]["blurred"]["ncc"], 4),
                 round(first["burst_consistency_mean"]["blurred"]["edge_f"], 4), "", "", "", ""]]  # fmt: skip
        pairs = len(first["burst_consistency"])
        for method in sorted(reports, key=lambda m: ORDER.index(m) if m in ORDER else len(ORDER)):
            report = reports[method]
            mean = report["burst_consistency_mean"][report["method"]]
            seconds = sum(frame["deblur_s"] for frame in report["frames"]) / len(report["frames"])
            better = [sum(pair[report["method"]][measure] > pair["blurred"][measure]
                          for pair in report["burst_consistency"]) for measure in ("ncc", "edge_f")]  # fmt: skip
            counts = [f"{count} / {pairs}" for count in better]
            rows.append([method, round(mean["ncc"], 4), round(mean["edge_f"], 4), round(seconds, 1),
                         round(report["timing_s"]["total"], 1), *counts])  # fmt: skip
        header = ["method", "NCC", "edge F", "deblur s / frame", "run s", "pairs above blurred (NCC)",
                  "pairs above blurred (edge F)"]  # fmt: skip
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
