"""The competitors as LightningModules: what ``imuedge-train model=ircnn|fdn|deblurgan_v2`` trains.

The networks live in :mod:`imuedge.competitors.fdn`, :mod:`~imuedge.competitors.ircnn` and
:mod:`~imuedge.competitors.deblurgan_v2`, which do not import Lightning, so that using a network
(``from imuedge.competitors import FDN``) stays cheap; each module here wraps one of them with its
training schedule, losses and logging, on the shared :class:`imuedge.lit.DeblurModule`.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from imuedge._checks import check_image, check_int, check_number
from imuedge.competitors.deblurgan_v2 import (
    ContentLoss,
    DeblurGANv2Generator,
    DoubleScaleDiscriminator,
    RelativisticLSLoss,
)
from imuedge.competitors.fdn import FDN, negative_psnr
from imuedge.competitors.ircnn import IRCNNDeblur
from imuedge.deconv.fft import batch_weight
from imuedge.lit import DeblurModule, adam


class FDNModule(DeblurModule):
    """FDN as a LightningModule, trained greedily stage by stage, then jointly.

    The phase comes from ``self.global_step`` alone (:meth:`schedule`), so a resumed run continues
    the same schedule: for the first ``T · greedy_steps`` optimiser steps stage
    ``s = step // greedy_steps + 1`` is trained on ``−PSNR(x_s)`` with stages ``< s`` run without
    gradient; afterwards all stages are trained on ``−PSNR(x_T)``. One Adam optimiser holds every
    parameter: stages without a gradient in a step are left as they are.

    Args:
        preset: :attr:`FDN.PRESETS` name. overrides: :class:`FDN` arguments replacing the preset's.
        lr: Adam learning rate (1e-3, Keras' default; the original's value is not documented).
        weight_decay: Adam weight decay.
        edge_head: :class:`imuedge.edges.CannyEdgeHead` arguments (metrics and panels only).
        panel_every: write an example panel every this many validation epochs (0: never).
        greedy_steps: optimiser steps per stage in the greedy phase (0: joint training only).
        noise_std: the noise std of the data (``[0, 1]`` units), the input of every ``ω_t``.

    Shape:
        ``forward(blurred (B, 1, H, W), kernel (B, 1, k, k))`` → list of ``T`` estimates.

    Examples:
        >>> module = FDNModule(overrides={"num_stages": 2, "cnn_width": 4, "cnn_depth": 1}, greedy_steps=10)
        >>> module.schedule(0), module.schedule(15), module.schedule(20)
        ((1, 0), (2, 1), (2, 0))
    """

    family = "fdn"

    def __init__(
        self,
        preset: str = "small",
        overrides: dict[str, Any] | None = None,
        lr: float = 1e-3,
        weight_decay: float = 0.0,
        edge_head: dict[str, Any] | None = None,
        panel_every: int = 1,
        greedy_steps: int = 64,
        noise_std: float = 0.01,
    ):
        super().__init__(edge_head)
        check_int("greedy_steps", greedy_steps, 0)
        batch_weight(noise_std, torch.zeros(1), "noise_std")
        self.save_hyperparameters()
        self.net = FDN.from_preset(preset, **(overrides or {}))

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> list[torch.Tensor]:
        return self.net(blurred, kernel, noise_std=self.hparams.noise_std)

    def schedule(self, step: int) -> tuple[int, int]:
        """``(stages to run, stages frozen)`` at optimiser step ``step``; the loss is on the last run."""
        total, per_stage = self.net.num_stages, self.hparams.greedy_steps
        if step < total * per_stage:
            stage = step // per_stage + 1
            return stage, stage - 1
        return total, 0

    def training_loss(self, batch: dict, step: int) -> torch.Tensor:
        """The loss of the schedule's phase at ``step``: ``−PSNR`` of the last stage it runs."""
        stages, frozen = self.schedule(step)
        outputs = self.net(
            batch["blurred"], batch["kernel"], self.hparams.noise_std, num_stages=stages, frozen_stages=frozen
        )
        return negative_psnr(outputs[-1], batch["sharp"])

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        loss = self.training_loss(batch, self.global_step)
        size = batch["blurred"].shape[0]
        self.log_training_loss(loss, size)
        self.log("train/stage", float(self.schedule(self.global_step)[0]), on_step=True, batch_size=size)
        return loss

    def evaluation_loss(self, estimates: list[torch.Tensor], batch: dict) -> torch.Tensor:
        return negative_psnr(estimates[-1], batch["sharp"])


