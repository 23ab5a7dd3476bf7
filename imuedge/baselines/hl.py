"""Hyper-Laplacian non-blind deconvolution (Krishnan & Fergus, NIPS 2009), the sparse-prior baseline.

The estimate minimises, with ``∂_x, ∂_y`` the circular forward differences ``[1, −1]``,

    ``(λ/2) ‖k ⊛ f − g‖² + Σ_{i ∈ {x, y}} Σ_pixels |∂_i f|^α``,

by half-quadratic splitting: auxiliary gradients ``w_i`` and a weight ``β`` give

    ``(λ/2) ‖k ⊛ f − g‖² + (β/2) Σ_i ‖w_i − ∂_i f‖² + Σ_i |w_i|^α``,

minimised alternately over ``w`` and ``f`` while ``β`` grows from ``beta_init`` by ``beta_rate``
as long as ``β < beta_max`` (1, 2√2, … 256: six values), ``inner_iters`` alternations each.

* **w-step** (per pixel, separable): ``w = argmin_w |w|^α + (β/2)(w − v)²`` with ``v = ∂_i f``, see
  :func:`hyper_laplacian_prox`.
* **f-step** (quadratic, solved by the FFT):
  ``F̂ = [conj(K̂) Ĝ + (β/λ) F(∂_xᵀ w_x + ∂_yᵀ w_y)] / [|K̂|² + (β/λ)(|∂̂_x|² + |∂̂_y|²)]``.

``f`` starts at ``g``. **Clipped pixels** (``clipped``) recorded only a lower bound of their light:
their data term becomes one-sided, ``(λ/2) max(0, g − k ⊛ f)²``, so a blurred highlight is not
forced to the flat top the sensor clipped it to (Whyte et al., IJCV 2014, leave such pixels out of
the data term). It is minimised by majorisation: before each f-step, a clipped pixel's ``g`` is
replaced by ``max(g, k ⊛ f)`` of the current estimate (the bound met where it already holds), which
keeps the f-step an FFT solve and never raises the objective.

Images are in [0, 1]; the default ``λ = 2000`` is the value the notes confirm
for [0, 1] intensities (``example.py`` of the ``mingyang-tu/fastdeconv-deblur`` port, with
``α = 2/3``). Scaling the image by ``s`` scales the data term by ``s²`` and the prior by ``s^α``,
so the same result on ``[0, 255]`` needs ``λ · 255^(α − 2)``. A larger ``λ`` trusts the data more
(less noise removal); roughly ``λ ∝ 1 / σ²`` for noise std ``σ``.

Boundaries follow :func:`imuedge.deconv.fft_deconv`: ``"taper"`` (default) pads by replicating the
border by the kernel size, applies three :func:`imuedge.deconv.edgetaper` passes, solves on the
padded (periodic) grid and crops; ``"pad"`` skips the taper; ``"circular"`` solves on the image grid.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from scipy.fft import next_fast_len
from torch import nn

from imuedge._checks import check_choice, check_image, check_int, check_kernel, check_number, check_tensor
from imuedge.deconv.fft import BOUNDARIES, batch_weight, edgetaper, kernel_to_otf, spectral_power

_TWO_THIRDS = 2.0 / 3.0
_NEWTON_ITERS = 30
_NUM_TAPERS = 3  # as fft_deconv's default


def _check_alpha(alpha: object) -> float:
    if isinstance(alpha, bool) or not isinstance(alpha, int | float):
        raise TypeError(f"alpha must be a float, got {type(alpha).__name__}")
    if not 0 < alpha <= 1:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")
    return float(alpha)


def _prox_two_thirds(v: torch.Tensor, beta: float) -> torch.Tensor:
    # w = 0 below the threshold |v| = 2 (2 / (3β))^(3/4) (the quartic's root stops beating w = 0
    # there): most gradients of a photo are, so the quartic is solved only for the others (the same
    # values to float32 rounding, 2-20 x faster). The 1 % margin leaves the decision to `better`.
    threshold = 0.99 * 2.0 * (2.0 / (3.0 * beta)) ** 0.75
    above = v.abs() > threshold
    if v.numel() < 4096 or bool(above.all()):
        return _prox_two_thirds_exact(v, beta)
    w = torch.zeros_like(v)
    w[above] = _prox_two_thirds_exact(v[above], beta)
    return w


def _prox_two_thirds_exact(v: torch.Tensor, beta: float) -> torch.Tensor:
    # For w > 0 the stationarity condition (2/3) w^(-1/3) = β (v − w) becomes, with s = w^(1/3),
    # the depressed quartic s⁴ − |v| s + c = 0, c = 2 / (3β) (the paper's quartic in w, cubed out).
    # Ferrari: (s² + m)² = 2m s² + |v| s + m² − c is a perfect square when m solves the resolvent
    # cubic m³ − c m − v² / 8 = 0 (its largest root is > 0); then s² − a s + m − |v| / (2a) = 0 with
    # a = √(2m), whose larger root s = (a + √(2|v|/a − a²)) / 2 is the local minimum in w.
    mag = v.abs()
    c = 2.0 / (3.0 * beta)
    q = mag.square() / 16.0
    r3 = (c / 3.0) ** 1.5
    disc3 = q.square() - (c / 3.0) ** 3
    # One real root (disc3 ≥ 0): Cardano, written as u + (c/3)/u to avoid cancellation.
    u = (q + disc3.clamp_min(0.0).sqrt()).pow(1.0 / 3.0)
    m_cardano = u + (c / 3.0) / u
    # Three real roots: the largest, trigonometric form.
    m_trig = 2.0 * math.sqrt(c / 3.0) * torch.cos(torch.acos((q / r3).clamp(-1.0, 1.0)) / 3.0)
    m = torch.where(disc3 >= 0, m_cardano, m_trig)
    a = (2.0 * m).sqrt()
    disc = 2.0 * mag / a - a.square()
    s = 0.5 * (a + disc.clamp_min(0.0).sqrt())
    w = s.pow(3)
    # The local minimum must exist and beat w = 0, whose cost is (β/2) v².
    better = s.square() + 0.5 * beta * (w - mag).square() < 0.5 * beta * mag.square()
    return torch.where((disc >= 0) & better, torch.sign(v) * w, torch.zeros_like(v))


def _prox_newton(v: torch.Tensor, beta: float, alpha: float) -> torch.Tensor:
    # h(w) = α w^(α−1) + β (w − |v|) is convex and increasing right of its larger root r₂ < |v|, so
    # Newton from w = |v| decreases monotonically to r₂; a step to w ≤ 0 or a point of h' ≤ 0 means
    # there is no root (the cost is then increasing on w > 0 and w = 0 wins).
    mag = v.abs()
    tiny = torch.finfo(v.dtype).tiny
    w = mag.clone()
    alive = mag > 0
    for _ in range(_NEWTON_ITERS):
        safe = w.clamp_min(tiny)
        grad = alpha * safe.pow(alpha - 1.0) + beta * (safe - mag)
        curv = alpha * (alpha - 1.0) * safe.pow(alpha - 2.0) + beta
        step = safe - grad / curv
        alive = alive & (curv > 0) & (step > 0)
        w = torch.where(alive, step, torch.zeros_like(w))
    cost = w.pow(alpha) + 0.5 * beta * (w - mag).square()
    better = alive & (cost < 0.5 * beta * mag.square())
    return torch.where(better, torch.sign(v) * w, torch.zeros_like(v))


def hyper_laplacian_prox(v: torch.Tensor, beta: float, alpha: float = _TWO_THIRDS) -> torch.Tensor:
    """The w-step: elementwise ``argmin_w |w|^α + (β/2)(w − v)²``.

    ``α = 2/3`` is solved in closed form: the paper's quartic in ``w``, rewritten in
    ``s = w^(1/3)`` as the depressed quartic ``s⁴ − |v| s + 2/(3β) = 0``, has its roots from Ferrari's
    resolvent cubic (no lookup table); the root is kept when it beats ``w = 0``. ``α = 1`` is soft
    thresholding. Any other ``α ∈ (0, 1)`` uses 30 Newton steps on the stationarity condition from
    ``w = v`` (slower; exact to rounding except right at the threshold).

    Args:
        v: tensor of any shape (the gradients ``∂_i f``).
        beta: splitting weight ``β > 0``.
        alpha: exponent in ``(0, 1]``.

    Returns:
        ``w``, the shape of ``v``; ``sign(w) = sign(v)`` and ``|w| < |v|`` or ``w = 0``.

    Examples:
        >>> hyper_laplacian_prox(torch.tensor([0.0, 0.05, 1.0]), beta=8.0)
        tensor([0.0000, 0.0000, 0.9141])
    """
    check_tensor("v", v)
    beta = check_number("beta", beta)
    alpha = _check_alpha(alpha)
    if math.isclose(alpha, _TWO_THIRDS, rel_tol=0.0, abs_tol=1e-12):
        return _prox_two_thirds(v, beta)
    if alpha == 1.0:
        return torch.sign(v) * (v.abs() - 1.0 / beta).clamp_min(0.0)
    return _prox_newton(v, beta, alpha)


def _grad(f: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    # Circular forward differences f(x + 1) − f(x) and f(y + 1) − f(y).
    return f.roll(-1, dims=-1) - f, f.roll(-1, dims=-2) - f


def _grad_adjoint(wx: torch.Tensor, wy: torch.Tensor) -> torch.Tensor:
    return wx.roll(1, dims=-1) - wx + wy.roll(1, dims=-2) - wy


def _difference_power(size: tuple[int, int], reference: torch.Tensor) -> torch.Tensor:
    # |∂̂_x|² + |∂̂_y|² of the forward differences above, as true-convolution kernels centred at (1, 1).
    filters = torch.zeros(2, 3, 3, dtype=reference.dtype, device=reference.device)
    filters[0, 1, 0], filters[0, 1, 1] = 1.0, -1.0  # f(x + 1) − f(x)
    filters[1, 0, 1], filters[1, 1, 1] = 1.0, -1.0  # f(y + 1) − f(y)
    otf = kernel_to_otf(filters, size)
    return spectral_power(otf).sum(0)


def _beta_schedule(beta_init: float, beta_rate: float, beta_max: float) -> list[float]:
    betas, beta = [], beta_init
    while beta < beta_max:
        betas.append(beta)
        beta *= beta_rate
    return betas


def hyper_laplacian_deconv(
    blurred: torch.Tensor,
    kernel: torch.Tensor,
    lam: float | torch.Tensor = 2e3,
    alpha: float = _TWO_THIRDS,
    beta_init: float = 1.0,
    beta_rate: float = 2.0 * math.sqrt(2.0),
    beta_max: float = 256.0,
    inner_iters: int = 1,
    boundary: str = "taper",
    fast_fft: bool = False,
    clipped: torch.Tensor | None = None,
) -> torch.Tensor:
    """Krishnan & Fergus hyper-Laplacian deconvolution with the kernel known (module docstring).

    Args:
        blurred: ``(B, C, H, W)`` blurred image in [0, 1]; channels are solved alike.
        kernel: ``(B, 1, k, k)`` or ``(1, 1, k, k)``, odd ``k``, sum 1, for ``g = f ⊛ k``.
        lam: data weight ``λ > 0`` (default ``2000``, for [0, 1] images), a float or a tensor of
            1 or ``B`` values.
        alpha: prior exponent in ``(0, 1]``; ``2/3`` (default) has a closed-form w-step, ``1`` is
            soft thresholding, others use Newton (:func:`hyper_laplacian_prox`).
        beta_init, beta_rate, beta_max: continuation ``β ← β · beta_rate`` while ``β < beta_max``
            (needs ``beta_init < beta_max`` and ``beta_rate > 1``).
        inner_iters: w/f alternations per ``β``.
        boundary: ``"taper"`` (replicate padding + edgetaper), ``"pad"`` or ``"circular"``.
        fast_fft: pad further below and to the right (replicating) up to a fast FFT size
            (``scipy.fft.next_fast_len``), as :func:`imuedge.deconv.fft_deconv` does: a tile of a
            1080p frame with a 200-px kernel solved 1.5-2 x faster; the solution differs slightly
            near the borders.
        clipped: ``(B, 1 or C, H, W)`` bool, ``True`` where ``blurred`` is clipped (its value a
            lower bound, module docstring); ``None``: every pixel's value is exact.

    Returns:
        ``(B, C, H, W)`` estimate of the sharp image (not clipped).

    Examples:
        >>> from imuedge import kernel_blur
        >>> sharp, kernel = torch.rand(1, 1, 32, 32), torch.full((1, 1, 3, 3), 1 / 9)
        >>> hyper_laplacian_deconv(kernel_blur(sharp, kernel), kernel).shape
        torch.Size([1, 1, 32, 32])
    """
    check_image("blurred", blurred)
    check_kernel(kernel, blurred, "blurred")
    check_choice("boundary", boundary, BOUNDARIES)
    lam_b = batch_weight(lam, blurred)
    alpha = _check_alpha(alpha)
    beta_init = check_number("beta_init", beta_init)
    beta_rate = check_number("beta_rate", beta_rate, 1.0)
    beta_max = check_number("beta_max", beta_max, beta_init)
    check_int("inner_iters", inner_iters, 1)

    height, width = blurred.shape[-2:]
    if clipped is not None:
        if (
            not isinstance(clipped, torch.Tensor)
            or clipped.dtype != torch.bool
            or clipped.dim() != 4
            or clipped.shape[-2:] != blurred.shape[-2:]
        ):
            got = f"{getattr(clipped, 'dtype', type(clipped).__name__)} {tuple(getattr(clipped, 'shape', ()))}"
            raise ValueError(
                f"clipped must be a bool (B, 1 or C, H, W) mask of blurred's size, got {got} "
                f"for blurred {tuple(blurred.shape)}"
            )
        clipped = clipped if bool(clipped.any()) else None  # nothing clipped: plain HL, no extra FFTs
    data, pad = blurred, 0
    if boundary != "circular":
        pad = kernel.shape[-1]  # fft_deconv's default padding
        extra = [
            next_fast_len(side + 2 * pad, real=True) - side - 2 * pad if fast_fft else 0 for side in (height, width)
        ]
        data = F.pad(blurred, (pad, pad + extra[1], pad, pad + extra[0]), mode="replicate")
        if boundary == "taper":
            data = edgetaper(data, kernel, num_tapers=_NUM_TAPERS)
        if clipped is not None:  # the padding is made up: exact there
            clipped = F.pad(clipped, (pad, pad + extra[1], pad, pad + extra[0]))
    size = (data.shape[-2], data.shape[-1])
    otf = kernel_to_otf(kernel, size)
    data_numerator = otf.conj() * torch.fft.rfft2(data)
    kernel_power = spectral_power(otf)
    difference_power = _difference_power(size, data)

    estimate, spectrum = data, None  # the estimate's spectrum once an f-step has made one
    for beta in _beta_schedule(beta_init, beta_rate, beta_max):
        ratio = beta / lam_b
        denominator = kernel_power + ratio * difference_power
        for _ in range(inner_iters):
            gx, gy = _grad(estimate)
            wx, wy = hyper_laplacian_prox(gx, beta, alpha), hyper_laplacian_prox(gy, beta, alpha)
            if clipped is not None and spectrum is not None:  # the bound, majorised at the estimate
                reblurred = torch.fft.irfft2(otf * spectrum, s=size)
                data_numerator = otf.conj() * torch.fft.rfft2(torch.where(clipped, reblurred.maximum(data), data))
            numerator = data_numerator + ratio * torch.fft.rfft2(_grad_adjoint(wx, wy))
            spectrum = numerator / denominator
            estimate = torch.fft.irfft2(spectrum, s=size)
    if pad:
        estimate = estimate[..., pad : pad + height, pad : pad + width]
    return estimate


class HyperLaplacianDeconv(nn.Module):
    """Module form of :func:`hyper_laplacian_deconv` with fixed parameters.

    Args:
        lam, alpha, beta_init, beta_rate, beta_max, inner_iters, boundary: as in
            :func:`hyper_laplacian_deconv` (``lam`` a float here).

    Shape:
        ``forward(blurred (B, C, H, W), kernel (B, 1, k, k))`` → ``(B, C, H, W)``.

    Examples:
        >>> HyperLaplacianDeconv()(torch.rand(2, 1, 32, 32), torch.full((1, 1, 5, 5), 1 / 25)).shape
        torch.Size([2, 1, 32, 32])
    """

    def __init__(
        self,
        lam: float = 2e3,
        alpha: float = _TWO_THIRDS,
        beta_init: float = 1.0,
        beta_rate: float = 2.0 * math.sqrt(2.0),
        beta_max: float = 256.0,
        inner_iters: int = 1,
        boundary: str = "taper",
    ):
        super().__init__()
        self.lam = check_number("lam", lam)
        self.alpha = _check_alpha(alpha)
        self.beta_init = check_number("beta_init", beta_init)
        self.beta_rate = check_number("beta_rate", beta_rate, 1.0)
        self.beta_max = check_number("beta_max", beta_max, self.beta_init)
        self.inner_iters = check_int("inner_iters", inner_iters, 1)
        check_choice("boundary", boundary, BOUNDARIES)
        self.boundary = boundary

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
        return hyper_laplacian_deconv(
            blurred,
            kernel,
            self.lam,
            self.alpha,
            self.beta_init,
            self.beta_rate,
            self.beta_max,
            self.inner_iters,
            self.boundary,
        )

    def extra_repr(self) -> str:
        return (
            f"lam={self.lam}, alpha={self.alpha:.4g}, beta_init={self.beta_init}, beta_rate={self.beta_rate:.4g}, "
            f"beta_max={self.beta_max}, inner_iters={self.inner_iters}, boundary={self.boundary!r}"
        )
