"""The unrolled TLS deblurring network (paper §3.2 and Algorithm 1 steps 6–9; Nan & Ji 2020).

``f⁰`` is the f-step of eq. (9) with ``z = u = 0`` and ``λ⁽⁰⁾``; then each of the ``N`` stages
computes, from the previous estimate ``f``,

* ``z = DnCNN(f)`` (eq. 10, the prior image),
* ``u = DualPathUNet(g − k̂ ⊛ f, f)`` (eq. 11, the kernel-error correction),
* ``f ← fft_deconv(g, k̂, u, z, λ⁽ᵗ⁾)`` (eq. 9),

with its own weights. :class:`TLSDeblur` returns every estimate ``[f⁰, f¹, …, f^N]`` as a Python
list, so the losses of eqs. (12)–(14) can weight each stage; ``torch.stack(out, 1)`` gives a
``(B, N + 1, 1, H, W)`` tensor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from imuedge._checks import check_choice, check_int, check_kernel, check_number, check_shape, check_tensor
from imuedge.deconv.fft import BOUNDARIES, FStepPlan, fft_convolve, fft_deconv, fstep_plan
from imuedge.nets import DnCNN, DualPathUNet

#: Size presets. ``paper``: the sizes of the paper and Nan & Ji (17-layer, 64-channel DnCNN,
#: DP-UNet widths 64-128-256-256), for a GPU. ``small``: a network that trains on 2 CPU cores
#: (see ``experiments/benchmarks/benchmark_model.py`` for its measured cost).
TLS_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"denoiser_depth": 17, "denoiser_width": 64, "unet_widths": (64, 128, 256, 256)},
    "small": {"denoiser_depth": 5, "denoiser_width": 16, "unet_widths": (8, 16, 32, 32)},
}


class LearnableLambda(nn.Module):
    """A weight ``λ > 0`` of the f-step, fixed or learned as ``exp(ρ)`` (initialised at ``value``).

    The log parametrisation keeps ``λ`` positive, and Adam, whose steps are about its learning
    rate in ``ρ`` whatever the gradient's scale, then changes ``λ`` by the same *relative* amount
    per step at 0.005 as at 0.5 (a softplus would crawl at small ``λ``: ``ρ`` must travel ≈ 5
    to go from 0.005 to 0.5). :class:`imuedge.lit.DeblurEdgeModule` can give these parameters
    their own learning rate (``lambda_lr``).

    Examples:
        >>> lam = LearnableLambda(0.5, learn=True)
        >>> round(lam().item(), 6), sum(p.numel() for p in lam.parameters())
        (0.5, 1)
    """

    def __init__(self, value: float, learn: bool = False):
        super().__init__()
        value = check_number("lam", value)
        self.learn = bool(learn)
        if self.learn:
            self.log_value = nn.Parameter(torch.tensor(math.log(value)))
        else:
            self.value = value

    def forward(self) -> torch.Tensor | float:
        return self.log_value.exp() if self.learn else self.value

    def current(self) -> float:
        """The value now, as a float (no graph)."""
        return float(self.log_value.detach().exp()) if self.learn else self.value

    def extra_repr(self) -> str:
        return f"learn={self.learn}" if self.learn else f"value={self.value}"


def _residual_border(boundary: str) -> str:
    # The residual g − k ⊛ f uses the border model the f-step assumes: periodic, or replicated.
    return "circular" if boundary == "circular" else "replicate"


class TLSStage(nn.Module):
    """One TLS iteration: ``z`` from the denoiser, ``u`` from the corrector, then the f-step.

    Any networks with the same call signatures fit: ``denoiser(f) → z`` and
    ``corrector(residual, f) → u``, all ``(B, 1, H, W)``.

    Args:
        denoiser: z-step network, e.g. :class:`imuedge.DnCNN`.
        corrector: u-step network, e.g. :class:`imuedge.DualPathUNet`.
        lam: ``λ⁽ᵗ⁾`` of the f-step (0.5 in the paper).
        boundary, padding, num_tapers: boundary handling of :func:`imuedge.deconv.fft_deconv`.
        learn_lambda: learn ``λ⁽ᵗ⁾`` (as ``exp(ρ)``, starting at ``lam``; :class:`LearnableLambda`).
        keep_estimate: add the whole residual ``g − k̂ ⊛ f`` to the corrector's ``u``. The f-step
            then fits ``k̂ ⊛ f`` with prior ``z``, so a stage whose networks output ``z = f`` and
            ``u = 0`` (the zero-initialised ones) returns its input ``f`` at any ``λ`` (exactly
            with circular boundaries, to the border handling otherwise): training starts at the
            previous estimate and can only add to it.

    Shape:
        ``forward(blurred (B, 1, H, W), kernel (B, 1, k, k), estimate (B, 1, H, W), plan=None)`` →
        ``(B, 1, H, W)``; ``plan`` (:func:`imuedge.deconv.fstep_plan` of ``blurred`` and ``kernel`` with
        this stage's boundary handling) lets stages share the kernel's spectra.

    Examples:
        >>> from imuedge.nets import DnCNN, DualPathUNet
        >>> stage = TLSStage(DnCNN(depth=3, width=4), DualPathUNet(widths=(2, 2, 2, 2)))
        >>> g, k = torch.rand(1, 1, 32, 32), torch.full((1, 1, 5, 5), 1 / 25)
        >>> stage(g, k, g).shape
        torch.Size([1, 1, 32, 32])
    """

    def __init__(
        self,
        denoiser: nn.Module,
        corrector: nn.Module,
        lam: float = 0.5,
        boundary: str = "taper",
        padding: int | None = None,
        num_tapers: int = 3,
        learn_lambda: bool = False,
        keep_estimate: bool = False,
    ):
        super().__init__()
        check_choice("boundary", boundary, BOUNDARIES)
        check_int("num_tapers", num_tapers, 0)
        self.keep_estimate = bool(keep_estimate)
        self.denoiser = denoiser
        self.corrector = corrector
        self.lam = check_number("lam", lam)
        self.lam_weight = LearnableLambda(self.lam, learn_lambda)
        self.boundary = boundary
        self.padding = padding
        self.num_tapers = num_tapers

    def forward(
        self, blurred: torch.Tensor, kernel: torch.Tensor, estimate: torch.Tensor, plan: FStepPlan | None = None
    ) -> torch.Tensor:
        check_tensor("blurred", blurred)
        check_shape("blurred", blurred, ("B", 1, "H", "W"))
        check_tensor("estimate", estimate)
        check_shape("estimate", estimate, tuple(blurred.shape))
        check_kernel(kernel, blurred, "blurred")
        z = self.denoiser(estimate)
        residual = blurred - fft_convolve(estimate, kernel, _residual_border(self.boundary))
        u = self.corrector(residual, estimate)
        if self.keep_estimate:
            u = u + residual
        lam = self.lam_weight()
        return fft_deconv(blurred, kernel, u, z, lam, None, self.boundary, self.padding, self.num_tapers, plan)

    def extra_repr(self) -> str:
        return f"lam={self.lam}, boundary={self.boundary!r}" + (", keep_estimate=True" if self.keep_estimate else "")


class TLSDeblur(nn.Module):
    """The unrolled TLS network of the paper: ``forward(blurred, kernel) → [f⁰, …, f^N]``.

    Args:
        num_iters: ``N`` learned stages (4 in the paper).
        lambdas: ``(λ⁽⁰⁾, λ)``: ``λ⁽⁰⁾`` for the initial f-step and ``λ`` for every stage (paper:
            ``(0.005, 0.5)``), or ``N + 1`` values, one per f-step.
        denoiser_depth, denoiser_width: :class:`imuedge.DnCNN` sizes per stage.
        unet_widths: :class:`imuedge.DualPathUNet` encoder widths per stage.
        batch_norm: batch normalisation in both networks.
        residual_denoiser: DnCNN residual learning (``z = f − net(f)``).
        boundary, padding, num_tapers: boundary handling of every f-step (see
            :mod:`imuedge.deconv.fft`).
        zero_init: zero-initialise the last layer of every DnCNN and DP-UNet, so that an untrained
            stage is a plain f-step with ``z = f`` and ``u = 0`` (it cannot make the estimate
            worse); ``False`` is the orthogonal initialisation of Nan & Ji everywhere.
        learn_lambdas: learn every ``λ`` (as ``exp(ρ)``, starting at ``lambdas``; :class:`LearnableLambda`).
        keep_estimate: every stage adds the residual to its ``u`` (:class:`TLSStage`): with
            ``zero_init`` the untrained network returns ``f⁰`` from every stage, so training starts at
            the training-free deconvolution and each stage can only add to it.
        fast_fft: pad every f-step's grid further, below and to the right, to a fast FFT size
            (:func:`imuedge.deconv.fstep_plan`): 2–3 × faster FFTs on sizes such as 321 × 481, a
            slightly different solution near the borders. Training crops of 128² padded by 64
            are already a fast size.

    Shape:
        ``blurred (B, 1, H, W)``, ``kernel (B, 1, k, k)`` or ``(1, 1, k, k)`` → a list of ``N + 1``
        tensors ``(B, 1, H, W)``; the last is the output. ``H, W ≥ 8``. Grayscale only: convert RGB
        first, e.g. with :func:`kornia.color.rgb_to_grayscale`.

    Examples:
        >>> net = TLSDeblur.from_preset("small", num_iters=2)
        >>> estimates = net(torch.rand(1, 1, 32, 32), torch.full((1, 1, 5, 5), 1 / 25))
        >>> len(estimates), estimates[-1].shape
        (3, torch.Size([1, 1, 32, 32]))
    """

    def __init__(
        self,
        num_iters: int = 4,
        lambdas: Sequence[float] = (0.005, 0.5),
        denoiser_depth: int = 17,
        denoiser_width: int = 64,
        unet_widths: Sequence[int] = (64, 128, 256, 256),
        batch_norm: bool = True,
        residual_denoiser: bool = True,
        boundary: str = "taper",
        padding: int | None = None,
        num_tapers: int = 3,
        zero_init: bool = True,
        learn_lambdas: bool = False,
        fast_fft: bool = False,
        keep_estimate: bool = False,
    ):
        super().__init__()
        check_int("num_iters", num_iters, 0)
        check_choice("boundary", boundary, BOUNDARIES)
        check_int("num_tapers", num_tapers, 0)
        lambdas = tuple(lambdas)
        if len(lambdas) == 2:
            lambdas = (lambdas[0],) + (lambdas[1],) * num_iters
        if len(lambdas) != num_iters + 1:
            raise ValueError(f"lambdas must hold 2 or num_iters + 1 = {num_iters + 1} values, got {len(lambdas)}")
        self.lambdas = tuple(check_number("lambdas", value) for value in lambdas)
        self.num_iters = num_iters
        self.boundary = boundary
        self.padding = padding
        self.num_tapers = num_tapers
        self.zero_init = bool(zero_init)
        self.learn_lambdas = bool(learn_lambdas)
        self.fast_fft = bool(fast_fft)
        self.keep_estimate = bool(keep_estimate)
        self.initial_lambda = LearnableLambda(self.lambdas[0], learn_lambdas)
        self.stages = nn.ModuleList(
            TLSStage(
                DnCNN(
                    depth=denoiser_depth,
                    width=denoiser_width,
                    batch_norm=batch_norm,
                    residual=residual_denoiser,
                    zero_last=zero_init,
                ),
                DualPathUNet(widths=unet_widths, batch_norm=batch_norm, zero_last=zero_init),
                lam=lam,
                boundary=boundary,
                padding=padding,
                num_tapers=num_tapers,
                learn_lambda=learn_lambdas,
                keep_estimate=keep_estimate,
            )
            for lam in self.lambdas[1:]
        )

    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> TLSDeblur:
        """Build a preset of :data:`TLS_PRESETS` (``"paper"`` or ``"small"``), with any argument overridden."""
        check_choice("name", name, tuple(TLS_PRESETS))
        return cls(**{**TLS_PRESETS[name], **overrides})

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> list[torch.Tensor]:
        check_tensor("blurred", blurred)
        check_shape("blurred", blurred, ("B", 1, "H", "W"))
        check_kernel(kernel, blurred, "blurred")
        # Every f-step solves with the same kernel on the same grid: its spectra are computed once.
        plan = fstep_plan(blurred, kernel, None, self.boundary, self.padding, self.num_tapers, self.fast_fft)
        estimate = fft_deconv(blurred, kernel, lam=self.initial_lambda(), plan=plan)
        estimates = [estimate]
        for stage in self.stages:
            estimate = stage(blurred, kernel, estimate, plan)
            estimates.append(estimate)
        return estimates

    def extra_repr(self) -> str:
        return (
            f"num_iters={self.num_iters}, lambdas={self.lambdas}, boundary={self.boundary!r}, "
            f"zero_init={self.zero_init}, learn_lambdas={self.learn_lambdas}"
            + (", keep_estimate=True" if self.keep_estimate else "")
        )

    def current_lambdas(self) -> list[float]:
        """Every f-step's ``λ`` now (the learned values when ``learn_lambdas``)."""
        return [weight.current() for weight in (self.initial_lambda, *(stage.lam_weight for stage in self.stages))]
