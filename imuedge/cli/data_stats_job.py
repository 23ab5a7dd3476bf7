"""The work of ``imuedge-data-stats``: how much blur an IMU preset makes and how wrong its estimated kernels are.

For ``num_traces`` draws of the simulator it reports the true kernel's extent (farthest point of
the image centre's trajectory from its shutter-open position, px) and path length (px), and the
kernel error: normalised cross-correlation (NCC) between the true and the estimated kernel, and
the distance between their centroids (px). Printed as a table; written as JSON and a PNG of
histograms under the run folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.progress import track
from rich.table import Table

from imuedge.geometry import imu_to_homographies, pinhole_intrinsics, project_points
from imuedge.imu.simulator import IMUConfig, simulate_trace
from imuedge.io import atomic_path
from imuedge.kernels import kernel_centroid, kernel_from_homographies, kernel_ncc

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CHUNK = 256


def measure(
    config: IMUConfig,
    error_level: float,
    num_traces: int,
    image_size,
    num_poses: int,
    kernel_size: int,
    measure_kernel_size: int,
    seed: int,
    progress: bool = True,
) -> dict[str, np.ndarray]:
    """Per-draw statistics (arrays of length ``num_traces``)."""
    height, width = image_size
    rng = np.random.default_rng(seed)
    draws = [simulate_trace(config, rng, error_level) for _ in range(num_traces)]
    centre = torch.tensor([[(width - 1) / 2, (height - 1) / 2]], dtype=torch.float64)
    out: dict[str, list] = {k: [] for k in ("extent_px", "length_px", "ncc", "centroid_error_px", "fits")}
    chunks = range(0, num_traces, CHUNK)
    for start in track(chunks, description="simulating") if progress else chunks:
        batch = draws[start : start + CHUNK]

        def stack(name: str, batch: list[dict] = batch) -> torch.Tensor:
            return torch.from_numpy(np.stack([d[name] for d in batch]))

        shift = stack("principal_shift") * torch.tensor([width, height], dtype=torch.float64)
        k = pinhole_intrinsics(config.focal, (height, width), dtype=torch.float64, principal_shift=shift)
        common = {"intrinsics": k, "depth": config.depth, "num_poses": num_poses}
        exact = imu_to_homographies(
            stack("timestamps"), stack("gyro"), stack("accel"), exposure=stack("exposure"), **common
        )
        measured = imu_to_homographies(
            stack("timestamps"),
            stack("gyro_measured"),
            stack("accel_measured"),
            exposure=stack("exposure_measured"),
            **common,
        )
        centres = centre.expand(len(batch), 2)
        path = project_points(exact, centres) - centres[:, None]
        out["extent_px"].append(path.norm(dim=-1).amax(1))
        out["length_px"].append((path[:, 1:] - path[:, :-1]).norm(dim=-1).sum(1))
        measured_path = project_points(measured, centres) - centres[:, None]
        reach = torch.maximum(path.abs().amax(dim=(1, 2)), measured_path.abs().amax(dim=(1, 2)))
        out["fits"].append(reach <= kernel_size // 2 - 1)
        # Kernel statistics of the draws the measuring support holds (NaN for the rest: a heavy
        # tail of long exposures can reach past any fixed support).
        measurable = reach <= measure_kernel_size // 2 - 1
        ncc = torch.full((len(batch),), float("nan"), dtype=torch.float64)
        centroid_error = ncc.clone()
        if bool(measurable.any()):
            true = kernel_from_homographies(exact[measurable], centres[measurable], measure_kernel_size)
            estimate = kernel_from_homographies(measured[measurable], centres[measurable], measure_kernel_size)
            ncc[measurable] = kernel_ncc(true, estimate).double()
            offset = kernel_centroid(true[:, 0]) - kernel_centroid(estimate[:, 0])
            centroid_error[measurable] = offset.norm(dim=1).double()
        out["ncc"].append(ncc)
        out["centroid_error_px"].append(centroid_error)
    result = {name: torch.cat(values).numpy() for name, values in out.items()}
    result["delay_s"] = np.array([float(d["delay"]) for d in draws])
    result["exposure_s"] = np.array([d["exposure"][1] for d in draws])
    return result


def summarise(stats: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Mean, std and percentiles of every quantity; ``*_in_support`` over the draws that fit the
    data set's ``kernel_size`` (the distribution its items have: it redraws the others)."""
    summary = {}
    fits = stats["fits"]
    columns = [
        (name, stats[name]) for name in ("extent_px", "length_px", "ncc", "centroid_error_px", "delay_s", "exposure_s")
    ]
    columns += [(f"{name}_in_support", stats[name][fits]) for name in ("extent_px", "ncc", "centroid_error_px")]
    for name, values in columns:
        v = values[np.isfinite(values)]
        if v.size == 0:
            continue
        summary[name] = {
            "mean": float(v.mean()),
            "std": float(v.std()),
            "p10": float(np.percentile(v, 10)),
            "median": float(np.median(v)),
            "p90": float(np.percentile(v, 90)),
            "max": float(v.max()),
        }
    summary["fits_kernel"] = {"fraction": float(fits.mean())}
    return summary


def run(cfg: DictConfig) -> Path:
    """Measure, print the table, write ``data_stats.{json,png}`` into ``cfg.output_dir``."""
    config = IMUConfig.from_dict(OmegaConf.to_container(cfg.imu, resolve=True))
    stats = measure(
        config,
        cfg.error_level,
        cfg.num_traces,
        tuple(cfg.image_size),
        cfg.num_poses,
        cfg.kernel_size,
        cfg.measure_kernel_size,
        cfg.seed,
    )
    summary = summarise(stats)
    table = Table(title=f"{cfg.num_traces} draws, error level {cfg.error_level}, image {tuple(cfg.image_size)}")
    for column in ("quantity", "mean", "p10", "median", "p90", "max"):
        table.add_column(column)
    for name, row in summary.items():
        if name == "fits_kernel":
            continue
        table.add_row(name, *(f"{row[k]:.4g}" for k in ("mean", "p10", "median", "p90", "max")))
    Console().print(table)
    print(f"draws that fit kernel_size={cfg.kernel_size}: {100 * summary['fits_kernel']['fraction']:.1f} %")
    output = Path(cfg.output_dir)
    record = {
        "imu": config.as_dict(),
        "error_level": cfg.error_level,
        "num_traces": cfg.num_traces,
        "image_size": list(cfg.image_size),
        "num_poses": cfg.num_poses,
        "summary": summary,
    }
    with atomic_path(output / "data_stats.json") as tmp:
        tmp.write_text(json.dumps(record, indent=2))
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    axes[0].hist(stats["extent_px"], bins=50, color="tab:blue")
    axes[0].set_xlabel("true kernel extent (px)")
    ncc = stats["ncc"][np.isfinite(stats["ncc"])]
    axes[1].hist(ncc, bins=50, range=(min(0.0, float(ncc.min())), 1.0), color="tab:orange")
    axes[1].set_xlabel("NCC(true, estimated kernel)")
    axes[2].hist(stats["centroid_error_px"][np.isfinite(stats["centroid_error_px"])], bins=50, color="tab:green")
    axes[2].set_xlabel("centroid error (px)")
    for ax in axes:
        ax.set_ylabel("draws")
    fig.suptitle(
        f"error level {cfg.error_level}: median extent {summary['extent_px']['median']:.1f} px, "
        f"median NCC {summary['ncc']['median']:.2f}"
    )
    fig.tight_layout()
    with atomic_path(output / "data_stats.png") as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    print(f"wrote {output / 'data_stats.json'} and {output / 'data_stats.png'}")
    return output