class IRCNNModule(DeblurModule):
    """IRCNN as a LightningModule: trains the denoisers on noisy clean images, validates HQS deblurring.

    Each training step draws one denoiser uniformly and, per image, a noise level uniform in that
    denoiser's band, adds Gaussian noise to ``batch["sharp"]`` and minimises the MSE of the
    denoised image (the original's training; only the drawn denoiser gets gradients, so under DDP
    use ``strategy="ddp_find_unused_parameters_true"``). ``val/loss`` is the MSE of the full HQS
    deblurring of ``batch["blurred"]`` with ``batch["kernel"]``.

    Deviations from the original: x-step with replicate padding + edgetaper instead of circular
    boundaries; "small" preset with 5 bands of 10 and 24 channels; no batch normalisation by
    default; Adam at a constant ``lr`` (DnCNN-style 1e-3; the original decays it to 1e-4, which a
    Lightning scheduler can add).

    Args:
        preset: :class:`IRCNNDeblur` preset (``"small"`` or ``"paper"``).
        overrides: :class:`IRCNNDeblur` arguments that replace the preset's (not ``noise_std`` or
            ``final_sigma``, which are arguments here).
        lr: Adam learning rate. weight_decay: Adam weight decay.
        edge_head: ``CannyEdgeHead`` arguments.
        panel_every: write an example panel every this many validation epochs (0: never).
        noise_std: noise std of the blurred images ([0, 1] units), sets the HQS schedule.
        final_sigma: last denoiser level of the schedule (8-bit units); ``None`` = ``clamp(255 noise_std, 1, 15)``.

    Shape:
        ``forward(blurred (B, 1, H, W), kernel (B, 1, k, k))`` → list of 2 estimates.

    Examples:
        >>> module = IRCNNModule(overrides={"width": 4, "num_iters": 2})
        >>> blurred, kernel = torch.rand(1, 1, 16, 16), torch.full((1, 1, 3, 3), 1 / 9)
        >>> len(module(blurred, kernel))
        2
    """

    family = "ircnn"

    def __init__(
        self,
        preset: str = "small",
        overrides: dict[str, Any] | None = None,
        lr: float = 1e-3,
        weight_decay: float = 0.0,
        edge_head: dict[str, Any] | None = None,
        panel_every: int = 1,
        noise_std: float = 0.01,
        final_sigma: float | None = None,
    ):
        super().__init__(edge_head)
        self.save_hyperparameters()
        overrides = dict(overrides or {})
        for name in ("noise_std", "final_sigma"):
            if name in overrides:
                raise ValueError(f"overrides must not set {name!r}: pass it as the module argument {name}=")
        self.net = IRCNNDeblur.from_preset(preset, noise_std=noise_std, final_sigma=final_sigma, **overrides)

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> list[torch.Tensor]:
        return self.net(blurred, kernel)

    def noisy_training_pair(self, sharp: torch.Tensor) -> tuple[int, torch.Tensor, torch.Tensor]:
        """Draw a denoiser and per-image noise levels in its band (torch RNG); return ``(index, sigmas_255, noisy)``.

        ``sigmas_255`` is ``(B,)``, uniform in the band ``(low, high]``; ``noisy = sharp + σ / 255 · N(0, 1)``.
        """
        check_image("sharp", sharp)
        bank = self.net.denoisers
        index = int(torch.randint(len(bank), (1,)).item())
        low, high = bank.band(index)
        # high − (high − low) · U with U in [0, 1) lies in (low, high], the band denoiser `index` serves.
        sigmas = high - (high - low) * torch.rand(sharp.shape[0], device=sharp.device, dtype=sharp.dtype)
        noise = torch.randn_like(sharp) * (sigmas / 255.0).reshape(-1, 1, 1, 1)
        return index, sigmas, sharp + noise

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        sharp = batch["sharp"]
        index, _, noisy = self.noisy_training_pair(sharp)
        loss = F.mse_loss(self.net.denoisers[index](noisy), sharp)
        self.log_training_loss(loss, sharp.shape[0])
        return loss

    def evaluation_loss(self, estimates: list[torch.Tensor], batch: dict) -> torch.Tensor:
        return F.mse_loss(estimates[-1], batch["sharp"])


