"""Table 2 with the delay recovered from the image (issue 22), from the committed result rows.

    python experiments/delay/delay_summary.py

Reads the rows that ``imuedge-eval`` wrote for the BSDS500 test split with each kernel source
(``experiments/results/eval/bsds500_delay_test/``, made by ``experiments/delay/delay_rows.sh`` and
``experiments/delay/train_recovered.sh``) beside today's Table 2 (``bsds500_calibrated/``: the
estimated-kernel half), prints one table that says which information each row's kernel uses, the
share of the sharp − blurred ODS gap each row closes, and how much of the distance from HL with
the estimated kernel to HL with the true delay the recovered kernel covers; writes it to
``experiments/results/delay/table2_recovered.md``. No evaluation is run.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
from paper import table2_summary

from imuedge.io import atomic_path, markdown_table

EVAL = Path(__file__).resolve().parents[1] / "results" / "eval"
OUT = Path(__file__).resolve().parents[1] / "results" / "delay" / "table2_recovered.md"
#: (folder, row file, method, the kernel information it uses)
ROWS = [
    ("bsds500_calibrated", "sharp", "sharp", "–"),
    ("bsds500_calibrated", "blurred", "blurred", "–"),
    ("bsds500_calibrated", "wiener", "Wiener", "estimated (measured window, delayed)"),
    ("bsds500_delay_test", "wiener_recovered", "Wiener", "**recovered** (delay from the image)"),
    ("bsds500_delay_test", "wiener_oracle_delay", "Wiener", "oracle: true delay"),
    ("bsds500_calibrated", "hl", "HL", "estimated (measured window, delayed)"),
    ("bsds500_delay_test", "hl_mean_delay", "HL", "oracle: calibrated mean offset"),
    ("bsds500_delay_test", "hl_recovered", "HL", "**recovered** (delay from the image)"),
    ("bsds500_delay_test", "hl_oracle_delay", "HL", "oracle: true delay"),
    (
        "bsds500_delay_test",
        "f0_lam0.5",
        "regularised FFT deconvolution (TLS f⁰ step alone, λ⁽⁰⁾ = 0.5), no training",
        "**recovered**",
    ),
    ("bsds500_calibrated", "deblurgan_v2", "DeblurGAN-v2 (blind), lr 1e-3", "none"),
    ("bsds500_calibrated", "fdn", "FDN, lr 1e-3, trained on estimated", "estimated"),
    ("bsds500_calibrated", "ircnn", "IRCNN, lr 3e-4, trained on estimated", "estimated"),
    ("bsds500_calibrated", "ours_none_lr3e-4", "ours `loss=none`, lr 3e-4, trained on estimated", "estimated"),
    (
        "bsds500_calibrated",
        "ours_none",
        'ours, shipped `pretrained("small")` (lr 1e-3, trained on estimated)',
        "estimated",
    ),
    ("bsds500_delay_test", "fdn_recovered", "FDN, lr 1e-3, **trained on recovered**", "**recovered**"),
    ("bsds500_delay_test", "ircnn_recovered", "IRCNN, lr 3e-4, **trained on recovered**", "**recovered**"),
    (
        "bsds500_delay_test",
        "shipped_small_recovered",
        'ours, shipped `pretrained("small")`, the same weights',
        "**recovered**",
    ),
    (
        "bsds500_delay_test",
        "ours_none_recovered",
        "ours `loss=none`, lr 3e-4, λ⁽⁰⁾ = 2, **trained on recovered**",
        "**recovered**",
    ),
    (
        "bsds500_delay_test",
        "ours_none_recovered_lam0.5",
        "ours `loss=none`, lr 3e-4, λ⁽⁰⁾ = 0.5 (chosen on validation), **trained on recovered**",
        "**recovered**",
    ),
    (
        "bsds500_delay_test",
        "ours_none_rec_l8",
        "ours `loss=none`, lr 3e-4, λ = (0.5, 8) (untrained stages keep f⁰), **trained on recovered**",
        "**recovered**",
    ),
    (
        "bsds500_delay_test",
        "ours_all_rec_l8",
        "ours `loss=all` (tolerant edge loss + 1000 × eq. 12), lr 3e-4, λ = (0.5, 8), **trained on recovered**",
        "**recovered**",
    ),
]


def load(evaluations: Path = EVAL) -> dict[tuple[str, str], dict]:
    """The committed rows of every folder :data:`ROWS` names, by ``(folder, row file)``."""
    return {
        (folder, name): row
        for folder in {f for f, *_ in ROWS}
        for name, row in table2_summary.load(evaluations / folder).items()
    }


def table(records: dict[tuple[str, str], dict]) -> list[str]:
    sharp = records[("bsds500_calibrated", "sharp")]["row"]["ODS"]
    blurred = records[("bsds500_calibrated", "blurred")]["row"]["ODS"]
    rows = []
    for folder, name, method, kernel in ROWS:
        if (folder, name) not in records:
            continue
        row = records[(folder, name)]["row"]
        closed = "" if name in ("sharp", "blurred") else f"{100 * (row['ODS'] - blurred) / (sharp - blurred):+.0f} %"
        psnr = "–" if name == "sharp" else row["PSNR"]
        rows.append([method, kernel, f"{row['ODS']:.4f}", f"{row['OIS']:.4f}", f"{row['AP']:.4f}", psnr, closed])
    header = ["method", "kernel information", "ODS", "OIS", "AP", "PSNR (dB)", "gap closed (ODS)"]
    return markdown_table(header, rows)


def verdicts(records: dict[tuple[str, str], dict]) -> list[str]:
    ods = {name: row["row"]["ODS"] for (_, name), row in records.items()}
    lines = []
    if {"hl", "hl_recovered", "hl_oracle_delay"} <= set(ods):
        share = (ods["hl_recovered"] - ods["hl"]) / (ods["hl_oracle_delay"] - ods["hl"])
        lines.append(
            f"* HL with recovered kernels covers {100 * share:.0f} % of the distance from HL with the estimated "
            f"kernel ({ods['hl']:.4f}) to HL with the true delay ({ods['hl_oracle_delay']:.4f}) "
            f"(issue 22 asks ≥ 75 %): {ods['hl_recovered']:.4f}."
        )
    gap = ods["sharp"] - ods["blurred"]
    learned = (
        "fdn_recovered",
        "ircnn_recovered",
        "shipped_small_recovered",
        "ours_none_recovered",
        "ours_none_recovered_lam0.5",
        "ours_none_rec_l8",
        "ours_all_rec_l8",
    )
    for name in (*learned, "f0_lam0.5"):
        if name in ods:
            share = (ods[name] - ods["blurred"]) / gap
            lines.append(
                f"* `{name}` closes {100 * share:.0f} % of the sharp − blurred gap (issue 22 asks "
                "≥ 80 % of ours; the paper's ours 94 %)."
            )
    missing = [name for _, name, _, _ in ROWS if name not in ods]
    if missing:
        lines.append("* Not scored yet: " + ", ".join(f"`{name}`" for name in missing) + ".")
    return lines


def text(records: dict[tuple[str, str], dict]) -> str:
    lines = [
        "# Table 2 with the delay recovered from the image (BSDS500 test split, calibrated blur)",
        "",
        "Built by `python experiments/delay/delay_summary.py` from the committed rows of "
        "`experiments/results/eval/bsds500_calibrated/` (the estimated-kernel half, Table 2 as it was) and "
        "`experiments/results/eval/bsds500_delay_test/`; the same 200 blurred test images in every row.",
        "",
        *table(records),
        "",
        *verdicts(records),
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    content = text(load())
    print(content)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(OUT) as tmp:
        tmp.write_text(content)


if __name__ == "__main__":
    main()
