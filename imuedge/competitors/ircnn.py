"""IRCNN (Zhang et al., CVPR 2017): half-quadratic splitting with a bank of dilated CNN denoisers.

Non-blind: the deblurring uses the (estimated) kernel. Half-quadratic splitting (HQS) of
``½‖k ⊛ x − y‖² + λ Φ(x)`` alternates, for ``i = 1 … N``,

    x-step  ``x = F⁻¹[(conj(K̂) F(y) + ρ_i F(z)) / (|K̂|² + ρ_i)]``   (closed form, :func:`hqs_data_step`)
    z-step  ``z = D_{σ_i}(x)``                                      (the denoiser for noise level ``σ_i``)

starting from ``z = y`` and returning the last ``z``, as the original ``Demo_deblur.m`` does. The
schedule (:func:`hqs_schedule`) is the original's: ``σ_i`` (8-bit units) falls geometrically from
49 to a final level, ``λ = σ_n² / 3`` with ``σ_n`` the image noise std in [0, 1] units, and
``ρ_i = λ · 255² / σ_i²``.

Each denoiser (:class:`IRCNNDenoiser`) has seven 3 × 3 convolutions with dilations
1, 2, 3, 4, 3, 2, 1 (receptive field 33 × 33) and predicts the noise (``x − net(x)``); the bank
(:class:`IRCNNDenoiserBank`) holds one per band of noise levels (the original: 25 bands of width 2
in (0, 50]). :class:`IRCNNModule` trains them as the original does, each on noisy clean patches
with an MSE loss, and validates the full HQS deblurring.

Deviations from the original (also in the :class:`IRCNNModule` docstring):

* ``boundary="taper"``: the x-step pads by replication and edgetapers (the original assumes
  circular blur; our blurred images are not periodic).
* ``"small"`` preset: 5 bands of width 10 and 24 channels (the original: 25 bands of width 2 and
  64 channels), so a training step runs fast on a CPU.
* Batch normalisation is off by default (it is merged into the released models; the PyTorch
  port has none); ``batch_norm=True`` puts it back in layers 2–6.
* No ×8 self-ensemble (that is DPIR's, not IRCNN's).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from imuedge._checks import check_choice, check_image, check_int, check_kernel, check_number, check_shape, check_tensor
from imuedge.baselines.wiener import wiener_deconv
from imuedge.deconv.fft import BOUNDARIES, batch_weight
from imuedge.nets.init import channels_last, orthogonal_init

#: Dilations of the seven 3 × 3 convolutions of the IRCNN denoiser.
DILATIONS: tuple[int, ...] = (1, 2, 3, 4, 3, 2, 1)
#: First noise level of the HQS schedule (8-bit units), as in ``Demo_deblur.m``.
FIRST_SIGMA = 49.0


def receptive_field(dilations: Sequence[int]) -> int:
    """Side of the receptive field of a stack of 3 × 3 convolutions with these dilations.

    Examples:
        >>> receptive_field(DILATIONS)
        33
    """
    return 1 + 2 * sum(dilations)


class IRCNNDenoiser(nn.Module):
    """The IRCNN denoiser: dilated 3 × 3 convolutions, ReLU after all but the last, residual learning.

    Args:
        in_channels: image channels (the output has as many).
        width: channels of the hidden layers (64 in the paper).
        dilations: one dilation per convolution (the paper's: 1, 2, 3, 4, 3, 2, 1), at least 2.
        batch_norm: batch normalisation after the middle convolutions (the paper's training
            version; those convolutions then have no bias).

    Shape:
        ``(B, in_channels, H, W)`` → ``(B, in_channels, H, W)``, the input minus the predicted noise.

    Examples:
        >>> net = IRCNNDenoiser(width=8)
        >>> net(torch.rand(2, 1, 20, 20)).shape
        torch.Size([2, 1, 20, 20])
    """

    def __init__(
        self, in_channels: int = 1, width: int = 64, dilations: Sequence[int] = DILATIONS, batch_norm: bool = False
    ):
        super().__init__()
        check_int("in_channels", in_channels, 1)
        check_int("width", width, 1)
        dilations = tuple(dilations)
        if len(dilations) < 2:
            raise ValueError(f"dilations must hold at least 2 values, got {list(dilations)}")
        for dilation in dilations:
            check_int("dilations", dilation, 1)
        self.in_channels = in_channels
        self.width = width
        self.dilations = dilations
        self.batch_norm = bool(batch_norm)
        channels = [in_channels] + [width] * (len(dilations) - 1) + [in_channels]
        last = len(dilations) - 1
        layers: list[nn.Module] = []
        for i, dilation in enumerate(dilations):
            middle = 0 < i < last
            # padding = dilation keeps the size; a bias is redundant before batch norm.
            bias = not (middle and batch_norm)
            layers.append(nn.Conv2d(channels[i], channels[i + 1], 3, padding=dilation, dilation=dilation, bias=bias))
            if middle and batch_norm:
                layers.append(nn.BatchNorm2d(width, eps=1e-4))
            if i < last:
                layers.append(nn.ReLU(inplace=True))
        self.body = nn.Sequential(*layers)
        orthogonal_init(self)
        channels_last(self)

    @property
    def receptive_field(self) -> int:
        return receptive_field(self.dilations)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        check_tensor("x", x)
        check_shape("x", x, ("B", self.in_channels, "H", "W"))
        return x - self.body(x)

    def extra_repr(self) -> str:
        return f"width={self.width}, dilations={self.dilations}, batch_norm={self.batch_norm}"


class IRCNNDenoiserBank(nn.Module):
    """One :class:`IRCNNDenoiser` per band of noise levels: denoiser ``i`` covers ``(i·w, (i+1)·w]``.

    ``w = max_sigma / num_denoisers`` (8-bit units); the original has 25 bands of width 2 and picks
    denoiser ``ceil(σ / 2)`` (1-based). Levels above ``max_sigma`` go to the last denoiser.

    Args:
        num_denoisers: number of bands.
        max_sigma: upper end of the last band (8-bit units).
        in_channels, width, dilations, batch_norm: as in :class:`IRCNNDenoiser`.

    Shape:
        ``forward(x (B, C, H, W), sigma_255)`` → ``(B, C, H, W)``: the denoiser of that level applied.

    Examples:
        >>> bank = IRCNNDenoiserBank(25, width=4)
        >>> bank.index(2.0), bank.index(2.01), bank.index(80.0), bank.band(1)
        (0, 1, 24, (2.0, 4.0))
    """

    def __init__(
        self,
        num_denoisers: int = 25,
        max_sigma: float = 50.0,
        in_channels: int = 1,
        width: int = 64,
        dilations: Sequence[int] = DILATIONS,
        batch_norm: bool = False,
    ):
        super().__init__()
        check_int("num_denoisers", num_denoisers, 1)
        self.max_sigma = check_number("max_sigma", max_sigma)
        self.band_width = self.max_sigma / num_denoisers
        self.denoisers = nn.ModuleList(
            IRCNNDenoiser(in_channels, width, dilations, batch_norm) for _ in range(num_denoisers)
        )

    def __len__(self) -> int:
        return len(self.denoisers)

    def __getitem__(self, index: int) -> IRCNNDenoiser:
        return self.denoisers[index]

    def index(self, sigma_255: float) -> int:
        """0-based index of the denoiser for noise level ``sigma_255`` (8-bit units, > 0)."""
        sigma = check_number("sigma_255", sigma_255)
        # The small tolerance keeps band edges (σ = i·w) in band i − 1 despite rounding of σ / w.
        band = math.ceil(sigma / self.band_width - 1e-9)
        return min(len(self), max(band, 1)) - 1

    def band(self, index: int) -> tuple[float, float]:
        """The noise levels ``(low, high]`` (8-bit units) denoiser ``index`` is trained on."""
        check_int("index", index, 0)
        if index >= len(self):
            raise ValueError(f"index must be < {len(self)}, got {index}")
        return index * self.band_width, (index + 1) * self.band_width

    def forward(self, x: torch.Tensor, sigma_255: float) -> torch.Tensor:
        return self.denoisers[self.index(sigma_255)](x)

    def extra_repr(self) -> str:
        return f"max_sigma={self.max_sigma}, band_width={self.band_width}"


def default_final_sigma(noise_std: float) -> float:
    """The last noise level of the schedule when none is given: ``clamp(255 σ_n, 1, 15)``.

    Examples:
        >>> round(default_final_sigma(0.01), 6), default_final_sigma(0.1), default_final_sigma(0.001)
        (2.55, 15.0, 1.0)
    """
    return min(max(check_number("noise_std", noise_std) * 255.0, 1.0), 15.0)


def hqs_schedule(
    noise_std: float, final_sigma: float | None = None, num_iters: int = 30, first_sigma: float = FIRST_SIGMA
) -> tuple[torch.Tensor, torch.Tensor]:
    """The original IRCNN HQS schedule: denoiser levels and x-step weights.

    ``σ_i = logspace(log10 first_sigma, log10 final_sigma, num_iters)`` (8-bit units) and
    ``ρ_i = λ · 255² / σ_i²`` with ``λ = noise_std² / 3``. As MATLAB's ``logspace``, one iteration
    gives ``final_sigma``.

    Args:
        noise_std: noise std of the blurred image, [0, 1] units, > 0.
        final_sigma: last level (8-bit units); ``None`` = :func:`default_final_sigma`.
        num_iters: number of HQS iterations, ≥ 1.
        first_sigma: first level (49 in the original).

    Returns:
        ``(sigmas_255, rhos)``, two float64 tensors of shape ``(num_iters,)``.

    Examples:
        >>> sigmas, rhos = hqs_schedule(0.01, 7.0, 3)
        >>> [round(s, 4) for s in sigmas.tolist()], round(rhos[-1].item(), 6)
        ([49.0, 18.5203, 7.0], 0.044235)
    """
    noise_std = check_number("noise_std", noise_std)
    final_sigma = default_final_sigma(noise_std) if final_sigma is None else check_number("final_sigma", final_sigma)
    first_sigma = check_number("first_sigma", first_sigma)
    check_int("num_iters", num_iters, 1)
    if num_iters == 1:
        sigmas = torch.tensor([final_sigma], dtype=torch.float64)
    else:
        sigmas = torch.logspace(math.log10(first_sigma), math.log10(final_sigma), num_iters, dtype=torch.float64)
        # Exact ends, whatever rounding 10 ** log10 does.
        sigmas[0], sigmas[-1] = first_sigma, final_sigma
    lamda = noise_std**2 / 3.0
    return sigmas, lamda * 255.0**2 / sigmas.square()


def hqs_data_step(
    blurred: torch.Tensor,
    kernel: torch.Tensor,
    z: torch.Tensor,
    rho: float | torch.Tensor,
    boundary: str = "taper",
) -> torch.Tensor:
    """The x-step ``argmin_x ‖k ⊛ x − y‖² + ρ ‖x − z‖²``: ``F⁻¹[(conj(K̂) Ŷ + ρ Ẑ) / (|K̂|² + ρ)]``.

    :func:`imuedge.baselines.wiener_deconv` with ``nsr = ρ`` and the prior ``z`` (the f-step
    :func:`imuedge.deconv.fft_deconv` with a single 1 × 1 delta filter, regulariser ``ρ``).

    Args:
        blurred: ``(B, C, H, W)`` image ``y``.
        kernel: ``(B or 1, 1, k, k)``, odd ``k``.
        z: ``(B, C, H, W)`` current denoised image.
        rho: ``ρ > 0``, a float or a tensor of 1 or ``B`` values.
        boundary: ``"taper"``, ``"pad"`` or ``"circular"`` (see :func:`imuedge.deconv.fft_deconv`).

    Returns:
        ``(B, C, H, W)``.

    Examples:
        >>> y, z = torch.rand(1, 1, 8, 8), torch.rand(1, 1, 8, 8)
        >>> delta = torch.ones(1, 1, 1, 1)
        >>> x = hqs_data_step(y, delta, z, 0.5, boundary="circular")
        >>> torch.allclose(x, (y + 0.5 * z) / 1.5, atol=1e-6)
        True
    """
    check_image("blurred", blurred)
    batch_weight(rho, blurred, "rho")  # so a bad value is reported under its own name
    return wiener_deconv(blurred, kernel, nsr=rho, boundary=boundary, prior=z)


class IRCNNDeblur(nn.Module):
    """IRCNN non-blind deblurring: the denoiser bank inside the original HQS loop.

    Args:
        num_denoisers, max_sigma, width, dilations, batch_norm, in_channels: the
            :class:`IRCNNDenoiserBank`.
        num_iters: HQS iterations (30 in the original).
        noise_std: default noise std of the blurred images ([0, 1] units).
        final_sigma: last denoiser level (8-bit units); ``None`` = ``clamp(255 noise_std, 1, 15)``.
        first_sigma: first denoiser level (49 in the original).
        boundary: boundary handling of the x-step (``"taper"``; the original is ``"circular"``).

    Shape:
        ``forward(blurred (B, C, H, W), kernel (B or 1, 1, k, k), noise_std=None)`` → list of two
        ``(B, C, H, W)``: the first x-step and the final output (the last ``z``).

    Examples:
        >>> net = IRCNNDeblur.from_preset("small", width=4, num_iters=3)
        >>> kernel = torch.full((1, 1, 5, 5), 1 / 25)
        >>> [e.shape for e in net(torch.rand(1, 1, 24, 24), kernel)]
        [torch.Size([1, 1, 24, 24]), torch.Size([1, 1, 24, 24])]
    """

    PRESETS: dict[str, dict[str, Any]] = {
        "paper": {"num_denoisers": 25, "width": 64, "num_iters": 30},
        "small": {"num_denoisers": 5, "width": 24, "num_iters": 30},
    }

    def __init__(
        self,
        num_denoisers: int = 25,
        max_sigma: float = 50.0,
        width: int = 64,
        dilations: Sequence[int] = DILATIONS,
        batch_norm: bool = False,
        in_channels: int = 1,
        num_iters: int = 30,
        noise_std: float = 0.01,
        final_sigma: float | None = None,
        first_sigma: float = FIRST_SIGMA,
        boundary: str = "taper",
    ):
        super().__init__()
        check_choice("boundary", boundary, BOUNDARIES)
        hqs_schedule(noise_std, final_sigma, num_iters, first_sigma)  # validates the settings now
        self.denoisers = IRCNNDenoiserBank(num_denoisers, max_sigma, in_channels, width, dilations, batch_norm)
        self.in_channels = in_channels
        self.num_iters = num_iters
        self.noise_std = float(noise_std)
        self.final_sigma = None if final_sigma is None else float(final_sigma)
        self.first_sigma = float(first_sigma)
        self.boundary = boundary

    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> IRCNNDeblur:
        """Build a preset of :attr:`PRESETS` (``"small"`` or ``"paper"``), with any argument overridden."""
        check_choice("preset", name, tuple(cls.PRESETS))
        return cls(**{**cls.PRESETS[name], **overrides})

    def schedule(self, noise_std: float | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """:func:`hqs_schedule` for these settings (``noise_std=None``: the default one)."""
        noise_std = self.noise_std if noise_std is None else noise_std
        return hqs_schedule(noise_std, self.final_sigma, self.num_iters, self.first_sigma)

    def forward(
        self, blurred: torch.Tensor, kernel: torch.Tensor, noise_std: float | None = None
    ) -> list[torch.Tensor]:
        check_image("blurred", blurred)
        check_shape("blurred", blurred, ("B", self.in_channels, "H", "W"))
        check_kernel(kernel, blurred, "blurred")
        sigmas, rhos = self.schedule(noise_std)
        z = blurred
        first_x = None
        for sigma, rho in zip(sigmas.tolist(), rhos.tolist(), strict=True):
            x = hqs_data_step(blurred, kernel, z, rho, self.boundary)
            first_x = x if first_x is None else first_x
            z = self.denoisers(x, sigma)
        return [first_x, z]

    def extra_repr(self) -> str:
        return (
            f"num_iters={self.num_iters}, noise_std={self.noise_std}, final_sigma={self.final_sigma}, "
            f"first_sigma={self.first_sigma}, boundary={self.boundary!r}"
        )
