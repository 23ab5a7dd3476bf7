"""The paper's experiments at CPU scale on one page: Tables 1–2, Figs. 4, 6, 7, learning curves.

    python experiments/paper/paper_suite.py

Rebuilds ``docs/paper-suite.md`` and its figures (``experiments/results/paper_suite/*.png``) from
the committed result files only (no training, no evaluation); ``tests/test_results_tables.py``
checks that the page is rebuilt byte for byte. A part whose result files do not exist yet says so
and gives the command that makes them. Where each number comes from:

* Table 2 and Fig. 6: ``experiments/results/eval/bsds500_calibrated/*.json``
  (``experiments/paper/table2_bsds_cpu.sh``; every row's command: ``experiments/paper/table2_from_grid.py``).
* Table 1 and the learning curves: ``experiments/results/eval/bsds500_table1/`` (``t1_*.json`` by
  ``experiments/paper/table1_bsds_cpu.sh``; steps and curves in ``paper_suite/training_runs.json`` by
  ``--collect-logs`` below).
* Fig. 4: ``experiments/results/eval/bsds500_stages/stages_n<N>.json`` (``experiments/paper/fig4_stages.sh``).
* Fig. 7: ``experiments/results/eval/bsds500_calibrated_level<2|3>/`` (``experiments/paper/fig7_robustness.sh``).
* Commits and notes per part: ``experiments/results/paper_suite/provenance.yaml``.

``--collect-logs DIR`` first records the steps, wall time and validation curve of every Table 1
and Fig. 4 run from its run folder ``DIR/<name>`` (not committed) in ``training_runs.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
import numpy as np
import yaml
from delay import delay_summary
from paper import table1_summary, table2_summary
from tools.result_files import committed

from imuedge.evaluation import summary_from_dict
from imuedge.io import atomic_path, markdown_table

ROOT = Path(__file__).resolve().parents[2]
EVAL = ROOT / "experiments" / "results" / "eval"
SUITE = ROOT / "experiments" / "results" / "paper_suite"
PAGE = ROOT / "docs" / "paper-suite.md"
#: Table 2's methods in Fig. 7 (row file → label); sharp is the same at every level.
FIG7_ROWS = {
    "blurred": "blurred",
    "wiener": "Wiener",
    "hl": "HL",
    "deblurgan_v2": "DeblurGAN-v2",
    "fdn": "FDN",
    "ircnn": "IRCNN",
    "ours_none_lr3e-4": "ours, loss=none",
    "ours_all": "ours, loss=all",
}
FIG4_VALUES = (2, 3, 4, 6)  # the paper: 2…6
FIG6_LABELS = {"sharp": "sharp", **FIG7_ROWS, "ours_none": "ours, shipped small"}
LABELS = {**FIG7_ROWS, "ours_none_lr3e-4": "ours (loss=none)", "ours_all": "ours (loss=all)"}
#: Table 2's two best learned rows rerun on 2026-12-20 with issue 24's faster code (twice the steps in 30 min).
RERUN = "bsds500_calibrated_2026-12-20"
RERUN_ROWS = ("ours_none_lr3e-4_12-20", "fdn_12-20")


def _rows(folder: Path) -> dict[str, dict]:
    if not folder.is_dir():
        return {}
    files = [p for p in sorted(folder.glob("*.json")) if not p.name.startswith(".")]
    return {p.stem: json.loads(p.read_text()) for p in committed(files)}


def _provenance() -> dict:
    path = SUITE / "provenance.yaml"
    return yaml.safe_load(path.read_text()) if path.is_file() else {}


def _figure(name: str) -> str:
    # Docs pages link committed figures by their repository path (docs/hooks/result_figures.py serves them).
    return f"experiments/results/paper_suite/{name}"


def _provenance_line(provenance: dict, part: str) -> list[str]:
    entry = provenance.get(part)
    if not entry:
        return []
    return [f"Commit{'s' if ',' in str(entry['commit']) else ''} {entry['commit']}; {entry['note']}", ""]


# --- figures -------------------------------------------------------------------------------------


def fig6(table2: dict[str, dict], path: Path) -> None:
    from imuedge.metrics.plots import plot_pr_curves

    names = [name for name, _, _ in table2_summary.ROWS if name in table2]
    labels = [FIG6_LABELS.get(name, name) for name in names]
    summaries = [summary_from_dict(table2[name]["summary"]) for name in names]
    plot_pr_curves(
        summaries, path, labels, title="Fig. 6 at CPU scale: BSDS500 test, calibrated blur", legend_loc="upper right"
    )


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def learning_curves(training: dict[str, dict], path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), dpi=110)
    try:
        for name, run in sorted(training.items()):
            curve = np.array(run["val_curve_step_psnr_edge_f"])
            if curve.size == 0:
                continue
            style = "-" if "all" in name else "--" if "none" in name else ":"
            axes[0].plot(curve[:, 0], curve[:, 1], style, marker="o", markersize=3, label=name)
            axes[1].plot(curve[:, 0], curve[:, 2], style, marker="o", markersize=3, label=name)
        axes[0].set(xlabel="training step", ylabel="PSNR (dB), 8 val images", title="validation PSNR")
        axes[1].set(xlabel="training step", ylabel="edge F (Canny, 8 val images)", title="validation edge F")
        for ax in axes:
            ax.grid(alpha=0.3)
        axes[1].legend(fontsize=6, loc="best")
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)


def fig4(stages: dict[int, dict], path: Path, spread: float | None = None) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.5, 3.4), dpi=110)
    try:
        values = sorted(stages)
        ods = [stages[n]["row"]["ODS"] for n in values]
        if spread is None:
            ax.plot(values, ods, "o-", label="ODS")
        else:  # one seed per N: Table 1's seed spread shows what a difference must exceed
            ax.errorbar(values, ods, yerr=spread, fmt="o-", capsize=3, label="ODS (± Table 1 seed std)")
        ax.plot(values, [stages[n]["row"]["OIS"] for n in values], "s--", label="OIS")
        ax.set(xlabel="stages N", ylabel="F", title="Fig. 4 at CPU scale: ours against N")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)


def fig7(levels: dict[int, dict[str, dict]], path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4), dpi=110)
    try:
        for name, label in FIG7_ROWS.items():
            points = [(level, rows[name]["row"]["ODS"]) for level, rows in sorted(levels.items()) if name in rows]
            if points:
                ax.plot(*zip(*points, strict=True), "o-", label=label)
        ax.set(
            xlabel="error level (× delay, noise, exposure)",
            ylabel="ODS",
            xticks=sorted(levels),
            title="Fig. 7 at CPU scale: robustness",
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)


# --- the page ------------------------------------------------------------------------------------


def _table2_part(table2: dict[str, dict], provenance: dict) -> list[str]:
    if "sharp" not in table2 or "blurred" not in table2:
        return [
            "Not measured yet: `experiments/paper/table2_bsds_cpu.sh` "
            "(commands: `experiments/paper/table2_from_grid.py`).",
            "",
        ]
    body = table2_summary.text(table2).splitlines()[4:]  # without its title
    seconds = [
        f"{name} {table2[name]['row']['seconds'] / 60:.0f}" for name, _, _ in table2_summary.ROWS if name in table2
    ]
    return [
        "Every learned row: 30 minutes of training (`trainer.max_time`, one torch thread, two runs",
        "sharing the 2 cores), the learning rate chosen on the validation split from {1e-4, 3e-4, 1e-3}",
        "with 10-minute runs (`experiments/results/lr_grid/bsds500_val/`), then `imuedge-eval` on the 200",
        "BSDS500 test images. Commands: `python experiments/paper/table2_from_grid.py` prints each row's;",
        "rebuild the table with `python experiments/paper/table2_summary.py`. Scoring minutes per row: "
        + ", ".join(seconds)
        + ".",
        "",
        *_provenance_line(provenance, "table2"),
        *body,
        "",
    ]


def _recovered_part() -> list[str]:
    # Issue 22: the same test images, with the kernel each row's information allows.
    records = delay_summary.load()
    if ("bsds500_calibrated", "sharp") not in records:
        return ["Needs Table 2's rows.", ""]
    return [
        "The paper's error model delays the measured IMU window by t_d ~ N(30, 10²) ms; the table above",
        "hands every non-blind method that window's kernel. `imuedge.delay.estimate_delay` recovers the",
        "delay from each blurred image ([the camera–IMU delay](delay.md)); the rows below use it, beside",
        "labelled oracles. Built by `python experiments/delay/delay_summary.py`; the estimated-kernel rows are the",
        "table above.",
        "",
        *delay_summary.table(records),
        "",
        *delay_summary.verdicts(records),
        "",
    ]


def _table1_training(table1: dict, training: dict[str, dict]) -> dict[str, dict]:
    """The training records of Table 1's runs (the record file also holds Fig. 4's, on another budget)."""
    names = {record["row"]["name"] for record in table1.values()}
    return {name: run for name, run in training.items() if name in names}


def _table1_part(table1: dict, training: dict, provenance: dict) -> list[str]:
    text = table1_summary.text(table1, training).splitlines()[2:]
    lines = [*_provenance_line(provenance, "table1"), *text, ""]
    if _table1_training(table1, training):
        lines += [
            "Learning curves of these runs (the in-training check: 8 validation images every 200 steps,",
            "a fixed-threshold Canny F, not the benchmark):",
            "",
            f"![learning curves]({_figure('learning_curves.png')})",
            "",
        ]
    return lines


def _fig4_part(stages: dict[int, dict], training: dict, provenance: dict, spread: float | None) -> list[str]:
    paper = [
        "The paper (its Fig. 4) plots the final stage's cross-entropy on its test set for N = 2…6: the",
        "gain becomes marginal past N = 4, so it uses N = 4 (our `TLSDeblur` default).",
    ]
    if len(stages) < 2:
        return [
            *paper,
            "",
            "Not measured yet: `experiments/paper/fig4_stages.sh N` for N in "
            + ", ".join(str(n) for n in FIG4_VALUES)
            + " (ours, `loss=all`, the Table 2 recipe with",
            "N stages, 10-minute budget each, scored on the test split), then this script.",
            "",
        ]
    values = sorted(stages)
    ods = {n: stages[n]["row"]["ODS"] for n in values}
    rows = []
    for n in values:
        run = training.get(stages[n]["row"]["name"], {})
        rows.append(
            [
                str(n),
                f"{ods[n]:.4f}",
                f"{stages[n]['row']['OIS']:.4f}",
                f"{stages[n]['row']['AP']:.4f}",
                str(stages[n]["row"]["PSNR"]),
                str(run.get("steps", "")),
                f"{stages[n]['row']['seconds'] / 60:.0f}",
            ]
        )
    best = max(values, key=ods.get)
    findings = [f"Best N here: {best} (ODS {ods[best]:.4f})."]
    if 4 in ods and max(values) > 4:
        findings.append(
            f"From N = 4 to N = {max(values)}: {ods[max(values)] - ods[4]:+.4f} ODS"
            + (f"; from N = {min(values)} to N = 4: {ods[4] - ods[min(values)]:+.4f}." if min(values) < 4 else ".")
        )
    if spread is not None:
        spread_text = (
            f"Yardstick: the seed standard deviation of ODS in Table 1 is up to {spread:.4f} "
            "(30-minute runs), so differences below about twice that are not resolved."
        )
        findings.append(spread_text)
    return [
        *paper,
        "",
        "Here: ODS on the 200 BSDS500 test images, every N trained with `experiments/paper/fig4_stages.sh N` "
        "for the same 10 minutes (one torch thread, two runs sharing the 2 cores), so a larger N takes "
        "fewer steps; one seed per N.",
        "",
        *_provenance_line(provenance, "fig4"),
        *markdown_table(["N", "ODS", "OIS", "AP", "PSNR (dB)", "steps in 10 min", "scoring min"], rows),
        "",
        " ".join(findings),
        "",
        f"![Fig. 4]({_figure('fig4_stages.png')})",
        "",
    ]


def _fig7_ods(levels: dict[int, dict[str, dict]]) -> dict[str, dict[int, float]]:
    """Method → level → ODS, for the Fig. 7 methods scored at level 1 (the reference of every drop)."""
    ods = {}
    for name in FIG7_ROWS:
        values = {level: rows[name]["row"]["ODS"] for level, rows in levels.items() if name in rows}
        if 1 in values:
            ods[name] = values
    return ods


def _fig7_part(levels: dict[int, dict[str, dict]], provenance: dict) -> list[str]:
    paper = [
        "The paper (its Fig. 7) re-makes its test images with the sensor errors and the exposure × 2 and",
        '× 3 and finds that its method\'s accuracy "decreases less as the error level increases".',
    ]
    if len(levels) < 2:
        return [
            *paper,
            "",
            "Not measured yet: `experiments/paper/fig7_robustness.sh LEVEL` for LEVEL 2 and 3 (every Table 2",
            "method, the same checkpoints, test images made with the delay, the noise and the exposure ×",
            "LEVEL and a 257-pixel kernel support), then this script.",
            "",
        ]
    rows, ods = [], _fig7_ods(levels)
    drops = [level for level in sorted(levels) if level > 1]
    for name, values in ods.items():
        cells = [FIG7_ROWS[name]] + [f"{values[level]:.4f}" if level in values else "" for level in sorted(levels)]
        cells += [f"{values[level] - values[1]:+.4f}" if level in values else "" for level in drops]
        rows.append(cells)
    header = ["method"] + [f"ODS ×{level}" for level in sorted(levels)] + [f"drop ×{level}" for level in drops]
    findings = []
    for level in drops:
        scored = {name: values for name, values in ods.items() if level in values}
        if len(scored) < len(ods):
            findings.append(f"×{level}: {len(ods) - len(scored)} of {len(ods)} methods not scored yet.")
            continue
        top = max(scored, key=lambda name: scored[name][level])
        deblurred = [name for name in scored if name != "blurred"]
        least = max(deblurred, key=lambda name: scored[name][level] - scored[name][1])
        leader = (
            f"the blurred input itself ({scored[top][level]:.4f})"
            if top == "blurred"
            else f"{FIG7_ROWS[top]} ({scored[top][level]:.4f}, blurred {scored['blurred'][level]:.4f})"
        )
        findings.append(
            f"×{level}: highest ODS {leader}; smallest drop among the deblurring methods "
            f"{FIG7_ROWS[least]} ({scored[least][level] - scored[least][1]:+.4f})."
        )
    minutes = [
        f"×{level}: "
        + ", ".join(
            f"{name} {levels[level][name]['row']['seconds'] / 60:.0f}" for name in FIG7_ROWS if name in levels[level]
        )
        for level in drops
    ]
    sharp = (
        f"; the sharp images, {levels[1]['sharp']['row']['ODS']:.4f} ODS, do not depend on the level"
        if "sharp" in levels.get(1, {})
        else ""
    )
    return [
        *paper,
        "",
        "Here: every Table 2 method with the same checkpoints, on the 200 BSDS500 test images made at "
        "each level, kernels on a 257-pixel support (`experiments/paper/fig7_robustness.sh LEVEL`; level 1 is "
        "Table 2"
        + sharp
        + "). Scoring minutes per row (the first row of a level also made its test images), "
        + "; ".join(minutes)
        + ".",
        "",
        *_provenance_line(provenance, "fig7"),
        *markdown_table(header, rows),
        "",
        *[f"- {line}" for line in findings],
        "",
        "What the levels do to the kernel ([Results](results.md) §1, `imuedge-data-stats`): the estimated",
        "kernel's median NCC with the true one falls from 0.12 (×1) to 0.08 (×2) and 0.07 (×3) and its",
        "centroid error grows from 6 to 13 and 18 px, while every learned row was trained at ×1 only (as in",
        "the paper).",
        "",
        f"![Fig. 7]({_figure('fig7_robustness.png')})",
        "",
    ]


def _fig5_part() -> list[str]:
    lines = [
        "`python experiments/paper/fig5_panels.py`: the first three dead-leaves test images (128², the",
        "calibrated `handshake` blur, estimated kernels) through every Table 2 method, each estimate",
        "above its edge map (Canny NMS magnitude, the benchmark's input; dark = strong); the models",
        "are Table 2's, trained on BSDS500 patches. `--source bsds500` makes the same figure of",
        "BSDS500 test images in `outputs/` (research licence: never committed).",
        "",
    ]
    if (SUITE / "fig5_deadleaves.png").is_file():
        lines += [f"![Fig. 5]({_figure('fig5_deadleaves.png')})", ""]
    else:
        lines += ["Not made yet.", ""]
    return lines


def _inputs() -> tuple[dict, dict, dict, dict, dict, dict]:
    """Every committed row the page reads: Table 2, Table 1, the training records, Fig. 4, Fig. 7, the rerun."""
    table2 = _rows(EVAL / "bsds500_calibrated")
    table1 = table1_summary.load_records()
    training = table1_summary.load_training()
    stages = {
        int(name[len("stages_n") :]): row
        for name, row in _rows(EVAL / "bsds500_stages").items()
        if name.startswith("stages_n")
    }
    levels = {1: table2} if table2 else {}
    for level in (2, 3):
        rows = _rows(EVAL / f"bsds500_calibrated_level{level}")
        if rows:
            levels[level] = rows
    return table2, table1, training, stages, levels, _rows(EVAL / RERUN)


def render(inputs: tuple | None = None) -> str:
    """The text of ``docs/paper-suite.md`` (``inputs``: what :func:`_inputs` read, read here if not given)."""
    table2, table1, training, stages, levels, rerun = inputs or _inputs()
    provenance = _provenance()
    lines = [
        "# The paper's experiments at CPU scale",
        "",
        "<!-- Generated by `python experiments/paper/paper_suite.py` from the committed result files; do not edit. -->",
        "",
        "Every table and figure of the paper's experiments section, made by this project's own commands",
        "on this project's 2-core CPU machine, beside the paper's numbers. The paper trains for ~1.2 M",
        "steps on a GPU; here every learned method gets 30 minutes (~750–4,700 steps), so the rows say",
        "what a CPU budget buys, not what the paper's schedule would. Rebuild this page and its figures",
        "(no training) with `python experiments/paper/paper_suite.py`; the paper-scale versions of the same",
        "runs are `imuedge-train experiment=paper_table1` (3 losses × 3 seeds; scored and tabled by",
        "`python experiments/paper/score_table1_multirun.py <multirun folder>`) and `experiment=paper_stages`",
        "(N = 1…6), SLURM arrays of one-GPU jobs, not run here.",
        "",
        "## What is reproduced and what is not",
        "",
        *_verdict(table2),
        *_rerun_verdict(rerun),
        *_suite_verdict(stages, levels),
        "",
        "## Table 2: every method (BSDS500 test split)",
        "",
        *_table2_part(table2, provenance),
        "## Table 2 with the delay recovered from the image",
        "",
        *_recovered_part(),
        "## Fig. 6: precision–recall curves of Table 2",
        "",
        *([f"![Fig. 6]({_figure('fig6_pr_curves.png')})", ""] if table2 else ["Needs Table 2's rows.", ""]),
        "## Table 1: the loss ablation, with seeds",
        "",
        *_table1_part(table1, training, provenance),
        "## Fig. 4: the number of stages",
        "",
        *_fig4_part(stages, training, provenance, table1_summary.seed_spread(table1)),
        "## Fig. 7: robustness to sensor error",
        "",
        *_fig7_part(levels, provenance),
        "## Fig. 5: visual comparison",
        "",
        *_fig5_part(),
    ]
    return "\n".join(lines).rstrip("\n") + "\n"


def _verdict(table2: dict[str, dict]) -> list[str]:
    if not {"sharp", "blurred", "ours_all", "ours_none_lr3e-4"} <= set(table2):
        return ["Table 2 is not complete yet."]
    sharp, blurred = table2["sharp"]["row"]["ODS"], table2["blurred"]["row"]["ODS"]
    learned = {
        name: table2[name]["row"]["ODS"]
        for name in ("deblurgan_v2", "fdn", "ircnn", "ours_none_lr3e-4", "ours_all")
        if name in table2
    }
    best = max(learned, key=learned.get)
    gap = lambda name: 100 * (table2[name]["row"]["ODS"] - blurred) / (sharp - blurred)  # noqa: E731
    below = [name for name in learned if learned[name] < blurred]
    ours_best = best.startswith("ours")
    return [
        f"* **{'Held' if ours_best else 'Not held'}:** the best learned row is {LABELS.get(best, best)} "
        f"(ODS {learned[best]:.4f}, "
        f"{gap(best):.0f} % of the sharp − blurred gap of {sharp - blurred:.3f}; the paper's ours closes 94 %)"
        + (", ahead of FDN, IRCNN and DeblurGAN-v2 as in the paper." if ours_best else "; in the paper it is ours."),
        f"* **Not held at this scale:** the paper's edge loss does not beat the image loss "
        f"(`loss=all` {table2['ours_all']['row']['ODS']:.4f} vs `loss=none` "
        f"{table2['ours_none_lr3e-4']['row']['ODS']:.4f}; Table 1 below gives the seed spread and the paired "
        "test); no row closes half the gap; "
        + (
            ", ".join(LABELS.get(n, n) for n in below) + " score below the blurred input"
            if below
            else "every learned row beats the blurred input"
        )
        + " (the paper has every method above it).",
        "* **Why, as far as measured** ([Results](results.md) §2, validation split): the kernel error and the "
        "short training both limit it. A plain deconvolution with the *true* kernel closes 74 % of the gap, "
        "yet our network trained 300 steps *with* the true kernel closes only 41 %, and with the estimated "
        "kernel 38 %; 30 CPU minutes are ~0.1 % of the paper's ~1.2 M steps.",
    ]


def _rerun_verdict(rerun: dict[str, dict]) -> list[str]:
    # Seed 0 is RERUN_ROWS' name, other seeds add "_s<seed>".
    scores = {
        prefix: [row["row"]["ODS"] for name, row in rerun.items() if name == prefix or name.startswith(prefix + "_s")]
        for prefix in RERUN_ROWS
    }
    if not all(scores.values()):
        return []
    ours, fdn = (sum(scores[prefix]) / len(scores[prefix]) for prefix in RERUN_ROWS)
    seeds = min(len(values) for values in scores.values())
    order = "ours ahead" if ours > fdn else "FDN level or ahead"
    return [
        f"* **Rerun with twice the steps** (2026-12-20: the same 30 minutes with the faster code of issue 24, "
        f"`experiments/results/eval/{RERUN}/`): mean ODS over {seeds} seed(s) ours (loss=none) {ours:.4f}, "
        f"FDN {fdn:.4f}, {order} by {abs(ours - fdn):.4f}; Table 1 gives ours' seed spread."
    ]


def _suite_verdict(stages: dict[int, dict], levels: dict[int, dict[str, dict]]) -> list[str]:
    """One line each on Fig. 4 and Fig. 7 against the paper's claims (nothing before their rows exist)."""
    lines = []
    if len(stages) >= 2:
        ods = {n: stages[n]["row"]["ODS"] for n in stages}
        best = max(ods, key=ods.get)
        lines.append(
            f"* **Fig. 4:** under one 10-minute budget the best N is {best} (ODS {ods[best]:.4f}; "
            + ", ".join(f"N = {n}: {ods[n]:.4f}" for n in sorted(ods) if n != best)
            + "); the paper finds gains marginal past N = 4 after full training."
        )
    top = max(levels, default=1)
    rows = levels.get(top, {})
    if top > 1 and "blurred" in rows:
        above = [
            FIG7_ROWS[name]
            for name in FIG7_ROWS
            if name in rows and name != "blurred" and rows[name]["row"]["ODS"] > rows["blurred"]["row"]["ODS"]
        ]
        drops = {name: values[top] - values[1] for name, values in _fig7_ods(levels).items() if top in values}
        ours = [name for name in ("ours_none_lr3e-4", "ours_all") if name in drops]
        others = [drops[name] for name in drops if name not in ours and name != "blurred"]
        held = bool(ours) and bool(others) and min(drops[name] for name in ours) > max(others)
        lines.append(
            f"* **Fig. 7, {'held' if held else 'not held'}:** at ×{top} "
            + (", ".join(above) + " still beat" if above else "no method beats")
            + f" the blurred input ({rows['blurred']['row']['ODS']:.4f}); ours drops "
            + " and ".join(f"{drops[name]:+.4f}" for name in ours)
            + f" from ×1 against the blurred input's {drops['blurred']:+.4f} (the paper: ours drops least)."
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--collect-logs", type=Path, help="run folders to copy Table 1's and Fig. 4's steps from first")
    args = parser.parse_args()
    if args.collect_logs is not None:
        rows = list(table1_summary.run_files(table1_summary.TABLE1, table1_summary.TABLE2).values())
        rows += committed(sorted((EVAL / "bsds500_stages").glob("stages_n*.json")))
        table1_summary.collect_logs(args.collect_logs, rows)
    inputs = _inputs()
    table2, table1, training, stages, levels, _ = inputs
    SUITE.mkdir(parents=True, exist_ok=True)
    if table2:
        fig6(table2, SUITE / "fig6_pr_curves.png")
    if _table1_training(table1, training):
        learning_curves(_table1_training(table1, training), SUITE / "learning_curves.png")
    if len(stages) >= 2:
        fig4(stages, SUITE / "fig4_stages.png", table1_summary.seed_spread(table1))
    if len(levels) >= 2:
        fig7(levels, SUITE / "fig7_robustness.png")
    text = render(inputs)
    with atomic_path(PAGE) as tmp:
        tmp.write_text(text)
    print(f"wrote {PAGE.relative_to(ROOT)} and the figures in {SUITE.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
