"""Table 2 at CPU scale from the committed result rows, beside the paper's numbers.

    python experiments/paper/table2_summary.py [experiments/results/eval/bsds500_calibrated]

Reads the ``<name>.json`` rows that ``imuedge-eval`` wrote for the BSDS500 test split, prints the
table (ODS, OIS, AP, PSNR, the share of the sharp − blurred ODS gap each row closes, the paper's
ODS / OIS) and a paired comparison of ours with and without the edge loss over the 200 test images
(per-image best F, Wilcoxon signed-rank test), and writes both to ``table2.md`` in the same folder.
No training or evaluation is run: the table is rebuilt from the files.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
from scipy.stats import wilcoxon
from tools.result_files import committed

from imuedge.io import atomic_path, markdown_table

#: (row file, what the table calls it, the paper's Table 2 ODS / OIS or None)
ROWS = [
    ("sharp", "sharp", (0.573, 0.605)),
    ("blurred", "blurred", (0.504, 0.540)),
    ("wiener", "Wiener (estimated kernel)", None),
    ("hl", "HL (estimated kernel)", (0.537, 0.576)),
    ("deblurgan_v2", "DeblurGAN-v2, lr 1e-3", (0.557, 0.583)),
    ("fdn", "FDN, lr 1e-3", (0.561, 0.581)),
    ("ircnn", "IRCNN, lr 3e-4", (0.564, 0.590)),
    ("ours_none_lr3e-4", "ours, `loss=none` (eq. 12), lr 3e-4", None),
    ("ours_all", "ours, `loss=all` (edge loss + 1000 × eq. 12), lr 3e-4", (0.569, 0.596)),
    ("ours_none", 'ours, `loss=none`, lr 1e-3 (the shipped `pretrained("small")`)', None),
]
PAIR = ("ours_all", "ours_none_lr3e-4")


def load(folder: Path) -> dict[str, dict]:
    return {path.stem: json.loads(path.read_text()) for path in committed(sorted(folder.glob("*.json")))}


def image_f(record: dict) -> dict[str, float]:
    summary = record["summary"]
    return {name: best[3] for name, best in zip(summary["names"], summary["image_best"], strict=True)}


def table(records: dict[str, dict]) -> list[str]:
    sharp, blurred = records["sharp"]["row"]["ODS"], records["blurred"]["row"]["ODS"]
    rows = []
    for name, label, paper in ROWS:
        if name not in records:
            continue
        row = records[name]["row"]
        closed = "" if name in ("sharp", "blurred") else f"{100 * (row['ODS'] - blurred) / (sharp - blurred):+.0f} %"
        psnr = "–" if name == "sharp" else row["PSNR"]
        paper_cell = "–" if paper is None else f"{paper[0]:.3f} / {paper[1]:.3f}"
        rows.append([label, f"{row['ODS']:.4f}", f"{row['OIS']:.4f}", f"{row['AP']:.4f}", psnr, closed, paper_cell])
    header = ["method", "ODS", "OIS", "AP", "PSNR (dB)", "gap closed (ODS)", "paper ODS / OIS"]
    return markdown_table(header, rows)


def paired(records: dict[str, dict]) -> list[str]:
    first, second = PAIR
    if first not in records or second not in records:
        return [f"(paired comparison: needs both {first} and {second})"]
    a, b = image_f(records[first]), image_f(records[second])
    names = sorted(set(a) & set(b))
    difference = np.array([a[n] - b[n] for n in names])
    statistic = wilcoxon(difference)
    return [
        f"Paired over the {len(names)} test images, per-image best F of {first} − {second}: mean "
        f"{difference.mean():+.4f}, median {np.median(difference):+.4f}, {int((difference > 0).sum())} images "
        f"better, {int((difference < 0).sum())} worse; Wilcoxon signed-rank p = {statistic.pvalue:.3g}.",
    ]


def render(folder: Path) -> str:
    """The text of ``table2.md`` for the rows in ``folder``."""
    return text(load(folder))


def text(records: dict[str, dict]) -> str:
    """The text of ``table2.md`` for rows already loaded (:func:`load`)."""
    lines = [
        "# Table 2 at CPU scale (BSDS500 test split, calibrated blur)",
        "",
        "Built by `python experiments/paper/table2_summary.py` from the rows beside this file.",
        "",
        *table(records),
        "",
        *paired(records),
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "experiments/results/eval/bsds500_calibrated")
    text = render(folder)
    print(text)
    with atomic_path(folder / "table2.md") as tmp:
        tmp.write_text(text)


if __name__ == "__main__":
    main()
