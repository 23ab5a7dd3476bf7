"""Stage-by-stage table of the issue-36 variants from their committed validation rows (no evaluation).

Reads ``<name>_f<t>.json`` (σ = 1) and ``<name>_f<t>_s2.json`` (σ = 2) written by
``experiments/diagnostics/diagnose_stages.py --sigmas 1 2`` and the training-free reference rows
(``fstep_s1/_s2``, ``hl_s1/_s2``, ``sharp_s1/_s2``, ``blurred_s1/_s2``) of the same folder, and
writes ``stages.md`` there: for each variant, ODS of every stage at σ = 1 and 2 and PSNR, with
the last stage's change against that network's own f⁰ (issue 36: no trained stage may score below
its f⁰).

    python experiments/delay/stage_summary.py [--folder experiments/results/diagnostics/bsds500_val30_sigma]
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from imuedge.io import atomic_path, markdown_table

FOLDER = Path(__file__).resolve().parents[1] / "results" / "diagnostics" / "bsds500_val30_sigma"
REFERENCES = ("sharp", "blurred", "fstep", "hl")


def _rows(folder: Path) -> dict[str, dict]:
    return {path.stem: json.loads(path.read_text())["row"] for path in sorted(folder.glob("*.json"))}


def render(folder: Path) -> str:
    rows = _rows(folder)
    variants: dict[str, int] = {}
    for name in rows:
        match = re.fullmatch(r"(.+)_f(\d+)", name)
        if match:
            variants[match[1]] = max(variants.get(match[1], 0), int(match[2]))
    lines = [
        "# Every stage of each variant, BSDS500 val (first 30 images), recovered kernels",
        "",
        "Built by `python experiments/delay/stage_summary.py` from the rows of this folder (README: commands).",
        "ODS at σ = 1 (the protocol) / σ = 2 (the BSDS benchmark's Canny scale); PSNR in dB.",
        "",
        "Training-free references:",
        "",
    ]
    reference = [
        [name, rows[f"{name}_s1"]["ODS"], rows[f"{name}_s2"]["ODS"], rows[f"{name}_s1"]["PSNR"]]
        for name in REFERENCES
        if f"{name}_s1" in rows and f"{name}_s2" in rows
    ]
    lines += markdown_table(("row", "ODS σ=1", "ODS σ=2", "PSNR"), reference)
    lines += ["", "Stages (f⁰ is each network's own first f-step, with its learned λ⁽⁰⁾):", ""]
    table = []
    for variant, last in variants.items():
        if not all(f"{variant}_f{t}_s2" in rows for t in range(last + 1)):
            continue
        for sigma, suffix in ((1, ""), (2, "_s2")):
            scores = [rows[f"{variant}_f{t}{suffix}"]["ODS"] for t in range(last + 1)]
            cells = [f"{value:.4f}" for value in scores] + [""] * (4 - last)
            psnr = rows[f"{variant}_f{last}"]["PSNR"]
            table.append([variant, sigma, *cells, f"{scores[-1] - scores[0]:+.4f}", psnr])
    lines += markdown_table(("variant", "σ", "f⁰", "f¹", "f²", "f³", "f⁴", "last − f⁰", "PSNR last"), table)
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--folder", type=Path, default=FOLDER)
    args = parser.parse_args()
    text = render(args.folder)
    print(text)
    with atomic_path(args.folder / "stages.md") as tmp:
        tmp.write_text(text)


if __name__ == "__main__":
    main()
