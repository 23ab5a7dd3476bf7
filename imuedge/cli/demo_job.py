"""The work of ``imuedge-demo``: IMU trace → kernels → spatially varying blur, drawn as one PNG panel.

The README's picture: it needs no data (the scene is a procedural dead-leaves
scene, the embedded default data) and runs in seconds on a CPU.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib
import numpy as np
import torch
from omegaconf import DictConfig

from imuedge import (
    homography_blur,
    imu_to_homographies,
    kernel_blur,
    kernel_from_homographies,
    pinhole_intrinsics,
)
from imuedge.data.deadleaves import dead_leaves
from imuedge.geometry import project_points
from imuedge.imu.simulator import IMUConfig, simulate_trace
from imuedge.io import atomic_path

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)


def shake_trace(cfg: DictConfig, rng: np.random.Generator) -> dict[str, torch.Tensor]:
    """One exact IMU trace of the configured ``imu`` preset, drawn by the data set's own simulator.

    The preset's exposure range is fixed to ``cfg.exposure``, so the panel shows one known exposure.
    """
    exposure = float(cfg.exposure)
    config = dataclasses.replace(IMUConfig.from_dict(cfg.imu), exposure=(exposure, exposure))
    draw = simulate_trace(config, rng)
    as_tensor = lambda a: torch.as_tensor(a, dtype=torch.float32)[None]  # noqa: E731
    return {
        "timestamps": torch.as_tensor(draw["timestamps"], dtype=torch.float64)[None],
        "gyro": as_tensor(draw["gyro"]),
        "accel": as_tensor(draw["accel"]),
        "exposure": torch.as_tensor(draw["exposure"], dtype=torch.float64)[None],
    }


def run_demo(cfg: DictConfig) -> Path:
    """Simulate, render and blur as configured; write the panel to ``cfg.output`` and return its path."""
    rng = np.random.default_rng(cfg.seed)
    size = int(cfg.image_size)
    sharp = torch.from_numpy(dead_leaves(size, rng)[0])[None, None]
    trace = shake_trace(cfg, rng)
    intrinsics = pinhole_intrinsics(cfg.imu.focal, (size, size))
    homographies = imu_to_homographies(**trace, intrinsics=intrinsics, depth=cfg.imu.depth, num_poses=cfg.num_poses)
    blurred = homography_blur(sharp, homographies)

    ticks = np.linspace(size * 0.15, size * 0.85, 3)
    grid = torch.tensor([[x, y] for y in ticks for x in ticks], dtype=torch.float32)
    kernels = kernel_from_homographies(homographies.expand(9, -1, -1, -1), grid, kernel_size=cfg.kernel_size)
    centre_kernel = kernel_from_homographies(homographies, intrinsics[:, :2, 2], kernel_size=cfg.kernel_size)
    uniform = kernel_blur(sharp, centre_kernel)
    blur_px = (project_points(homographies, intrinsics[:, :2, 2]) - intrinsics[:, None, :2, 2]).norm(dim=-1).max()

    fig, axes = plt.subplots(2, 3, figsize=(13, 8.5))
    gray = {"cmap": "gray", "vmin": 0, "vmax": 1}
    axes[0, 0].imshow(sharp[0, 0].numpy(), **gray)
    axes[0, 0].set_title("sharp (shutter open)")
    axes[0, 1].imshow(blurred[0, 0].numpy(), **gray)
    axes[0, 1].set_title(f"blurred, eq. (1), {cfg.num_poses} poses")
    difference = axes[0, 2].imshow((blurred - uniform)[0, 0].abs().numpy(), cmap="magma")
    axes[0, 2].set_title("|eq. (1) − uniform blur by centre kernel|")
    fig.colorbar(difference, ax=axes[0, 2], fraction=0.046)
    times = trace["timestamps"][0].numpy()
    for axis, name in enumerate(("ω_x (pitch)", "ω_y (yaw)", "ω_z (roll)")):
        axes[1, 0].plot(times, trace["gyro"][0, :, axis].numpy(), label=name)
    axes[1, 0].axvspan(0, float(cfg.exposure), color="0.85", label="exposure")
    axes[1, 0].set_xlabel("time (s)")
    axes[1, 0].set_ylabel("rad/s")
    axes[1, 0].legend(fontsize=8)
    axes[1, 0].set_title("gyroscope trace (the data set's simulator)")
    # Show kernels cropped to the box that holds all of them, so their shapes are visible.
    mass = (kernels.sum(dim=(0, 1)) + centre_kernel[0, 0]) > 0
    rows, cols = mass.any(1).nonzero().flatten(), mass.any(0).nonzero().flatten()
    half = int(max(rows.max() - rows.min(), cols.max() - cols.min())) // 2 + 3
    r0, c0 = int(rows.min() + rows.max()) // 2, int(cols.min() + cols.max()) // 2
    crop = (..., slice(max(r0 - half, 0), r0 + half + 1), slice(max(c0 - half, 0), c0 + half + 1))
    axes[1, 1].imshow(centre_kernel[crop][0, 0].numpy(), cmap="inferno")
    axes[1, 1].set_title(f"centre kernel, cropped (blur {float(blur_px):.1f} px)")
    crops = kernels[crop][:, 0]
    k = crops.shape[-1]
    tiles = crops.reshape(3, 3, k, k).permute(0, 2, 1, 3).reshape(3 * k, 3 * k)
    axes[1, 2].imshow(tiles.numpy(), cmap="inferno")
    for line in range(1, 3):
        axes[1, 2].axhline(line * k - 0.5, color="0.4", lw=0.8)
        axes[1, 2].axvline(line * k - 0.5, color="0.4", lw=0.8)
    axes[1, 2].set_title("kernels at the 3 × 3 red marks")
    axes[0, 1].scatter(grid[:, 0].numpy(), grid[:, 1].numpy(), s=12, c="red", marker="+")
    for ax in (axes[0, 0], axes[0, 1], axes[0, 2], axes[1, 1], axes[1, 2]):
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    output = Path(cfg.output)
    with atomic_path(output) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return output
