"""The piecewise-linear B-spline framelet filters Γ of the f-step prior (eq. 9).

The three 1-D filters ``h0 = [1, 2, 1] / 4`` (low-pass), ``h1 = [√2, 0, -√2] / 4`` and
``h2 = [-1, 2, -1] / 4`` have ``|ĥ0|² + |ĥ1|² + |ĥ2|² = (cos² + sin²)²(ω/2) = 1`` at every
frequency, so their nine tensor products ``γ_ij = h_i ⊗ h_j`` (rows ``h_i``, columns ``h_j``) form a
tight frame: ``Σ_ij |Γ̂_ij(ω)|² = 1``. Every product but the low-low one contains ``h1`` or ``h2``,
which sum to zero, so the other eight are high-pass filters with zero mean; these eight are the
Γ of eq. (9). Each enters the f-step with the weight ``λ_j = λ / Σ|γ_j|`` (the filter's ℓ1 norm).
"""

from __future__ import annotations

import math

import torch

_R2 = math.sqrt(2.0) / 4.0
_FILTERS_1D = ((0.25, 0.5, 0.25), (_R2, 0.0, -_R2), (-0.25, 0.5, -0.25))


def framelet_filters(
    include_lowpass: bool = True,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """The 3 × 3 piecewise-linear B-spline framelet filters.

    Args:
        include_lowpass: keep the low-pass ``h0 ⊗ h0`` as filter 0 (nine filters), or return the
            eight high-pass filters only (the Γ of eq. 9).
        dtype, device: of the returned tensor.

    Returns:
        ``(9, 3, 3)`` or ``(8, 3, 3)``: filter ``3 i + j`` (``- 1`` without the low-pass) is
        ``h_i ⊗ h_j``.

    Examples:
        >>> f = framelet_filters()
        >>> f.shape, f[0].sum().item(), f[1:].sum(dim=(-2, -1)).abs().max().item() < 1e-7
        (torch.Size([9, 3, 3]), 1.0, True)
    """
    h = torch.tensor(_FILTERS_1D, dtype=torch.float64)
    products = torch.einsum("ia,jb->ijab", h, h).reshape(9, 3, 3)
    if not include_lowpass:
        products = products[1:]
    return products.to(dtype=dtype, device=device)


def framelet_weights(filters: torch.Tensor) -> torch.Tensor:
    """Per-filter weight ``1 / Σ|γ_j|`` (so ``λ_j = λ · weight_j``), as in Nan & Ji's code.

    Args:
        filters: ``(J, h, w)``.

    Returns:
        ``(J,)``.

    Examples:
        >>> framelet_weights(framelet_filters(include_lowpass=False))[:2]
        tensor([1.4142, 1.0000])
    """
    return 1.0 / filters.abs().sum(dim=(-2, -1))
