"""Gyro kernels corrected by the blurred image itself: kernel updates in the gradient domain, held by the gyro's kernel.

The gyro gives each tile's kernel up to the errors its log leaves open (timing, gain, exposure,
axes, lens, a scene near enough for the camera's shift to blur it); the tile's own blur holds the
true kernel. :func:`fit_kernels` alternates the two steps of Cho & Lee (2009), with the gyro kernel
as the seed and as a prior (the IMU-aided line: Joshi et al. 2010, Šindelář & Šroubek 2013):

1. **latent**: the method's deconvolution of the tile with the current kernel; of its gradients
   only the strongest (``keep`` of the pixels) are kept: the edges that pin a kernel down (the weak
   ones are the latent's noise and ringing, which would pull the kernel towards them);
2. **kernel**: ``min_k Σ_d ‖M (∂_d x ⊛ k − ∂_d y)‖² + α ‖k − k_gyro‖² + β ‖k‖² + γ ‖∇k‖²`` by
   conjugate gradients, ``M`` the pixels whose blur the crop holds (``k // 2`` from its borders),
   then ``k ≥ 0``, zero outside the current kernel's support grown by ``reach`` pixels and under a
   tenth of its peak (the fit's noise spread over the support), normalised.

``α`` and ``β`` are relative to the kept gradients' energy (the normal matrix's diagonal), so
they mean the same on any tile: ``prior_weight=1`` weighs the gyro kernel like one full copy of the
tile's edge evidence. A tile without strong edges keeps the gyro kernel (nothing to fit).

Measured (``tests/test_kernel_fit.py``'s curved 31-px path on a 224² dead-leaves scene, HL, the
defaults: 4 rounds of 12 CG iterations, which score as 8 of 25 did in a third of the time): an
exact gyro kernel keeps 34.79 of HL's 34.92 dB; a gain error of 0.8 / 1.2 goes from 28.4 / 27.0 dB
to 31.0 / 32.3 (34.8 with the true kernel), an exposure 0.75 × too short from 27.4 to 29.0. An
offset error (a window moved along a curved path) is not recovered: the offset search's job
(:mod:`imuedge.real.time_offset`).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F

from imuedge._checks import check_image, check_int, check_kernel, check_number
from imuedge.deconv.fft import kernel_to_otf

__all__ = ["fit_kernels", "halve_kernel", "kernel_support", "kernel_update", "resample_kernel", "strong_gradients"]


def _gradients(image: torch.Tensor) -> torch.Tensor:
    # Forward differences (B, 2, h, w), the last row / column 0: they commute with a convolution.
    dx = F.pad(image[..., :, 1:] - image[..., :, :-1], (0, 1))
    dy = F.pad(image[..., 1:, :] - image[..., :-1, :], (0, 0, 0, 1))
    return torch.cat((dx, dy), dim=1)


def strong_gradients(image: torch.Tensor, keep: float, mask: torch.Tensor | None = None) -> torch.Tensor:
    """The gradients ``(B, 2, h, w)`` of ``image`` ``(B, 1, h, w)`` where their magnitude is among the
    largest ``keep`` share (in (0, 1]) of the pixels in ``mask`` (all pixels: ``None``) and over an
    8-bit step, zero elsewhere."""
    if not 0 < check_number("keep", keep) <= 1:
        raise ValueError(f"keep must be in (0, 1], got {keep!r}")
    grads = _gradients(image)
    magnitude = grads.square().sum(1, keepdim=True)
    inside = torch.ones_like(magnitude, dtype=torch.bool) if mask is None else mask.expand_as(magnitude)
    values = torch.where(inside, magnitude, torch.full_like(magnitude, -1.0)).flatten(1)
    count = max(1, int(round(keep * float(inside[0].sum()))))
    threshold = values.topk(count, dim=1).values[:, -1].view(-1, 1, 1, 1)
    # A step under an 8-bit level is no edge (a flat tile's latent has rounding-level gradients).
    return grads * ((magnitude >= threshold) & (magnitude > (1 / 255) ** 2) & inside)


def kernel_support(prior: torch.Tensor, reach: int, floor: float = 0.02) -> torch.Tensor:
    """Where a fitted kernel may be non-zero: ``prior`` ``(B, 1, k, k)`` above ``floor`` × its peak,
    grown by ``reach`` pixels (a square neighbourhood)."""
    peak = prior.flatten(1).amax(1).view(-1, 1, 1, 1)
    core = (prior > floor * peak).to(prior.dtype)
    return F.max_pool2d(core, 2 * reach + 1, stride=1, padding=reach) > 0


class _Convolution:
    # k ↦ M (g ⊛ k) for fixed gradient images g (B, 2, h, w), and its adjoint, through FFTs padded so
    # that circular is linear convolution; kernels (B, 1, K, K) are centred (odd K).
    def __init__(self, grads: torch.Tensor, size: int, mask: torch.Tensor):
        self.height, self.width = grads.shape[-2:]
        self.size, self.mask = size, mask
        self.shape = (self.height + size, self.width + size)
        self.spectrum = torch.fft.rfft2(grads, s=self.shape)

    def forward(self, kernel: torch.Tensor) -> torch.Tensor:
        full = torch.fft.irfft2(self.spectrum * kernel_to_otf(kernel, self.shape), s=self.shape)
        return full[..., : self.height, : self.width] * self.mask

    def adjoint(self, residual: torch.Tensor) -> torch.Tensor:
        # Σ_d Σ_x r_d[x] g_d[x − u] for every offset u of the kernel (a correlation), summed over d.
        spectrum = torch.fft.rfft2(residual * self.mask, s=self.shape)
        # Summed over d before the inverse transform (linear): one image-sized FFT instead of two.
        full = torch.fft.irfft2((self.spectrum.conj() * spectrum).sum(1, keepdim=True), s=self.shape)
        half = self.size // 2
        return full.roll((half, half), dims=(-2, -1))[..., : self.size, : self.size]


def _negative_laplacian(kernel: torch.Tensor) -> torch.Tensor:
    # −Δk with zero values past the support's square (the gradient penalty's normal operator).
    padded = F.pad(kernel, (1, 1, 1, 1))
    neighbours = padded[..., :-2, 1:-1] + padded[..., 2:, 1:-1] + padded[..., 1:-1, :-2] + padded[..., 1:-1, 2:]
    return 4 * kernel - neighbours


def _batch_dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return (a * b).flatten(1).sum(1).view(-1, 1, 1, 1)


def kernel_update(
    latent_grads: torch.Tensor,
    blurred_grads: torch.Tensor,
    prior: torch.Tensor,
    support: torch.Tensor,
    mask: torch.Tensor,
    prior_weight: float = 1.0,
    l2_weight: float = 0.01,
    iterations: int = 12,
    floor: float = 0.1,
    smooth_weight: float = 0.1,
) -> torch.Tensor:
    """The kernel step: ``min_k Σ_d ‖M (∂_d x ⊛ k − ∂_d y)‖² + α ‖k − prior‖² + β ‖k‖²`` (conjugate
    gradients from ``prior``), then ``k ≥ 0`` inside ``support``, values under ``floor`` × its peak
    zeroed, normalised to sum 1. ``smooth_weight``: a penalty on the kernel's gradients (its wiggles
    along a long path cost HL more than a slightly wider path).

    Args:
        latent_grads, blurred_grads: ``(B, 2, h, w)`` (:func:`strong_gradients` of the latent; the
            blurred tile's gradients).
        prior: ``(B, 1, K, K)`` the gyro kernels. support: ``(B, 1, K, K)`` bool (:func:`kernel_support`).
        mask: ``(B or 1, 1, h, w)`` the pixels compared.
        prior_weight, l2_weight: ``α``, ``β`` relative to the kept latent gradients' energy.
    """
    size = prior.shape[-1]
    operator = _Convolution(latent_grads, size, mask)
    energy = latent_grads.square().flatten(1).sum(1).view(-1, 1, 1, 1)
    evidence = energy > 0
    energy = energy.clamp_min(1e-12)
    alpha, beta, gamma = prior_weight * energy, l2_weight * energy, smooth_weight * energy

    def normal(kernel: torch.Tensor) -> torch.Tensor:
        smooth = gamma * _negative_laplacian(kernel) if smooth_weight else 0
        return operator.adjoint(operator.forward(kernel)) + (alpha + beta) * kernel + smooth

    kernel = prior.clone()
    residual = operator.adjoint(blurred_grads) + alpha * prior - normal(kernel)
    direction = residual.clone()
    power = _batch_dot(residual, residual)
    for _ in range(iterations):
        applied = normal(direction)
        step = power / _batch_dot(direction, applied).clamp_min(1e-30)
        kernel = kernel + step * direction
        residual = residual - step * applied
        new_power = _batch_dot(residual, residual)
        direction = residual + (new_power / power.clamp_min(1e-30)) * direction
        power = new_power
    kernel = torch.where(support, kernel.clamp_min(0), torch.zeros_like(kernel))
    # Values under `floor` × the peak are the fit's noise spread over the support: zero (Cho & Lee's rule).
    peak = kernel.flatten(1).amax(1).view(-1, 1, 1, 1)
    kernel = torch.where(kernel >= floor * peak, kernel, torch.zeros_like(kernel))
    total = kernel.flatten(1).sum(1).view(-1, 1, 1, 1)
    # No edges to fit, or a kernel that lost all its mass (evidence against every offset): the prior.
    return torch.where((total > 1e-8) & evidence, kernel / total.clamp_min(1e-8), prior)


def fit_kernels(
    blurred: torch.Tensor,
    prior: torch.Tensor,
    restore: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    rounds: int = 4,
    keep: float = 0.05,
    prior_weight: float = 1.0,
    reach: int | None = None,
    l2_weight: float = 0.01,
    floor: float = 0.1,
    smooth_weight: float = 0.1,
    latent: torch.Tensor | None = None,
) -> torch.Tensor:
    """Kernels ``(B, 1, K, K)`` that fit the blur of ``blurred`` ``(B, 1, h, w)``, seeded and held by ``prior``.

    ``restore(blurred, kernels)``: the latent step (e.g. :func:`imuedge.methods.make_restorer`'s HL).
    ``reach``: how far (pixels) the fitted kernel may extend past the prior's support (``None``: a
    fifth of the prior's extent, at least 2). ``latent``: the first round's ``restore(blurred,
    prior)`` where the caller has it already. Module docstring for the steps.
    """
    check_image("blurred", blurred)
    check_kernel(prior, blurred, "blurred")
    check_int("rounds", rounds, 0)
    size = prior.shape[-1]
    if reach is None:
        extent = _extent(prior)
        reach = max(2, int(round(0.2 * extent)))
    height, width = blurred.shape[-2:]
    half = size // 2
    mask = torch.zeros(1, 1, height, width, dtype=blurred.dtype, device=blurred.device)
    mask[..., half : height - half, half : width - half] = 1
    if not mask.any():
        return prior
    blurred_grads = _gradients(blurred) * mask
    kernel = prior
    for round_ in range(rounds):
        if round_ > 0 or latent is None:
            latent = restore(blurred, kernel)
        latent_grads = strong_gradients(latent, keep, mask > 0)
        # The support follows the kernel: grown by `reach` about the current one each round.
        support = kernel_support(kernel, reach)
        kernel = kernel_update(
            latent_grads,
            blurred_grads,
            prior,
            support,
            mask,
            prior_weight,
            l2_weight,
            floor=floor,
            smooth_weight=smooth_weight,
        )
    return kernel


def _extent(kernel: torch.Tensor) -> float:
    # The longest side of the kernels' non-negligible support (pixels), over the batch.
    peak = kernel.flatten(1).amax(1).view(-1, 1, 1)
    on = kernel[:, 0] > 0.02 * peak
    rows, cols = on.any(-1), on.any(-2)
    span = [int(x.nonzero().max() - x.nonzero().min()) + 1 for line in (rows, cols) for x in line if x.any()]
    return float(max(span, default=1))


def resample_kernel(kernel: torch.Tensor, factor: float, size: int) -> torch.Tensor:
    """``kernel`` ``(B, 1, k, k)`` (centred, odd ``k``) drawn on a grid ``factor`` × finer, ``size`` × ``size``
    (odd): the same blur in pixels ``factor`` × smaller, its total kept (bilinear, as a density)."""
    half, source_half = size // 2, kernel.shape[-1] // 2
    offsets = (torch.arange(size, dtype=kernel.dtype, device=kernel.device) - half) / factor
    position = (offsets + source_half) / max(kernel.shape[-1] - 1, 1) * 2 - 1  # align_corners=True
    grid = torch.stack(torch.meshgrid(position, position, indexing="xy"), dim=-1)
    sampled = F.grid_sample(kernel, grid.expand(kernel.shape[0], -1, -1, -1), align_corners=True)
    return sampled / factor**2


def halve_kernel(kernel: torch.Tensor) -> torch.Tensor:
    """``kernel`` ``(B, 1, K, K)`` (centred, odd ``K``) drawn on a grid 2 × coarser, its centre on the
    coarse centre (a [1/4, 1/2, 1/4] filter, then every second pixel from the centre), summing to 1."""
    size = kernel.shape[-1]
    centre = size // 2
    lead = centre % 2  # the centre on an even index, so that it lands on a coarse pixel
    padded = F.pad(kernel, (lead, 1, lead, 1))
    taps = torch.tensor([0.25, 0.5, 0.25], dtype=kernel.dtype, device=kernel.device)
    rows = F.conv2d(padded, taps.view(1, 1, 1, 3), stride=(1, 2), padding=(0, 1))
    coarse = F.conv2d(rows, taps.view(1, 1, 3, 1), stride=(2, 1), padding=(1, 0))
    middle = (centre + lead) // 2
    half = min(middle, coarse.shape[-1] - 1 - middle)
    coarse = coarse[..., middle - half : middle + half + 1, middle - half : middle + half + 1]
    return coarse / coarse.flatten(1).sum(1).clamp_min(1e-12).view(-1, 1, 1, 1)
