"""The transfer curve of stored frames: deblur in linear light, write encoded values (``response``).

A camera blurs irradiance, so the blur of eq. (1) is linear in light, while a JPEG or video frame
holds gamma-encoded values (sRGB for phones). Deconvolving the encoded values inverts the wrong
model: a bright edge blurred in light is not the encoded edge blurred, and what is left shows as
residual blur and ringing beside highlights. :func:`decode` undoes the curve before deblurring and
:func:`encode` applies it again to the output. ``response`` is ``"srgb"`` (the IEC 61966-2-1 curve,
Kornia's), ``"linear"`` (frames already linear: nothing to undo; ``imuedge-deblur``'s default, as
measured on the real captures' twins: :data:`imuedge.real.settings.DEBLUR_SETTINGS`) or a number, a
pure gamma (``value = light ** (1 / gamma)``).
"""

from __future__ import annotations

import torch
from kornia.color import linear_rgb_to_rgb, rgb_to_linear_rgb

from imuedge.real.settings import check_deblur_settings


def decode(image: torch.Tensor, response: str | float) -> torch.Tensor:
    """Encoded values in [0, 1] → linear light in [0, 1]; ``(B, 3, H, W)`` RGB for ``srgb``, any ``C`` else."""
    check_deblur_settings({"response": response}, "response")
    if response == "linear":
        return image
    image = image.clamp(0, 1)
    return rgb_to_linear_rgb(image) if response == "srgb" else image.pow(float(response))


def encode(image: torch.Tensor, response: str | float) -> torch.Tensor:
    """Linear light → encoded values in [0, 1], the inverse of :func:`decode` (light clipped to [0, 1])."""
    check_deblur_settings({"response": response}, "response")
    if response == "linear":
        return image
    image = image.clamp(0, 1)
    return linear_rgb_to_rgb(image) if response == "srgb" else image.pow(1 / float(response))
