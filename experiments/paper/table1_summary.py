"""Table 1 (the loss ablation) at CPU scale with seeds, beside the paper's numbers.

    python experiments/paper/table1_summary.py [--collect-logs logs/table2_bsds_cpu]

Reads the ``imuedge-eval`` rows of every run of ``experiments/paper/table1_bsds_cpu.sh``
(``experiments/results/eval/bsds500_table1/t1_<loss>_s<seed>.json``; seed 0 of ``none`` and ``all``
are Table 2's rows ``ours_none_lr3e-4`` and ``ours_all`` in ``bsds500_calibrated``, the same
command), and writes ``table1.md`` beside them: per loss the mean ± standard deviation over seeds
of ODS, OIS, AP and PSNR, the training steps each run reached in its 30 minutes, and paired
comparisons of the losses over the 200 test images (each image's best F averaged over the seeds,
Wilcoxon signed-rank test). No training or evaluation is run.

``--collect-logs DIR`` first copies each run's step count, wall time and validation curve (every
200 steps on 8 validation images) from its run folder ``DIR/<name>`` (not committed) into
``experiments/results/paper_suite/training_runs.json``, which the table then reads (not beside
the rows: ``imuedge-eval`` reads every JSON file of its results folder as a row). The same file
holds the Fig. 4 runs (``python experiments/paper/paper_suite.py --collect-logs DIR`` records both).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
from paper.table2_summary import image_f
from scipy.stats import wilcoxon
from tools.result_files import committed

from imuedge.io import atomic_path, markdown_table

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "experiments" / "results" / "eval" / "bsds500_table1"
TABLE2 = ROOT / "experiments" / "results" / "eval" / "bsds500_calibrated"
TRAINING = ROOT / "experiments" / "results" / "paper_suite" / "training_runs.json"
#: loss → (what the table calls it, the paper's Table 1 ODS / OIS)
LOSSES = {
    "none": ("no edge information (`loss=none`)", (0.558, 0.585)),
    "output": ("edge loss on the output (`loss=output`)", (0.566, 0.593)),
    "all": ("edge loss on every stage (`loss=all`)", (0.569, 0.596)),
}
#: Seed-0 runs that Table 2 already holds (same command as the Table 1 rows).
TABLE2_RUNS = {("none", 0): "ours_none_lr3e-4", ("all", 0): "ours_all"}
METRICS = ("ODS", "OIS", "AP", "PSNR")


def run_files(table1: Path, table2: Path | None, committed_only: bool = True) -> dict[tuple[str, int], Path]:
    """``(loss, seed)`` → the eval row of that run (the committed rows only, unless ``committed_only`` is off).

    ``table2``: the folder of Table 2's seed-0 rows, or ``None`` when every run is in ``table1``.
    """
    files = {}
    rows = sorted(table1.glob("t1_*_s*.json"))
    for path in committed(rows) if committed_only else rows:
        loss, seed = path.stem[len("t1_") :].rsplit("_s", 1)
        files[(loss, int(seed))] = path
    for key, name in TABLE2_RUNS.items() if table2 is not None else ():
        row = table2 / f"{name}.json"
        if key not in files and row.is_file() and committed([row]):
            files[key] = row
    return files


def load_records(table1: Path = TABLE1, table2: Path | None = TABLE2, committed_only: bool = True) -> dict:
    """``(loss, seed)`` → that run's eval row, read (:func:`run_files`)."""
    return {key: json.loads(path.read_text()) for key, path in run_files(table1, table2, committed_only).items()}


def seed_spread(records: dict[tuple[str, int], dict]) -> float | None:
    """The largest standard deviation of ODS over one loss's seeds (losses with ≥ 2 seeds), or ``None``."""
    spreads = []
    for loss in LOSSES:
        values = [records[key]["row"]["ODS"] for key in sorted(records) if key[0] == loss]
        if len(values) >= 2:
            spreads.append(float(np.std(values, ddof=1)))
    return max(spreads) if spreads else None


