"""Fourier tools of the deblurring network: OTFs, FFT convolution, edgetaper and the eq. (9) f-step.

The f-step minimises, for one-channel images,

    ``‖k ⊛ f − (g − u)‖² + Σ_j λ_j ‖γ_j ⊛ (f − z)‖²``,   ``λ_j = λ / Σ|γ_j|``

whose minimiser under periodic boundaries is, with ``K̂`` and ``Γ̂_j`` the transfer functions,

    ``F = [conj(K̂) F(g − u) + R F(z)] / [|K̂|² + R]``,   ``R = Σ_j λ_j |Γ̂_j|²``.

Only ``|Γ̂_j|²`` enters, so it does not matter whether the Γ filters correlate or convolve. They are
high-pass (``R(0) = 0``), so the mean of ``f`` always comes from the data: as ``λ → ∞`` the
solution tends to ``z`` plus the constant that gives it the mean of ``(g − u) / Σk``.

Boundaries. The FFT treats the image as periodic, while a photo is not: the mismatch between
opposite borders rings through the whole solution. ``boundary="taper"`` (default) pads the image by
replicating its border, then blends the padded image towards its own circular blur near the
border (MATLAB's ``edgetaper``, as in FDN and Nan & Ji's noisy-input model, three passes), solves on
the padded grid and crops; ``"pad"`` pads without the taper; ``"circular"`` solves on the image grid.
"""

from __future__ import annotations

import contextvars
import functools
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from scipy.fft import next_fast_len
from torch import nn

from imuedge._checks import (
    check_choice,
    check_finite,
    check_image,
    check_int,
    check_kernel,
    check_same_device_dtype,
    check_shape,
    check_tensor,
)
from imuedge.deconv.framelets import framelet_filters, framelet_weights

BOUNDARIES = ("taper", "pad", "circular")
CONVOLUTION_BORDERS = ("circular", "replicate", "reflect")


def spectral_power(spectrum: torch.Tensor) -> torch.Tensor:
    """``|X|²`` of a complex spectrum, without the square root that ``abs()`` takes (3 × faster on CPU).

    Examples:
        >>> spectral_power(torch.tensor([3 + 4j])).item()
        25.0
    """
    return spectrum.real.square() + spectrum.imag.square()


@functools.lru_cache(maxsize=128)
def _time_layouts(height: int, width: int, dtype: torch.dtype, threads: int) -> bool:
    # Whether rfft2 + irfft2 of a (height, width) grid is faster transposed (the real transform along
    # the other axis), timed here once per size: MKL's cost depends on the layout by up to 1.5 x either
    # way (398 x 493: 21 against 15 ms; 384 x 512 is faster as it is), and no rule of the sizes' factors
    # predicted which. A 10 % margin keeps near ties in the image's layout.
    # A generator of its own: timing must not move the global random stream (data, noise, dropout).
    generator = torch.Generator().manual_seed(0)
    images = tuple(
        torch.rand(1, 1, *size, dtype=dtype, generator=generator) for size in ((height, width), (width, height))
    )
    best = [math.inf, math.inf]
    for _ in range(3):
        for layout, image in enumerate(images):
            start = time.perf_counter()
            torch.fft.irfft2(torch.fft.rfft2(image), s=image.shape[-2:])
            best[layout] = min(best[layout], time.perf_counter() - start)
    return best[1] < 0.9 * best[0]


_TIMED_LAYOUTS = contextvars.ContextVar("timed_layouts", default=False)


@contextmanager
def timed_fft_layouts(enabled: bool = True) -> Iterator[None]:
    """Inside, Fourier solves on non-square CPU grids run in the faster of their two layouts.

    The solves equal those outside to float rounding, but which layout a grid gets is timed
    (:func:`transposed_is_faster`), so two runs on a busy machine may differ at that level: it is off
    by default, so that training, evaluation and their tests stay reproducible; ``imuedge-deblur``
    turns it on (1.1–1.2 × faster on SHIELD's tile grids).

    Examples:
        >>> with timed_fft_layouts():
        ...     restored = fft_deconv(torch.rand(1, 1, 40, 50), torch.full((1, 1, 5, 5), 1 / 25))
    """
    token = _TIMED_LAYOUTS.set(bool(enabled))
    try:
        yield
    finally:
        _TIMED_LAYOUTS.reset(token)


