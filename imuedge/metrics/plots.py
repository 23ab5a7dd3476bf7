"""Precision–recall figure of BSDS benchmark summaries (matplotlib, Agg backend)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from imuedge.io import atomic_path


def plot_pr_curves(
    summaries: Sequence,
    path: str | os.PathLike,
    labels: Sequence[str] | None = None,
    title: str = "BSDS boundary benchmark",
    legend_loc: str = "lower left",
) -> Path:
    """Draw the dataset PR curves of one or more summaries, with iso-F lines and the ODS points.

    Args:
        summaries: :class:`~imuedge.metrics.bsds.BenchmarkSummary` objects (one curve each).
        path: output image (PNG by its suffix), written atomically.
        labels: a legend name per summary (default ``"run 1"``, ...); ODS/OIS/AP are appended.
        title: figure title.
        legend_loc: where the legend goes (a matplotlib ``loc``); the upper right is empty on
            most benchmarks' curves.

    Returns:
        The written path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if len(summaries) == 0:
        raise ValueError("summaries must hold at least one summary")
    labels = list(labels) if labels is not None else [f"run {i + 1}" for i in range(len(summaries))]
    if len(labels) != len(summaries):
        raise ValueError(f"labels has {len(labels)} entries for {len(summaries)} summaries")
    fig, ax = plt.subplots(figsize=(5.5, 5.5), dpi=120)
    try:
        recall = np.linspace(0.01, 1.0, 200)
        for level in np.arange(0.1, 1.0, 0.1):
            precision = level * recall / (2 * recall - level)
            keep = (precision > 0) & (precision <= 1)
            ax.plot(recall[keep], precision[keep], color="0.85", linewidth=0.8, zorder=0)
            ax.annotate(f"{level:.1f}", (recall[keep][-1], precision[keep][-1]), fontsize=6, color="0.6")
        for summary, label in zip(summaries, labels, strict=True):
            keep = (summary.recall > 0) | (summary.precision > 0)
            (line,) = ax.plot(
                summary.recall[keep],
                summary.precision[keep],
                linewidth=1.6,
                label=f"{label}  ODS {summary.ods_f:.3f}  OIS {summary.ois_f:.3f}  AP {summary.ap:.3f}",
            )
            ax.plot(summary.ods_recall, summary.ods_precision, "o", color=line.get_color(), markersize=5)
        ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="Recall", ylabel="Precision", title=title)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(loc=legend_loc, fontsize=7)
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)
    return Path(path)