def load_training(training_file: Path = TRAINING) -> dict[str, dict]:
    """The steps and validation curves :func:`collect_logs` recorded (empty before the first)."""
    return json.loads(training_file.read_text()) if training_file.is_file() else {}


def _mean_std(values: list[float], digits: int) -> str:
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{np.mean(values):.{digits}f} ± {np.std(values, ddof=1):.{digits}f}"


def table(records: dict[tuple[str, int], dict], training: dict[str, dict]) -> list[str]:
    rows = []
    for loss, (label, paper) in LOSSES.items():
        seeds = sorted(seed for (name, seed) in records if name == loss)
        if not seeds:
            continue
        cells = [label, ", ".join(str(s) for s in seeds)]
        for metric in METRICS:
            cells.append(_mean_std([records[(loss, s)]["row"][metric] for s in seeds], 2 if metric == "PSNR" else 4))
        steps = [
            training[records[(loss, s)]["row"]["name"]]["steps"]
            for s in seeds
            if records[(loss, s)]["row"]["name"] in training
        ]
        cells.append("" if not steps else str(steps[0]) if len(steps) == 1 else f"{min(steps)}–{max(steps)}")
        cells.append(f"{paper[0]:.3f} / {paper[1]:.3f}")
        rows.append(cells)
    header = ["loss", "seeds", "ODS", "OIS", "AP", "PSNR (dB)", "training steps", "paper ODS / OIS"]
    return markdown_table(header, rows)


def per_seed(records: dict[tuple[str, int], dict]) -> list[str]:
    keys = [(loss, seed) for loss in LOSSES for seed in sorted(s for (n, s) in records if n == loss)]
    rows = [
        [
            loss,
            str(seed),
            records[(loss, seed)]["row"]["name"],
            *(str(records[(loss, seed)]["row"][m]) for m in METRICS),
        ]
        for loss, seed in keys
    ]
    return markdown_table(["loss", "seed", "row", *METRICS], rows)


PAIRS = (("all", "none"), ("output", "none"), ("all", "output"))


def paired_differences(records: dict[tuple[str, int], dict]) -> dict[tuple[str, str], np.ndarray]:
    """Per test image, the difference of two losses' best F (each averaged over that loss's seeds)."""
    means = {}
    for loss in LOSSES:
        per_run = [image_f(records[key]) for key in sorted(records) if key[0] == loss]
        if per_run:
            names = sorted(set.intersection(*(set(run) for run in per_run)))
            means[loss] = {name: float(np.mean([run[name] for run in per_run])) for name in names}
    differences = {}
    for first, second in PAIRS:
        if first in means and second in means:
            names = sorted(set(means[first]) & set(means[second]))
            differences[(first, second)] = np.array([means[first][n] - means[second][n] for n in names])
    return differences


def paired(differences: dict[tuple[str, str], np.ndarray]) -> list[str]:
    """One line per pair of losses from :func:`paired_differences`."""
    lines = []
    for first, second in PAIRS:
        if (first, second) not in differences:
            lines.append(f"- {first} − {second}: needs runs of both")
            continue
        difference = differences[(first, second)]
        lines.append(
            f"- {first} − {second}: mean {difference.mean():+.4f}, median {np.median(difference):+.4f}, "
            f"{int((difference > 0).sum())} images better, {int((difference < 0).sum())} worse; "
            f"Wilcoxon p = {wilcoxon(difference).pvalue:.3g}"
        )
    return lines