def transposed_is_faster(size: tuple[int, int], reference: torch.Tensor) -> bool:
    """Whether the Fourier solves of a ``size`` grid run faster on the transposed grid (the same values).

    Only inside :func:`timed_fft_layouts`, for CPU grids that are not square (square ones, such as
    training crops of 128² padded by 64, keep their layout), never while compiling; timed once per
    size, dtype and thread count.
    """
    if torch.compiler.is_compiling() or not _TIMED_LAYOUTS.get():
        return False
    if reference.device.type != "cpu" or size[0] == size[1]:
        return False
    return _time_layouts(*size, reference.dtype, torch.get_num_threads())


def kernel_to_otf(kernel: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Optical transfer function of a centred kernel on an ``H × W`` periodic grid (half spectrum).

    The kernel is zero-padded to ``H × W`` and rolled so that its centre pixel ``(h // 2, w // 2)``
    (zero offset, see :func:`imuedge.kernel_blur`) lands on pixel ``(0, 0)``; then
    ``irfft2(rfft2(f) · otf) = f ⊛ k`` with circular boundaries and no shift.

    Args:
        kernel: ``(..., h, w)`` with odd ``h, w ≤ H, W``.
        size: ``(H, W)``.

    Returns:
        ``(..., H, W // 2 + 1)`` complex.

    Examples:
        >>> delta = torch.zeros(1, 1, 3, 3)
        >>> delta[..., 1, 1] = 1
        >>> kernel_to_otf(delta, (4, 4)).abs().sub(1).abs().max().item()
        0.0
    """
    height, width = size
    kh, kw = kernel.shape[-2:]
    if kh > height or kw > width:
        raise ValueError(f"kernel of size {(kh, kw)} does not fit a grid of size {(height, width)}")
    padded = F.pad(kernel, (0, width - kw, 0, height - kh))
    padded = torch.roll(padded, shifts=(-(kh // 2), -(kw // 2)), dims=(-2, -1))
    return torch.fft.rfft2(padded)


def _apply_otf(image: torch.Tensor, otf: torch.Tensor) -> torch.Tensor:
    # Circular filtering of the image by a transfer function of its own grid.
    return torch.fft.irfft2(torch.fft.rfft2(image) * otf, s=image.shape[-2:])


def _circular_convolve(image: torch.Tensor, kernel: torch.Tensor, crop: int = 0) -> torch.Tensor:
    # Circular blur of the image's grid, ``crop`` pixels then cut from every side; on the transposed
    # grid where that is faster (transposed_is_faster), whose result alone needs a copy back.
    transposed = transposed_is_faster(tuple(image.shape[-2:]), image)
    if transposed:
        image, kernel = image.transpose(-1, -2).contiguous(), kernel.transpose(-1, -2)
    blurred = _apply_otf(image, kernel_to_otf(kernel, image.shape[-2:]))
    if crop:
        blurred = blurred[..., crop:-crop, crop:-crop]
    return blurred.transpose(-1, -2).contiguous() if transposed else blurred


def fft_convolve(image: torch.Tensor, kernel: torch.Tensor, border_type: str = "replicate") -> torch.Tensor:
    """True convolution ``g = f ⊛ k`` computed with the FFT; fast for large kernels.

    With ``"replicate"`` or ``"reflect"`` the image is padded by ``k // 2`` first, so the result
    equals :func:`imuedge.kernel_blur` with the same ``border_type``; ``"circular"`` wraps around.

    Args:
        image: ``(B, C, H, W)``.
        kernel: ``(B, 1, k, k)`` or ``(1, 1, k, k)``, odd ``k``.
        border_type: ``"replicate"``, ``"reflect"`` or ``"circular"``.

    Returns:
        ``(B, C, H, W)``.

    Examples:
        >>> image, kernel = torch.rand(2, 1, 16, 16), torch.full((2, 1, 5, 5), 1 / 25)
        >>> from imuedge import kernel_blur
        >>> torch.allclose(fft_convolve(image, kernel), kernel_blur(image, kernel, "replicate"), atol=1e-6)
        True
    """
    check_image("image", image)
    check_kernel(kernel, image)
    check_choice("border_type", border_type, CONVOLUTION_BORDERS)
    if border_type == "circular":
        return _circular_convolve(image, kernel)
    radius = kernel.shape[-1] // 2
    return _circular_convolve(F.pad(image, (radius,) * 4, mode=border_type), kernel, crop=radius)


def _taper_profile(projection: torch.Tensor, length: int) -> torch.Tensor:
    # 1 − normalised circular autocorrelation of the kernel's projection on one axis, over length − 1
    # samples with the first repeated at the end: 0 on both borders, 1 a kernel width inside.
    spectrum = torch.fft.rfft(projection, n=length - 1)
    power = spectral_power(spectrum)
    auto = torch.fft.irfft(power, n=length - 1)
    auto = torch.cat((auto, auto[..., :1]), dim=-1)
    return 1.0 - auto / auto.amax(dim=-1, keepdim=True)


def edgetaper(image: torch.Tensor, kernel: torch.Tensor, num_tapers: int = 3) -> torch.Tensor:
    """Blend the image towards its circular blur near the borders, so it becomes nearly periodic.

    ``f ← α f + (1 − α) (k ⊛_circ f)``, repeated ``num_tapers`` times, with
    ``α = w_y ⊗ w_x`` and ``w`` one minus the normalised autocorrelation of the kernel's projection
    on each axis (MATLAB's ``edgetaper``): ``α`` is 0 on the borders and 1 farther than a kernel
    width inside, where the image is left as it is.

    Args:
        image: ``(B, C, H, W)``, ``H, W > k``.
        kernel: ``(B, 1, k, k)`` or ``(1, 1, k, k)``, odd ``k``.
        num_tapers: passes of the blend.

    Returns:
        ``(B, C, H, W)``.

    Examples:
        >>> out = edgetaper(torch.rand(1, 1, 32, 32), torch.full((1, 1, 5, 5), 1 / 25))
        >>> out.shape
        torch.Size([1, 1, 32, 32])
    """
    check_image("image", image)
    check_kernel(kernel, image)
    check_int("num_tapers", num_tapers, 0)
    height, width = image.shape[-2:]
    if min(height, width) <= kernel.shape[-1]:
        raise ValueError(f"image of size {(height, width)} must be larger than the kernel ({kernel.shape[-1]})")
    return _blend_borders(
        image, _taper_weights(kernel, (height, width)), kernel_to_otf(kernel, (height, width)), num_tapers
    )


def _taper_weights(kernel: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    # α = w_y ⊗ w_x of edgetaper: 0 on the borders, 1 a kernel width inside.
    rows = _taper_profile(kernel.sum(dim=-1), size[0])  # (B, 1, H)
    cols = _taper_profile(kernel.sum(dim=-2), size[1])  # (B, 1, W)
    return rows[..., :, None] * cols[..., None, :]


def _blend_borders(image: torch.Tensor, alpha: torch.Tensor, otf: torch.Tensor, num_tapers: int) -> torch.Tensor:
    for _ in range(num_tapers):
        image = alpha * image + (1.0 - alpha) * _apply_otf(image, otf)
    return image


def batch_weight(lam: float | torch.Tensor, reference: torch.Tensor, name: str = "lam") -> float | torch.Tensor:
    """A positive weight as a float or a ``(B or 1, 1, 1, 1)`` tensor; errors name the argument ``name``."""
    if isinstance(lam, torch.Tensor):
        check_tensor(name, lam)
        if lam.numel() not in (1, reference.shape[0]):
            raise ValueError(f"{name} must hold 1 or {reference.shape[0]} values, got shape {tuple(lam.shape)}")
        # A value check reads the tensor back, which would split a compiled graph: eager only.
        if not torch.compiler.is_compiling():
            check_finite(name, lam.detach())
            if bool((lam.detach() <= 0).any()):
                raise ValueError(f"{name} must be > 0, got {lam.detach().flatten().tolist()}")
        return lam.to(reference).reshape(-1, 1, 1, 1)
    if isinstance(lam, bool) or not isinstance(lam, int | float):
        raise TypeError(f"{name} must be a float or a tensor, got {type(lam).__name__}")
    if not 0 < lam < math.inf:
        raise ValueError(f"{name} must be finite and > 0, got {lam}")
    return float(lam)


@dataclass(frozen=True)
class FStepPlan:
    """What every f-step on the same image size and kernel shares (:func:`fstep_plan`).

    The unrolled network solves eq. (9) ``N + 1`` times with one kernel; computing these once per
    batch removes more than half of each f-step's FFTs (the kernel's and the eight filters' on the
    padded grid, and the kernel's in every edgetaper pass).

    Attributes:
        image_size: ``(H, W)`` of the images it serves.
        pad: pixels added on each side (0 for ``boundary="circular"``).
        extra: further pixels added below and to the right, so that the grid is a fast FFT size
            (``fast_fft=True``; else ``(0, 0)``).
        boundary, num_tapers: as in :func:`fft_deconv`.
        transposed: the solve runs on the transposed padded grid, ``W' × H'``, which is faster for
            some sizes (:func:`transposed_is_faster`); the spectra and weights below are then of that
            grid, and the solution is transposed back.
        otf: the kernel's transfer function on the padded grid, ``(B or 1, 1, H', W' // 2 + 1)``.
        otf_power: ``|K̂|²``.
        prior_power: ``Σ_j w_j |Γ̂_j|²``, the regulariser ``R`` for ``λ = 1``, ``(H', W' // 2 + 1)``.
        taper_weights: edgetaper's ``α`` on the padded grid (``boundary="taper"`` only).
    """

    image_size: tuple[int, int]
    pad: int
    extra: tuple[int, int]
    boundary: str
    num_tapers: int
    transposed: bool
    otf: torch.Tensor
    otf_power: torch.Tensor
    prior_power: torch.Tensor
    taper_weights: torch.Tensor | None


def fstep_plan(
    g: torch.Tensor,
    kernel: torch.Tensor,
    filters: torch.Tensor | None = None,
    boundary: str = "taper",
    padding: int | None = None,
    num_tapers: int = 3,
    fast_fft: bool = False,
) -> FStepPlan:
    """The spectra that every :func:`fft_deconv` of ``g``'s size with ``kernel`` shares.

    Arguments as in :func:`fft_deconv` (``g`` gives the size, dtype and device only).

    Examples:
        >>> g, kernel = torch.rand(1, 1, 32, 32), torch.full((1, 1, 5, 5), 1 / 25)
        >>> plan = fstep_plan(g, kernel)
        >>> torch.allclose(fft_deconv(g, kernel, plan=plan), fft_deconv(g, kernel), atol=1e-6)
        True
    """
    check_image("g", g)
    check_kernel(kernel, g, "g")
    check_choice("boundary", boundary, BOUNDARIES)
    check_int("num_tapers", num_tapers, 0)
    if filters is None:
        filters = framelet_filters(include_lowpass=False, dtype=g.dtype, device=g.device)
    else:
        check_tensor("filters", filters)
        check_shape("filters", filters, ("J", "h", "w"))
        check_same_device_dtype(("g", g), ("filters", filters))
    height, width = g.shape[-2:]
    if boundary == "circular":
        pad = 0
    else:
        pad = kernel.shape[-1] if padding is None else check_int("padding", padding, kernel.shape[-1] // 2)
    size = (height + 2 * pad, width + 2 * pad)
    extra = (0, 0)
    if fast_fft and boundary != "circular":
        # A grid side with a large prime factor (321 + 2 × 64 = 449) makes the FFT 2–3 × slower.
        extra = tuple(next_fast_len(side, real=True) - side for side in size)
        size = (size[0] + extra[0], size[1] + extra[1])
    if boundary == "taper" and min(size) <= kernel.shape[-1]:
        raise ValueError(f"image of size {size} must be larger than the kernel ({kernel.shape[-1]})")
    weights = framelet_weights(filters).reshape(-1, 1, 1)
    transposed = transposed_is_faster(size, g)
    if transposed:
        # The transposed problem: its kernel, filters and taper are the transposes (the same solution).
        kernel, filters, size = kernel.transpose(-1, -2), filters.transpose(-1, -2), (size[1], size[0])
    otf = kernel_to_otf(kernel, size)
    filter_otf = kernel_to_otf(filters, size)
    # R = Σ_j λ_j |Γ̂_j|²: only the power of each filter matters.
    prior_power = (weights * spectral_power(filter_otf)).sum(0)
    return FStepPlan(
        image_size=(height, width),
        pad=pad,
        extra=extra,
        boundary=boundary,
        num_tapers=num_tapers,
        transposed=transposed,
        otf=otf,
        otf_power=spectral_power(otf),
        prior_power=prior_power,
        taper_weights=_taper_weights(kernel, size) if boundary == "taper" else None,
    )


def fft_deconv(
    g: torch.Tensor,
    kernel: torch.Tensor,
    u: torch.Tensor | None = None,
    z: torch.Tensor | None = None,
    lam: float | torch.Tensor = 0.005,
    filters: torch.Tensor | None = None,
    boundary: str = "taper",
    padding: int | None = None,
    num_tapers: int = 3,
    plan: FStepPlan | None = None,
    fast_fft: bool = False,
) -> torch.Tensor:
    """The closed-form f-step of eq. (9), solved in Fourier (module docstring).

    Args:
        g: ``(B, C, H, W)`` blurred image (``C = 1`` in the network; channels are solved alike).
        kernel: ``(B, 1, k, k)`` or ``(1, 1, k, k)``, odd ``k``, centre = zero offset.
        u: kernel-error correction, shape of ``g``; ``None`` means 0.
        z: prior image, shape of ``g``; ``None`` means 0.
        lam: ``λ > 0``, a float or a tensor of 1 or ``B`` values (may require grad).
        filters: ``(J, h, w)`` high-pass filters; ``None`` = the eight framelets. Each is weighted
            by ``1 / Σ|γ_j|``.
        boundary: ``"taper"`` (replicate padding + edgetaper), ``"pad"`` (padding only) or
            ``"circular"``.
        padding: pixels added on each side for ``"taper"``/``"pad"``; ``None`` = the kernel size.
        num_tapers: edgetaper passes for ``"taper"``.
        plan: the shared spectra of :func:`fstep_plan` for this size and kernel; when given, it
            replaces ``filters``, ``boundary``, ``padding``, ``num_tapers`` and ``fast_fft``.
        fast_fft: pad further below and to the right up to a fast FFT size
            (``scipy.fft.next_fast_len``); the solution then differs slightly near the borders.

    Returns:
        ``(B, C, H, W)`` estimate ``f``.

    Examples:
        >>> from imuedge import kernel_blur
        >>> sharp, kernel = torch.rand(1, 1, 32, 32), torch.full((1, 1, 3, 3), 1 / 9)
        >>> blurred = kernel_blur(sharp, kernel, border_type="circular")
        >>> f = fft_deconv(blurred, kernel, z=sharp, lam=1e6, boundary="circular")
        >>> (f - sharp).abs().max().item() < 1e-3
        True
    """
    check_image("g", g)
    check_kernel(kernel, g, "g")
    for name, value in (("u", u), ("z", z)):
        if value is not None:
            check_tensor(name, value)
            check_shape(name, value, tuple(g.shape))
            check_same_device_dtype(("g", g), (name, value))
    lam_b = batch_weight(lam, g)
    if plan is None:
        plan = fstep_plan(g, kernel, filters, boundary, padding, num_tapers, fast_fft)
    elif tuple(g.shape[-2:]) != plan.image_size:
        raise ValueError(f"plan was made for images of size {plan.image_size}, got g of size {tuple(g.shape[-2:])}")
    elif plan.otf_power.dtype != g.dtype or plan.otf_power.device != g.device:
        raise ValueError(
            f"plan was made for {plan.otf_power.dtype} on {plan.otf_power.device}, got g {g.dtype} on {g.device}"
        )
    height, width, pad = *plan.image_size, plan.pad
    data = g if u is None else g - u
    prior = z
    if plan.boundary != "circular":
        sides = (pad, pad + plan.extra[1], pad, pad + plan.extra[0])
        data = F.pad(data, sides, mode="replicate")
        prior = None if z is None else F.pad(z, sides, mode="replicate")
    if plan.transposed:
        data = data.transpose(-1, -2).contiguous()
        prior = None if prior is None else prior.transpose(-1, -2).contiguous()
    if plan.boundary == "taper":
        data = _blend_borders(data, plan.taper_weights, plan.otf, plan.num_tapers)
    size = data.shape[-2:]
    regulariser = lam_b * plan.prior_power
    numerator = plan.otf.conj() * torch.fft.rfft2(data)
    if prior is not None:
        numerator = numerator + regulariser * torch.fft.rfft2(prior)
    estimate = torch.fft.irfft2(numerator / (plan.otf_power + regulariser), s=size)
    if plan.transposed:
        estimate = estimate.transpose(-1, -2)
    if pad:
        estimate = estimate[..., pad : pad + height, pad : pad + width]
    # Back in the image's layout, so that the networks' convolutions get the strides they expect.
    return estimate.contiguous() if plan.transposed else estimate


class FFTDeconv(nn.Module):
    """Module form of :func:`fft_deconv` with a fixed ``λ`` and boundary handling.

    Shape:
        ``forward(g (B, C, H, W), kernel (B, 1, k, k), u=None, z=None)`` → ``(B, C, H, W)``.
    """

    def __init__(self, lam: float = 0.005, boundary: str = "taper", padding: int | None = None, num_tapers: int = 3):
        super().__init__()
        if not isinstance(lam, int | float) or isinstance(lam, bool) or not lam > 0:
            raise ValueError(f"lam must be a float > 0, got {lam!r}")
        check_choice("boundary", boundary, BOUNDARIES)
        check_int("num_tapers", num_tapers, 0)
        if padding is not None:
            check_int("padding", padding, 0)
        self.lam = float(lam)
        self.boundary = boundary
        self.padding = padding
        self.num_tapers = num_tapers

    def forward(
        self, g: torch.Tensor, kernel: torch.Tensor, u: torch.Tensor | None = None, z: torch.Tensor | None = None
    ) -> torch.Tensor:
        return fft_deconv(g, kernel, u, z, self.lam, None, self.boundary, self.padding, self.num_tapers)

    def extra_repr(self) -> str:
        return f"lam={self.lam}, boundary={self.boundary!r}, padding={self.padding}, num_tapers={self.num_tapers}"
