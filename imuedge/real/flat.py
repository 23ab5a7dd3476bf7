"""Flat regions: where the blurred frame holds no detail above its noise, a deconvolution only amplifies noise.

A motion blur removes the frequencies across its path; deconvolving lifts them back, with the
noise that is all a flat region (a whiteboard, a wall) has there, so such regions come out with
stripes along the blur (the banding at the left of the SHIELD frames). :func:`keep_flat` keeps the
blurred frame where its local texture (RMS grey gradient over a window) is within ``factor`` times
what its noise alone gives, and the deblurred frame where there is detail, blending between.
"""

from __future__ import annotations

import math

import torch
from kornia.filters import box_blur, spatial_gradient

from imuedge.real.calibration import luminance


def noise_sigma(grey: torch.Tensor) -> float:
    """Immerkær's (1996) noise estimate of a grey frame ``(1, 1, H, W)``: a Laplacian difference that
    cancels smooth content, mean magnitude × √(π/2) / 6."""
    mask = torch.tensor([[1.0, -2.0, 1.0], [-2.0, 4.0, -2.0], [1.0, -2.0, 1.0]], dtype=grey.dtype)
    response = torch.nn.functional.conv2d(grey, mask[None, None])
    return float(math.sqrt(math.pi / 2) / 6 * response.abs().mean())


def texture(grey: torch.Tensor, window: int) -> torch.Tensor:
    """RMS grey gradient of ``grey`` ``(1, 1, H, W)`` over a ``window``-px box around each pixel."""
    gradient = spatial_gradient(grey, mode="diff", order=1)  # (1, 1, 2, H, W), central differences / 2
    energy = gradient.square().sum(2)
    return box_blur(energy, (window, window), border_type="reflect").sqrt()


def keep_flat(deblurred: torch.Tensor, blurred: torch.Tensor, factor: float, window: int = 15) -> torch.Tensor:
    """``deblurred``, with ``blurred`` kept where its texture is within ``factor`` × its noise's (0: off).

    The weight of the deblurred frame is ``clip(texture / (factor · t_noise) − 1, 0, 1)``, with
    ``t_noise`` the texture that white noise of the frame's estimated level gives (σ/√2 per
    central difference, two directions: σ): 0 in flat regions, 1 wherever the texture is twice the
    threshold.

    Examples:
        >>> flat = torch.full((1, 3, 64, 64), 0.5) + 0.01 * torch.randn(1, 3, 64, 64)
        >>> flat[..., :, 32:] += torch.linspace(0, 4, 64)[None, None, :, None]  # detail on the right
        >>> deblurred = torch.zeros(1, 3, 64, 64)
        >>> kept = keep_flat(deblurred, flat, 2.0)
        >>> bool((kept[..., 20:44, :16] == flat[..., 20:44, :16]).all()), bool((kept[..., 20:44, 48:] == 0).all())
        (True, True)
    """
    if factor <= 0:
        return deblurred
    grey = luminance(blurred).to(torch.float64)
    threshold = factor * noise_sigma(grey)
    weight = (texture(grey, window) / max(threshold, 1e-12) - 1).clamp(0, 1).to(deblurred.dtype)
    return weight * deblurred + (1 - weight) * blurred