def order_verdict(records: dict[tuple[str, int], dict], differences: dict[tuple[str, str], np.ndarray]) -> list[str]:
    """Whether the paper's order none < output < all holds beyond the seed spread and the paired tests."""
    ods = {loss: [records[key]["row"]["ODS"] for key in sorted(records) if key[0] == loss] for loss in LOSSES}
    if any(len(values) < 2 for values in ods.values()):
        return ["The paper's order none < output < all: needs at least 2 seeds of every loss."]
    mean = {loss: float(np.mean(values)) for loss, values in ods.items()}
    spread = seed_spread(records)
    order = " < ".join(sorted(mean, key=mean.get))
    tests = {pair: wilcoxon(d).pvalue for pair, d in differences.items()}
    ordered = mean["none"] < mean["output"] < mean["all"]
    resolved = ordered and all(mean[a] - mean[b] > 2 * spread and tests[(a, b)] < 0.05 for a, b in PAIRS)
    largest = max(mean.values()) - min(mean.values())
    verdict = (
        "holds beyond the seed spread"
        if resolved
        else "holds in the means but not beyond the seed spread"
        if ordered
        else "does not hold"
    )
    return [
        f"The paper's order none < output < all {verdict}: the ODS means order as {order}, "
        f"{largest:.4f} apart at most against a seed standard deviation of up to {spread:.4f}; "
        f"the smallest paired p is {min(tests.values()):.3g}."
    ]


CPU_INTRO = [
    "# Table 1 at CPU scale with seeds (BSDS500 test split, calibrated blur)",
    "",
    "Built by `python experiments/paper/table1_summary.py` from the rows in `experiments/results/eval/bsds500_table1/`",
    "(seed 0 of `none` and `all`: Table 2's rows `ours_none_lr3e-4` and `ours_all`). Mean ± standard deviation",
    "over the seeds; every run: `experiments/paper/table1_bsds_cpu.sh LOSS SEED` (30 minutes, one torch",
    "thread, two runs sharing the 2 cores).",
]


def render(table1: Path = TABLE1, table2: Path | None = TABLE2, training_file: Path = TRAINING) -> str:
    """The text of ``table1.md`` from the rows in ``table1`` (and Table 2's seed-0 rows)."""
    return text(load_records(table1, table2), load_training(training_file))


def text(records: dict[tuple[str, int], dict], training: dict[str, dict], intro: list[str] | None = None) -> str:
    """The text of ``table1.md`` for rows already loaded (:func:`load_records`).

    ``intro``: the title and paragraph above the table (default: the CPU-scale protocol's).
    """
    differences = paired_differences(records)
    lines = [
        *(CPU_INTRO if intro is None else intro),
        "",
        *table(records, training),
        "",
        "Per run:",
        "",
        *per_seed(records),
        "",
        "Paired over the test images (each image's best F, averaged over a loss's seeds):",
        "",
        *paired(differences),
        "",
        *order_verdict(records, differences),
    ]
    return "\n".join(lines) + "\n"


def collect_logs(logs: Path, row_files: list[Path] | None = None, training_file: Path = TRAINING) -> dict:
    """Steps, wall time and validation curve of the run behind each row (default: Table 1's), from its run folder."""
    training = load_training(training_file)
    for path in run_files(TABLE1, TABLE2).values() if row_files is None else row_files:
        name = json.loads(path.read_text())["row"]["name"]
        run = logs / name
        if not (run / "metrics.json").is_file():
            continue
        metrics = json.loads((run / "metrics.json").read_text())
        curve = []
        for csv_file in sorted(run.glob("csv/version_*/metrics.csv")):
            with csv_file.open() as handle:
                for row in csv.DictReader(handle):
                    if row.get("val/psnr"):
                        curve.append(
                            [int(row["step"]), round(float(row["val/psnr"]), 3), round(float(row["val/edge_f"]), 4)]
                        )
        training[name] = {
            "steps": int(metrics["global_step"]),
            "wall_time_s": round(metrics["wall_time_s"], 1),
            "val_curve_step_psnr_edge_f": curve,
        }
    with atomic_path(training_file) as tmp:
        tmp.write_text(json.dumps(dict(sorted(training.items())), indent=1) + "\n")
    return training


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--collect-logs", type=Path, help="run folders to copy steps and curves from first")
    args = parser.parse_args()
    if args.collect_logs is not None:
        collect_logs(args.collect_logs)
    text = render()
    print(text)
    with atomic_path(TABLE1 / "table1.md") as tmp:
        tmp.write_text(text)


if __name__ == "__main__":
    main()
