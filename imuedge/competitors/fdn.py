"""FDN, the Fourier Deconvolution Network (Kruse, Rother & Schmidt, ICCV 2017), non-blind.

Each of the ``T`` stages maps the previous estimate ``x_{t-1}`` to

    ``x_t = F⁻¹[(λ_t conj(K) F(ỹ) + F(φ_t(x_{t-1}))) / (λ_t |K|² + Σ_i |F(f_i^t)|²)]``,

the minimiser, under periodic boundaries, of
``λ_t/2 ‖k ⊛ x − ỹ‖² + ½ Σ_i ‖f_i ⊛ x‖² − ⟨φ_t(x_{t-1}), x⟩``, where

* ``λ_t = ω_t(σ)`` is a small MLP on ``1 / σ²`` (``σ`` the noise std in 8-bit units) ending in a
  softplus, so ``λ_t > 0``;
* ``φ_t`` is a CNN on ``x_{t-1}`` (replicate padding, ELU convolutions, one linear output channel),
  which stands for the half-quadratic term ``Σ_i f_i^T ⊛ φ_i(f_i ⊛ x_{t-1})``;
* ``f_i^t`` are 24 learned 5 × 5 filters: the 2-D DCT-II basis without its DC element times a
  learned ``24 × 24`` matrix that starts as the identity.

Boundaries. The observation is padded by the kernel radius (replicated borders) and edgetapered
(three passes); every stage works on that padded grid and ``x_0`` is the tapered padded
observation. From stage 2 on, ``ỹ`` keeps the observed pixels inside the image area and takes
``k ⊛ x_{t-1}`` (circular) outside it (the paper's eq. 17), which the paper finds 0.74 dB better
than tapering at every stage. Every stage's output is cropped back to ``H × W`` and returned.
(The Keras code takes the inside of ``ỹ`` from the tapered observation, which differs from the
observation within ``k // 2`` pixels of the image border; here it is the observation, as in eq. 17.)

Training (:class:`FDNModule`): greedily, stage by stage (stage ``s`` trained with the earlier ones
frozen, loss on ``x_s``), then all stages jointly (loss on the last output); the loss is the
negative PSNR and the optimiser Adam, as in the original.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from imuedge._checks import (
    check_image,
    check_int,
    check_kernel,
    check_odd_size,
    check_same_device_dtype,
    check_shape,
    check_tensor,
)
from imuedge.deconv.fft import batch_weight, edgetaper, fft_convolve, kernel_to_otf, spectral_power
from imuedge.nets.init import channels_last
from imuedge.quality import psnr

#: Noise std of the 8-bit images ω_t was defined on, per unit of our [0, 1] intensities.
_EIGHT_BIT = 255.0


def dct_filter_basis(
    size: int = 5, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
) -> torch.Tensor:
    """The orthonormal 2-D DCT-II basis of ``size × size`` filters without its DC (constant) element.

    Filter ``u · size + v − 1`` is ``c_u ⊗ c_v`` with ``c_u(n) = s_u cos(π (2n + 1) u / (2 size))``,
    ``s_0 = √(1/size)``, ``s_u = √(2/size)`` otherwise; dropping ``(0, 0)`` leaves ``size² − 1``
    zero-mean filters.

    Args:
        size: filter side, odd, ``≥ 3``.
        dtype, device: of the returned tensor.

    Returns:
        ``(size² − 1, size, size)``.

    Examples:
        >>> basis = dct_filter_basis(5)
        >>> basis.shape, basis.sum(dim=(-2, -1)).abs().max().item() < 1e-6
        (torch.Size([24, 5, 5]), True)
    """
    check_odd_size("size", size)
    n = torch.arange(size, dtype=torch.float64)
    frequency = torch.arange(size, dtype=torch.float64)[:, None]
    cosines = torch.cos(torch.pi * (2 * n + 1) * frequency / (2 * size))  # (u, n)
    scale = torch.full((size, 1), (2.0 / size) ** 0.5, dtype=torch.float64)
    scale[0] = (1.0 / size) ** 0.5
    cosines = scale * cosines
    products = torch.einsum("ua,vb->uvab", cosines, cosines).reshape(size * size, size, size)
    return products[1:].to(dtype=dtype, device=device)


def fdn_update(
    y_tilde: torch.Tensor,
    kernel: torch.Tensor,
    cnn_term: torch.Tensor,
    lam: float | torch.Tensor,
    filters: torch.Tensor,
) -> torch.Tensor:
    """FDN's closed-form Fourier update of one stage, on a periodic grid.

    ``x = F⁻¹[(λ conj(K) F(ỹ) + F(c)) / (λ |K|² + Σ_i |F(f_i)|²)]``, the minimiser of
    ``λ/2 ‖k ⊛ x − ỹ‖² + ½ Σ_i ‖f_i ⊛ x‖² − ⟨c, x⟩`` with circular convolutions.

    Args:
        y_tilde: ``(B, 1, H, W)`` observation ``ỹ`` on the (padded) grid.
        kernel: ``(B or 1, 1, k, k)``, odd ``k ≤ H, W``, centre = zero offset.
        cnn_term: ``(B, 1, H, W)`` the CNN's regularisation term ``c = φ(x_{t-1})``.
        lam: ``λ > 0``: a float or a tensor of 1 or ``B`` values (may require grad).
        filters: ``(J, h, w)`` the linear filters ``f_i`` (only ``|F(f_i)|²`` enters).

    Returns:
        ``(B, 1, H, W)``.

    Examples:
        >>> y, kernel = torch.rand(1, 1, 16, 16), torch.full((1, 1, 3, 3), 1 / 9)
        >>> x = fdn_update(y, kernel, torch.zeros_like(y), 10.0, dct_filter_basis(5))
        >>> x.shape
        torch.Size([1, 1, 16, 16])
    """
    check_image("y_tilde", y_tilde)
    check_shape("y_tilde", y_tilde, ("B", 1, "H", "W"))
    check_kernel(kernel, y_tilde, "y_tilde")
    check_tensor("cnn_term", cnn_term)
    check_shape("cnn_term", cnn_term, tuple(y_tilde.shape))
    check_tensor("filters", filters)
    check_shape("filters", filters, ("J", "h", "w"))
    check_same_device_dtype(("y_tilde", y_tilde), ("cnn_term", cnn_term), ("filters", filters))
    lam_b = batch_weight(lam, y_tilde)
    size = y_tilde.shape[-2:]
    otf = kernel_to_otf(kernel, size)
    filter_otf = kernel_to_otf(filters, size)
    filter_power = spectral_power(filter_otf).sum(0)
    numerator = lam_b * otf.conj() * torch.fft.rfft2(y_tilde) + torch.fft.rfft2(cnn_term)
    denominator = lam_b * spectral_power(otf) + filter_power
    return torch.fft.irfft2(numerator / denominator, s=size)


def adjusted_observation(blurred: torch.Tensor, estimate: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
    """The observation ``ỹ`` of stages ``t > 1`` (the paper's eq. 17) on the padded grid.

    Inside the image area it is the observed ``blurred``; in the border of width ``k // 2`` around
    it, where nothing was observed, it is ``k ⊛ x_{t-1}`` (circular, on the padded grid), what the
    current estimate predicts there.

    Args:
        blurred: ``(B, 1, H, W)`` observation.
        estimate: ``(B, 1, H + 2r, W + 2r)`` previous stage's output on the padded grid, ``r = k // 2``.
        kernel: ``(B or 1, 1, k, k)``, odd ``k``.

    Returns:
        ``(B, 1, H + 2r, W + 2r)``.

    Examples:
        >>> blurred, kernel = torch.rand(1, 1, 8, 8), torch.full((1, 1, 3, 3), 1 / 9)
        >>> y = adjusted_observation(blurred, torch.rand(1, 1, 10, 10), kernel)
        >>> y.shape, torch.equal(y[..., 1:-1, 1:-1], blurred)
        (torch.Size([1, 1, 10, 10]), True)
    """
    check_image("blurred", blurred)
    check_kernel(kernel, blurred, "blurred")
    check_tensor("estimate", estimate)
    radius = kernel.shape[-1] // 2
    batch, channels, height, width = blurred.shape
    check_shape("estimate", estimate, (batch, channels, height + 2 * radius, width + 2 * radius))
    check_same_device_dtype(("blurred", blurred), ("estimate", estimate))
    observation = fft_convolve(estimate, kernel, border_type="circular").clone()
    observation[..., radius : radius + height, radius : radius + width] = blurred
    return observation


def _glorot_init(module: nn.Module) -> None:
    # Keras' defaults in the original: Glorot-uniform weights, zero biases.
    for layer in module.modules():
        if isinstance(layer, nn.Conv2d | nn.Linear):
            nn.init.xavier_uniform_(layer.weight)
            nn.init.zeros_(layer.bias)


class FDNStage(nn.Module):
    """One FDN stage: ``ω_t`` (λ from the noise level), ``φ_t`` (CNN term) and the filters ``f_i^t``.

    Args:
        cnn_width, cnn_depth: channels and number of the ELU 3 × 3 convolutions of ``φ_t`` (a
            linear 3 × 3 convolution to one channel follows them).
        cnn_padding: replicate padding added before ``φ_t`` and cropped after it.
        mlp_width, mlp_depth: units and number of the ELU layers of ``ω_t`` (a softplus unit follows).
        filter_size: side of the DCT filters (``filter_size² − 1`` of them).

    Shape:
        ``forward(previous (B, 1, H, W), y_tilde (B, 1, H, W), kernel (B, 1, k, k), noise_std (B, 1))``
        → ``(B, 1, H, W)``, all on the padded grid; ``noise_std`` in [0, 1] intensity units.

    Examples:
        >>> stage = FDNStage(cnn_width=8, cnn_depth=2)
        >>> y, kernel = torch.rand(2, 1, 20, 20), torch.full((1, 1, 5, 5), 1 / 25)
        >>> stage(y, y, kernel, torch.full((2, 1), 0.01)).shape
        torch.Size([2, 1, 20, 20])
    """

    def __init__(
        self,
        cnn_width: int = 32,
        cnn_depth: int = 5,
        cnn_padding: int = 20,
        mlp_width: int = 16,
        mlp_depth: int = 3,
        filter_size: int = 5,
    ):
        super().__init__()
        check_int("cnn_width", cnn_width, 1)
        check_int("cnn_depth", cnn_depth, 1)
        check_int("cnn_padding", cnn_padding, 0)
        check_int("mlp_width", mlp_width, 1)
        check_int("mlp_depth", mlp_depth, 1)
        check_odd_size("filter_size", filter_size)
        self.cnn_padding = cnn_padding
        self.filter_size = filter_size
        layers: list[nn.Module] = []
        for index in range(mlp_depth):
            layers += [nn.Linear(1 if index == 0 else mlp_width, mlp_width), nn.ELU()]
        self.omega = nn.Sequential(*layers, nn.Linear(mlp_width, 1), nn.Softplus())
        layers = []
        for index in range(cnn_depth):
            layers += [nn.Conv2d(1 if index == 0 else cnn_width, cnn_width, 3, padding=1), nn.ELU()]
        self.cnn = nn.Sequential(*layers, nn.Conv2d(cnn_width, 1, 3, padding=1))
        _glorot_init(self)
        basis = dct_filter_basis(filter_size, dtype=torch.float32)
        # The basis is a constant of the architecture: rebuilt from filter_size, not stored.
        self.register_buffer("basis", basis.flatten(1).T.contiguous(), persistent=False)  # (h w, J)
        self.filter_weights = nn.Parameter(torch.eye(basis.shape[0]))
        channels_last(self)

    def filters(self) -> torch.Tensor:
        """The stage's linear filters ``f_i = Σ_j basis_j W_ji``, ``(J, h, w)``."""
        combined = self.basis.to(self.filter_weights.dtype) @ self.filter_weights  # (h w, J)
        return combined.T.reshape(-1, self.filter_size, self.filter_size)

    def regularisation_weight(self, noise_std: torch.Tensor) -> torch.Tensor:
        """``λ_t = ω_t(1 / σ²)`` with ``σ = 255 · noise_std``; ``(B, 1)`` → ``(B, 1)``, all ``> 0``."""
        return self.omega(1.0 / (_EIGHT_BIT * noise_std).square())

    def regularisation_term(self, previous: torch.Tensor) -> torch.Tensor:
        """``φ_t(x_{t-1})``: the CNN on the replicate-padded estimate, cropped back."""
        pad = self.cnn_padding
        out = self.cnn(F.pad(previous, (pad,) * 4, mode="replicate") if pad else previous)
        return out[..., pad : out.shape[-2] - pad, pad : out.shape[-1] - pad]

    def forward(
        self, previous: torch.Tensor, y_tilde: torch.Tensor, kernel: torch.Tensor, noise_std: torch.Tensor
    ) -> torch.Tensor:
        check_tensor("previous", previous)
        check_shape("previous", previous, tuple(y_tilde.shape))
        lam = self.regularisation_weight(noise_std)
        return fdn_update(y_tilde, kernel, self.regularisation_term(previous), lam, self.filters())

    def extra_repr(self) -> str:
        return f"cnn_padding={self.cnn_padding}, filter_size={self.filter_size}"


class FDN(nn.Module):
    """The Fourier Deconvolution Network: ``num_stages`` :class:`FDNStage` s on the padded grid.

    Args:
        num_stages: ``T``.
        cnn_width, cnn_depth, cnn_padding, mlp_width, mlp_depth, filter_size: of every stage
            (:class:`FDNStage`).
        num_tapers: edgetaper passes of the stage-1 observation.
        noise_std: noise std (``[0, 1]`` units) used when ``forward`` gets none.

    Shape:
        ``forward(blurred (B, 1, H, W), kernel (B, 1, k, k), noise_std=None, num_stages=None)``
        → list of the ``num_stages`` outputs, each ``(B, 1, H, W)``. ``noise_std`` is a float or a
        tensor of 1 or ``B`` values; ``frozen_stages`` (keyword) runs that many first stages
        without gradient (greedy training).

    Examples:
        >>> net = FDN.from_preset("small", cnn_width=4, cnn_depth=1)
        >>> out = net(torch.rand(2, 1, 24, 24), torch.full((2, 1, 5, 5), 1 / 25))
        >>> len(out), out[-1].shape
        (3, torch.Size([2, 1, 24, 24]))
    """

    #: ``paper``: the original's sizes. ``small``: for 2 CPU cores (one training step on 4 patches of
    #: 128 × 128 with a 33 × 33 kernel takes about 0.45 s jointly, 0.2 s greedily, on one thread).
    PRESETS: dict[str, dict[str, Any]] = {
        "paper": {"num_stages": 10, "cnn_width": 32, "cnn_depth": 5, "cnn_padding": 20, "mlp_width": 16},
        "small": {"num_stages": 3, "cnn_width": 16, "cnn_depth": 3, "cnn_padding": 8, "mlp_width": 16},
    }

    def __init__(
        self,
        num_stages: int = 10,
        cnn_width: int = 32,
        cnn_depth: int = 5,
        cnn_padding: int = 20,
        mlp_width: int = 16,
        mlp_depth: int = 3,
        filter_size: int = 5,
        num_tapers: int = 3,
        noise_std: float = 0.01,
    ):
        super().__init__()
        check_int("num_stages", num_stages, 1)
        check_int("num_tapers", num_tapers, 0)
        batch_weight(noise_std, torch.zeros(1), "noise_std")
        self.num_tapers = num_tapers
        self.noise_std = float(noise_std)
        self.stages = nn.ModuleList(
            FDNStage(cnn_width, cnn_depth, cnn_padding, mlp_width, mlp_depth, filter_size) for _ in range(num_stages)
        )

    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> FDN:
        """Build a preset of :attr:`PRESETS`, with ``overrides`` replacing its arguments."""
        if name not in cls.PRESETS:
            raise ValueError(f"preset must be one of {list(cls.PRESETS)}, got {name!r}")
        return cls(**{**cls.PRESETS[name], **overrides})

    @property
    def num_stages(self) -> int:
        return len(self.stages)

    def forward(
        self,
        blurred: torch.Tensor,
        kernel: torch.Tensor,
        noise_std: float | torch.Tensor | None = None,
        num_stages: int | None = None,
        *,
        frozen_stages: int = 0,
    ) -> list[torch.Tensor]:
        check_image("blurred", blurred)
        check_shape("blurred", blurred, ("B", 1, "H", "W"))
        check_kernel(kernel, blurred, "blurred")
        stages = self.num_stages if num_stages is None else check_int("num_stages", num_stages, 1)
        if stages > self.num_stages:
            raise ValueError(f"num_stages must be <= {self.num_stages} (the network's stages), got {stages}")
        check_int("frozen_stages", frozen_stages, 0)
        if frozen_stages > stages:
            raise ValueError(f"frozen_stages must be <= num_stages ({stages}), got {frozen_stages}")
        noise = batch_weight(self.noise_std if noise_std is None else noise_std, blurred, "noise_std")
        noise = torch.as_tensor(noise, dtype=blurred.dtype, device=blurred.device).reshape(-1, 1)
        noise = noise.expand(blurred.shape[0], 1)
        radius = kernel.shape[-1] // 2
        height, width = blurred.shape[-2:]
        padded = F.pad(blurred, (radius,) * 4, mode="replicate")
        tapered = edgetaper(padded, kernel, num_tapers=self.num_tapers)
        estimate, outputs = tapered, []
        grad_enabled = torch.is_grad_enabled()
        for index in range(stages):
            with torch.set_grad_enabled(grad_enabled and index >= frozen_stages):
                # Stage 1 sees the tapered padding; later ones the prediction of the estimate (eq. 17).
                observation = tapered if index == 0 else adjusted_observation(blurred, estimate, kernel)
                estimate = self.stages[index](estimate, observation, kernel, noise)
            outputs.append(estimate[..., radius : radius + height, radius : radius + width])
        return outputs


def negative_psnr(estimate: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Minus the mean PSNR (dB, peak 1) of ``(B, C, H, W)`` images, unclamped, so every pixel has a gradient.

    Examples:
        >>> negative_psnr(torch.full((1, 1, 2, 2), 0.1), torch.zeros(1, 1, 2, 2)).item()
        -20.0
    """
    return -psnr(estimate, target, clamp=False)
