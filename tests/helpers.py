"""Small builders shared by the tests."""

from __future__ import annotations

import math

import lightning as L
import numpy as np
import torch
from kornia.filters import gaussian_blur2d

#: imuedge-train overrides for a run of seconds: tiny dead-leaves scenes, 2 stages, one epoch.
TINY_TRAIN = [
    "data.image_size=48",
    "data.kernel_size=33",
    "imu=handshake_mild",  # the calibrated shake needs kernel_size 129
    "data.lengths={train: 8, val: 4, test: 4}",
    "data.batch_size=4",
    "data.eval_batch_size=4",
    "+model.overrides.num_iters=2",
    "trainer.max_epochs=1",
    "~callbacks.progress",
    "+trainer.enable_progress_bar=false",
]


def tolerance(dtype: torch.dtype) -> float:
    """Absolute tolerance for values of order one."""
    return 1e-4 if dtype == torch.float32 else 1e-9


def textured_image(size: int = 128, seed: int = 0, dtype=torch.float32, device="cpu") -> torch.Tensor:
    """A ``(1, 1, size, size)`` image in [0, 1]: smooth noise plus hard-edged discs and bars."""
    gen = torch.Generator().manual_seed(seed)
    noise = torch.rand(1, 1, size, size, generator=gen, dtype=torch.float64)
    image = gaussian_blur2d(noise, (9, 9), (2.0, 2.0))
    image = (image - image.min()) / (image.max() - image.min())
    yy, xx = torch.meshgrid(torch.arange(size), torch.arange(size), indexing="ij")
    for _ in range(6):
        cx, cy, radius = (torch.rand(3, generator=gen) * torch.tensor([size, size, size / 6])).tolist()
        image[0, 0][(xx - cx) ** 2 + (yy - cy) ** 2 < (radius + 3) ** 2] = torch.rand(1, generator=gen).item()
    image[0, 0, :, size // 3 : size // 3 + 4] = 1.0
    image[0, 0, size // 2 : size // 2 + 3, :] = 0.0
    return image.to(dtype=dtype, device=device)


def yaw_length(focal: float, rate: float, duration: float) -> float:
    """Kernel length in pixels of a constant yaw at the principal point."""
    return focal * math.tan(rate * duration)


def quiet_trainer(root, **overrides) -> L.Trainer:
    """A CPU Lightning ``Trainer`` without logger, checkpoints, progress bar or summary, under ``root``."""
    settings = {
        "accelerator": "cpu",
        "logger": False,
        "enable_checkpointing": False,
        "enable_progress_bar": False,
        "enable_model_summary": False,
        "default_root_dir": root,
    }
    return L.Trainer(**{**settings, **overrides})


def lens_spots(k, size: tuple[int, int], xd, yd) -> torch.Tensor:
    """Gaussian spots (σ 1.2 px) at the distorted normalised points ``(xd, yd)`` through intrinsics
    ``k``: a frame as a lens would show them, RGB ``(1, 3, H, W)`` float64."""
    grid_y, grid_x = np.mgrid[0 : size[0], 0 : size[1]]
    frame = np.zeros(size)
    for x, y in zip(k[0, 0] * xd + k[0, 2], k[1, 1] * yd + k[1, 2], strict=True):
        frame += np.exp(-((grid_x - x) ** 2 + (grid_y - y) ** 2) / (2 * 1.2**2))
    return torch.from_numpy(frame)[None, None].expand(1, 3, -1, -1)


def spot_centroids(flat: np.ndarray, expected: np.ndarray, reach: int = 4) -> np.ndarray:
    """The intensity centroid of ``flat`` within ``reach`` px of each expected ``(x, y)``, ``(N, 2)``."""
    grid_y, grid_x = np.mgrid[0 : flat.shape[0], 0 : flat.shape[1]]
    centroids = []
    for x, y in expected:
        window = (np.abs(grid_x - x) <= reach) & (np.abs(grid_y - y) <= reach)
        weights = flat[window]
        centroids.append(
            [(grid_x[window] * weights).sum() / weights.sum(), (grid_y[window] * weights).sum() / weights.sum()]
        )
    return np.array(centroids)
