"""The work of ``imuedge-eval`` (:mod:`imuedge.cli.evaluate`), imported only once its inputs are checked."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.evaluation import evaluate_method, load_summaries, make_method, result_row, write_row
from imuedge.io import atomic_path
from imuedge.metrics import plot_pr_curves
from imuedge.threads import apply_threads

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def build_dataset(cfg: DictConfig) -> SyntheticBlurDataset:
    """The test split exactly as training's DataModule builds it from the same ``data`` config."""
    dataset = instantiate(cfg.data, _convert_="all").dataset(cfg.split)
    if dataset.channels != 1:
        raise ValueError(f"imuedge-eval scores grey images: set data.channels=1, got {dataset.channels}")
    return dataset


def _example_panel(path: Path, examples: dict, name: str, threshold: float) -> None:
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.8))
    panels = [
        ("input (blurred)", examples["blurred"]),
        (f"output: {name}", examples["estimate"]),
        (f"{name}: edges ≥ ODS threshold {threshold:.2f}", examples["edges"] >= threshold),
        ("ground truth (annotator 1)", examples["truth"]),
    ]
    for ax, (title, image) in zip(axes, panels, strict=True):
        ax.imshow(np.asarray(image, dtype=np.float32), cmap="gray", vmin=0, vmax=1)
        ax.set_title(title, fontsize=9)
        ax.set_axis_off()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)


def run(cfg: DictConfig) -> dict:
    apply_threads(cfg.get("threads", "auto"))
    dataset = build_dataset(cfg)
    options = OmegaConf.to_container(cfg.options, resolve=True).get(cfg.method, {})
    overrides = (
        OmegaConf.to_container(cfg.checkpoint_overrides, resolve=True) if cfg.get("checkpoint_overrides") else {}
    )
    method = make_method(cfg.method, options, cfg.checkpoint, overrides)
    summary, extra = evaluate_method(
        dataset,
        method,
        cfg.limit,
        cfg.nthresh,
        cfg.workers,
        OmegaConf.to_container(cfg.align),
        cfg.get("edge_scale"),
        threads=cfg.get("threads", "auto"),
        edge_sigma=cfg.get("edge_sigma", 1.0),
        edge_kernel_size=cfg.get("edge_kernel_size"),
    )
    row = result_row(cfg.name, cfg.method, dataset, summary, extra, checkpoint_overrides=overrides)
    results = Path(cfg.results_dir)
    write_row(results, row, summary)
    summaries, names = load_summaries(results)
    plot_pr_curves(
        summaries, results / "pr_curves.png", labels=names, title=f"{dataset.source}, error level {dataset.error_level}"
    )
    _example_panel(results / f"{cfg.name}_example.png", extra["examples"], cfg.name, summary.ods_threshold)
    print(" ".join(f"{k}={v}" for k, v in row.items()))
    print(f"wrote {results / 'results.md'}, {results / 'pr_curves.png'}")
    return row