class DeblurGANv2Module(DeblurModule):
    """DeblurGAN-v2 as a LightningModule: a GAN trained with manual optimisation, D step then G step.

    Each training step runs the generator once; the discriminator step minimises
    ``adv_lambda · D loss`` (the original scales it too) on the detached output; the generator
    step then minimises ``content + adv_lambda · adversarial`` through the updated discriminator.
    ``toggle_optimizer`` keeps each backward to its own network's parameters. Lightning counts
    both optimiser steps in ``global_step`` (two per batch).

    Logged: ``train/loss`` (the generator loss), ``train/d_loss`` (the D loss before the
    ``adv_lambda`` scaling), ``train/adv``, ``train/content``. ``evaluation_loss`` is the content loss.

    Args:
        preset: ``"small"`` or ``"paper"``, for :class:`DeblurGANv2Generator` and
            :class:`DoubleScaleDiscriminator`.
        overrides: generator arguments replacing the preset's (e.g. ``{"width_mult": 0.25}``).
        lr: Adam learning rate of both networks (original 1e-4). weight_decay: Adam weight decay.
        edge_head: ``CannyEdgeHead`` arguments (metrics and panels).
        panel_every: write an example panel every this many validation epochs (0: never).
        discriminator_overrides: discriminator arguments replacing the preset's (e.g. ``{"ndf": 8}``).
        adv_lambda: adversarial weight (released config 0.001; the paper says 0.01).
        pixel_weight, gradient_weight: :class:`ContentLoss` weights.
        pool_size: :class:`RelativisticLSLoss` pool size (original 50).

    Shape:
        ``forward(blurred (B, 1, H, W), kernel)`` → ``[output (B, 1, H, W)]``; the kernel is ignored.

    Examples:
        >>> module = DeblurGANv2Module(overrides={"width_mult": 0.25}, discriminator_overrides={"ndf": 4})
        >>> module(torch.rand(1, 1, 40, 40), None)[-1].shape
        torch.Size([1, 1, 40, 40])
    """

    family = "deblurgan_v2"

    def __init__(
        self,
        preset: str = "small",
        overrides: dict[str, Any] | None = None,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        edge_head: dict[str, Any] | None = None,
        panel_every: int = 1,
        discriminator_overrides: dict[str, Any] | None = None,
        adv_lambda: float = 0.001,
        pixel_weight: float = 0.5,
        gradient_weight: float = 0.25,
        pool_size: int = 50,
    ):
        super().__init__(edge_head)
        check_number("lr", lr)
        check_number("weight_decay", weight_decay, inclusive=True)
        check_number("adv_lambda", adv_lambda, inclusive=True)
        self.save_hyperparameters()
        self.automatic_optimization = False
        self.generator = DeblurGANv2Generator.from_preset(preset, **(overrides or {}))
        self.discriminator = DoubleScaleDiscriminator.from_preset(
            preset, in_channels=self.generator.channels, **(discriminator_overrides or {})
        )
        # One pair of pools per discriminator (the original deep-copies its criterion for the full D).
        self.adversarial = nn.ModuleList([RelativisticLSLoss(pool_size) for _ in range(2)])
        self.content_loss = ContentLoss(pixel_weight, gradient_weight)

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor | None = None) -> list[torch.Tensor]:
        return self.generator(blurred, kernel)

    def discriminator_step(self, fake: torch.Tensor, sharp: torch.Tensor, optimizer) -> torch.Tensor:
        """One Adam step of the discriminators on ``adv_lambda · D loss``; returns the unscaled D loss."""
        self.toggle_optimizer(optimizer)
        size = sharp.shape[0]
        # Real and fake in one batch: both discriminators are per-sample (instance norm only).
        predictions = self.discriminator(torch.cat([sharp, fake.detach()]))
        losses = [
            criterion.discriminator_loss(scores[:size], scores[size:])
            for criterion, scores in zip(self.adversarial, predictions, strict=True)
        ]
        d_loss = sum(losses) / len(losses)
        optimizer.zero_grad(set_to_none=True)
        self.manual_backward(self.hparams.adv_lambda * d_loss)
        optimizer.step()
        self.untoggle_optimizer(optimizer)
        return d_loss.detach()

    def generator_step(self, fake: torch.Tensor, sharp: torch.Tensor, optimizer) -> dict[str, torch.Tensor]:
        """One Adam step of the generator on ``content + adv_lambda · adversarial``; returns the three losses."""
        self.toggle_optimizer(optimizer)
        with torch.no_grad():  # D(real) has no path to the generator
            real_scores = self.discriminator(sharp)
        fake_scores = self.discriminator(fake)
        adversarial = [
            criterion.generator_loss(real_score, fake_score)
            for criterion, real_score, fake_score in zip(self.adversarial, real_scores, fake_scores, strict=True)
        ]
        adv = sum(adversarial) / len(adversarial)
        content = self.content_loss(fake, sharp)
        g_loss = content + self.hparams.adv_lambda * adv
        optimizer.zero_grad(set_to_none=True)
        self.manual_backward(g_loss)
        optimizer.step()
        self.untoggle_optimizer(optimizer)
        return {"loss": g_loss.detach(), "adv": adv.detach(), "content": content.detach()}

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        generator_optimizer, discriminator_optimizer = self.optimizers()
        sharp = batch["sharp"]
        fake = self(batch["blurred"], batch.get("kernel"))[-1]
        d_loss = self.discriminator_step(fake, sharp, discriminator_optimizer)
        losses = self.generator_step(fake, sharp, generator_optimizer)
        size = sharp.shape[0]
        self.log_training_loss(losses["loss"], size)
        for name, value in (("d_loss", d_loss), ("adv", losses["adv"]), ("content", losses["content"])):
            self.log(f"train/{name}", value, on_step=True, on_epoch=True, batch_size=size, sync_dist=True)
        return losses["loss"]

    def evaluation_loss(self, estimates: list[torch.Tensor], batch: dict) -> torch.Tensor:
        return self.content_loss(estimates[-1], batch["sharp"])

    def configure_optimizers(self) -> list[torch.optim.Optimizer]:
        settings = {"lr": self.hparams.lr, "weight_decay": self.hparams.weight_decay}
        return [
            adam(self.generator.parameters(), **settings),
            adam(self.discriminator.parameters(), **settings),
        ]
