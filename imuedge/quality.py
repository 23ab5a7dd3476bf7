"""PSNR: the one image-quality number of training logs, evaluation rows and the FDN loss."""

from __future__ import annotations

import torch


def psnr(estimate: torch.Tensor, target: torch.Tensor, clamp: bool = True) -> torch.Tensor:
    """Mean PSNR in dB of images in [0, 1], ``(B, ...)`` → scalar (one PSNR per batch item, averaged).

    The estimate is clamped to [0, 1] first unless ``clamp=False`` (a training loss, so every pixel
    keeps its gradient). The mean squared error is floored at 1e-10, so identical images give 100 dB.

    Examples:
        >>> round(psnr(torch.full((1, 1, 2, 2), 0.1), torch.zeros(1, 1, 2, 2)).item(), 4)
        20.0
    """
    estimate = estimate.clamp(0, 1) if clamp else estimate
    mse = (estimate - target).pow(2).flatten(1).mean(1).clamp_min(1e-10)
    return (10 * torch.log10(1 / mse)).mean()
