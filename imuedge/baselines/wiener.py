"""Wiener deconvolution with a constant noise-to-signal ratio: the classical non-blind baseline.

For ``g = f ⊛ k + n`` with white noise of variance ``σ²`` and a signal of flat power ``S``, the
linear estimate of least mean squared error is, with ``K̂`` the transfer function of ``k``,

    ``F̂ = conj(K̂) Ĝ / (|K̂|² + nsr)``,   ``nsr = σ² / S``.

This is the minimiser of ``‖k ⊛ f − g‖² + nsr ‖f‖²``, i.e. :func:`imuedge.deconv.fft_deconv` with the
identity (a 1 × 1 delta) as its only filter and ``λ = nsr``, so it shares that function's boundary
handling: ``"taper"`` (default) pads by replicating the border by the kernel size, applies three
edgetaper passes, solves on the padded grid and crops; ``"pad"`` skips the taper; ``"circular"``
treats the image as periodic.

Setting ``nsr``. The default ``1e-2`` suits 8-bit-like noise levels (``σ`` of a few 1/255) on
images in [0, 1]. From a known noise std ``σ``, a rule of thumb is ``nsr = σ² / var(g)`` (the
blurred image's variance stands for the signal power ``S``); natural images have most of their
power at low frequencies, so a flat ``S`` under-weights the noise where ``|K̂|`` is small and a
value several times larger often gives a higher PSNR. ``nsr → 0`` is the inverse filter.
"""

from __future__ import annotations

import torch
from torch import nn

from imuedge._checks import check_choice, check_image, check_kernel, check_number
from imuedge.deconv.fft import BOUNDARIES, batch_weight, fft_deconv


def wiener_deconv(
    blurred: torch.Tensor,
    kernel: torch.Tensor,
    nsr: float | torch.Tensor = 1e-2,
    boundary: str = "taper",
    prior: torch.Tensor | None = None,
    fast_fft: bool = False,
) -> torch.Tensor:
    """Wiener filter ``F̂ = conj(K̂) Ĝ / (|K̂|² + nsr)`` with the kernel known (module docstring).

    With a ``prior`` image ``z`` it is the minimiser of ``‖k ⊛ f − g‖² + nsr ‖f − z‖²``,
    ``F̂ = (conj(K̂) Ĝ + nsr Ẑ) / (|K̂|² + nsr)`` (the x-step of half-quadratic splitting).

    Args:
        blurred: ``(B, C, H, W)`` blurred image in [0, 1]; channels are filtered alike.
        kernel: ``(B, 1, k, k)`` or ``(1, 1, k, k)``, odd ``k``, sum 1, for ``g = f ⊛ k``.
        nsr: noise-to-signal ratio ``σ² / S > 0``, a float or a tensor of 1 or ``B`` values.
            Default ``1e-2``; from a noise std ``σ`` take about ``σ² / var(blurred)`` or a few
            times more.
        boundary: ``"taper"`` (replicate padding + edgetaper), ``"pad"`` or ``"circular"``.
        prior: ``(B, C, H, W)`` image the solution is pulled towards; ``None`` means 0 (Wiener).
        fast_fft: pad to a fast FFT size (:func:`imuedge.deconv.fft_deconv`).

    Returns:
        ``(B, C, H, W)`` estimate of the sharp image (not clipped).

    Examples:
        >>> from imuedge import kernel_blur
        >>> sharp, kernel = torch.rand(1, 1, 32, 32), torch.full((1, 1, 3, 3), 1 / 9)
        >>> wiener_deconv(kernel_blur(sharp, kernel), kernel).shape
        torch.Size([1, 1, 32, 32])
    """
    check_image("blurred", blurred)
    check_kernel(kernel, blurred, "blurred")
    check_choice("boundary", boundary, BOUNDARIES)
    nsr_value = batch_weight(nsr, blurred, name="nsr")
    # ‖k ⊛ f − g‖² + nsr ‖δ ⊛ f‖²: the f-step with the delta as its only filter (weight 1 / Σ|δ| = 1).
    delta = torch.ones(1, 1, 1, dtype=blurred.dtype, device=blurred.device)
    return fft_deconv(blurred, kernel, z=prior, lam=nsr_value, filters=delta, boundary=boundary, fast_fft=fast_fft)


class WienerDeconv(nn.Module):
    """Module form of :func:`wiener_deconv` with a fixed ``nsr`` and boundary handling.

    Args:
        nsr: noise-to-signal ratio ``> 0`` (default ``1e-2``).
        boundary: ``"taper"``, ``"pad"`` or ``"circular"``.

    Shape:
        ``forward(blurred (B, C, H, W), kernel (B, 1, k, k))`` → ``(B, C, H, W)``.

    Examples:
        >>> WienerDeconv(nsr=1e-3)(torch.rand(2, 1, 32, 32), torch.full((1, 1, 5, 5), 1 / 25)).shape
        torch.Size([2, 1, 32, 32])
    """

    def __init__(self, nsr: float = 1e-2, boundary: str = "taper"):
        super().__init__()
        self.nsr = check_number("nsr", nsr)
        check_choice("boundary", boundary, BOUNDARIES)
        self.boundary = boundary

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
        return wiener_deconv(blurred, kernel, self.nsr, self.boundary)

    def extra_repr(self) -> str:
        return f"nsr={self.nsr}, boundary={self.boundary!r}"
