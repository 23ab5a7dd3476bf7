"""Clipped light: where a frame's values stopped at the sensor's maximum, the blur model does not hold.

A pixel at 255 saw at least that much light, so a blurred highlight is wider and flatter than the
kernel makes it, and a deconvolution rings around it (the kernel's inverse applied to a blur that
is not the kernel's). :func:`keep_clipped` keeps the blurred frame near clipped pixels, feathered,
and the deconvolution's output elsewhere; ``clipped_reach`` (pixels at the working scale, 0: off)
says how near.
"""

from __future__ import annotations

import torch
from kornia.filters import gaussian_blur2d
from torch.nn import functional as F

#: An 8-bit value at or above this is taken as clipped (its light is unknown).
CLIPPED = 254.5 / 255


def clipped_mask(image: torch.Tensor, threshold: float = CLIPPED) -> torch.Tensor:
    """``(B, 1, H, W)`` float: 1 where any channel of ``image`` ``(B, C, H, W)`` is at or above ``threshold``."""
    return (image >= threshold).any(1, keepdim=True).to(image.dtype)


def keep_clipped(deblurred: torch.Tensor, blurred: torch.Tensor, reach: int) -> torch.Tensor:
    """``deblurred``, with ``blurred`` kept within ``reach`` pixels of its clipped pixels (a feathered blend).

    The weight of the blurred frame is 1 on the clipped pixels dilated by ``reach`` and falls off
    over about ``reach / 2`` beyond; ``reach=0`` returns ``deblurred`` unchanged.

    Examples:
        >>> blurred = torch.full((1, 3, 32, 32), 0.5)
        >>> blurred[..., 16, 16] = 1.0  # one clipped pixel
        >>> deblurred = torch.zeros(1, 3, 32, 32)
        >>> kept = keep_clipped(deblurred, blurred, 4)
        >>> float(kept[0, 0, 16, 18]), float(kept[0, 0, 2, 2])
        (0.5, 0.0)
    """
    if reach <= 0:
        return deblurred
    near = F.max_pool2d(clipped_mask(blurred), 2 * reach + 1, stride=1, padding=reach)
    sigma = max(reach / 4, 0.5)
    size = 2 * int(3 * sigma) + 1
    weight = torch.maximum(near, gaussian_blur2d(near, (size, size), (sigma, sigma), border_type="replicate"))
    return weight * blurred + (1 - weight) * deblurred
