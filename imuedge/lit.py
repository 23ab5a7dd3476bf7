"""``DeblurEdgeModule``: TLSDeblur + CannyEdgeHead + the selected loss, as a LightningModule.

It is built from primitive hyperparameters only (preset names, numbers, plain dicts), so a
checkpoint reloads with Lightning's defaults (``torch.load(weights_only=True)``):
``DeblurEdgeModule.load_from_checkpoint(path)``.

Logged metrics: ``train/loss``; ``val/loss``, ``val/psnr`` (last stage, dB), ``val/edge_f`` (a
quick pixel F-measure of the binary Canny edges of the last stage with a 2-pixel tolerance
against the ground truth; not the BSDS benchmark, which ``imuedge.metrics`` implements),
``val/psnr_blurred`` and ``val/edge_f_blurred`` (the same for the input), and all of them under
``test/``. On each validation epoch an example panel (blurred, every stage, sharp, soft edges of
the output, ground-truth edges) is written as a PNG under ``<run>/panels`` and, with a
TensorBoard logger, logged as an image.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import lightning as L
import numpy as np
import torch
import torch.nn.functional as F

from imuedge.deconv import TLSDeblur
from imuedge.edges import CannyEdgeHead
from imuedge.io import atomic_path
from imuedge.losses import LOSS_MODES, DeblurLoss


def psnr(estimate: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean PSNR in dB of images in [0, 1] (the estimate is clamped first), ``(B, C, H, W)`` → scalar."""
    mse = (estimate.clamp(0, 1) - target).pow(2).flatten(1).mean(1).clamp_min(1e-10)
    return (10 * torch.log10(1 / mse)).mean()


def tolerant_f_measure(edges: torch.Tensor, truth: torch.Tensor, tolerance: int = 2) -> torch.Tensor:
    """Pixel F-measure of binary ``edges`` vs ``truth > 0`` with a square tolerance, over the batch."""
    size = 2 * tolerance + 1
    predicted, target = edges > 0.5, truth > 0
    near_truth = F.max_pool2d(target.float(), size, stride=1, padding=tolerance) > 0
    near_edges = F.max_pool2d(predicted.float(), size, stride=1, padding=tolerance) > 0
    precision = (predicted & near_truth).sum() / predicted.sum().clamp_min(1)
    recall = (target & near_edges).sum() / target.sum().clamp_min(1)
    return 2 * precision * recall / (precision + recall).clamp_min(1e-12)


class DeblurEdgeModule(L.LightningModule):
    """The paper's method as a LightningModule.

    Args:
        model: ``TLSDeblur`` preset name (``"small"`` or ``"paper"``).
        model_overrides: ``TLSDeblur`` arguments that replace the preset's (e.g. ``num_iters``).
        loss: ``"none"`` (eq. 12), ``"output"`` or ``"all"`` (eq. 14).
        mu: weight of intermediate stages. balance: HED class balancing of the edge BCE.
        image_weight: weight of eq. (12) added to an edge loss (0 in the paper).
        edge_head: ``CannyEdgeHead`` arguments (thresholds in Kornia 0.9 units).
        lr: Adam learning rate (paper 1e-4). weight_decay: Adam weight decay.
        panel_every: write an example panel every this many validation epochs (0: never).

    Shape:
        ``forward(blurred (B, 1, H, W), kernel (B, 1, k, k))`` → list of ``N + 1`` estimates.
    """

    def __init__(
        self,
        model: str = "small",
        model_overrides: dict[str, Any] | None = None,
        loss: str = "all",
        mu: float = 0.8,
        balance: bool = False,
        image_weight: float = 0.0,
        edge_head: dict[str, Any] | None = None,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        panel_every: int = 1,
    ):
        super().__init__()
        if loss not in LOSS_MODES:
            raise ValueError(f"loss must be one of {list(LOSS_MODES)}, got {loss!r}")
        self.save_hyperparameters()
        self.net = TLSDeblur.from_preset(model, **(model_overrides or {}))
        self.edge_head = CannyEdgeHead(**(edge_head or {}))
        self.criterion = DeblurLoss(loss, head=self.edge_head, mu=mu, balance=balance, image_weight=image_weight)

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> list[torch.Tensor]:
        return self.net(blurred, kernel)

    def _shared_step(self, batch: dict, stage: str) -> tuple[torch.Tensor, list[torch.Tensor]]:
        estimates = self(batch["blurred"], batch["kernel"])
        loss = self.criterion(estimates, batch["sharp"], batch["edges"])
        size = batch["blurred"].shape[0]
        on_step = stage == "train"
        self.log(f"{stage}/loss", loss, on_step=on_step, on_epoch=True, prog_bar=True, batch_size=size, sync_dist=True)
        if stage != "train":
            with torch.no_grad():
                self.log(f"{stage}/psnr", psnr(estimates[-1], batch["sharp"]), batch_size=size, sync_dist=True)
                blurred_psnr = psnr(batch["blurred"], batch["sharp"])
                self.log(f"{stage}/psnr_blurred", blurred_psnr, batch_size=size, sync_dist=True)
                edges = self.edge_head.binary(estimates[-1].clamp(0, 1))
                self.log(f"{stage}/edge_f", tolerant_f_measure(edges, batch["edges"]), batch_size=size, sync_dist=True)
                reference = tolerant_f_measure(self.edge_head.binary(batch["blurred"]), batch["edges"])
                self.log(f"{stage}/edge_f_blurred", reference, batch_size=size, sync_dist=True)
        return loss, estimates

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._shared_step(batch, "train")[0]

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        _, estimates = self._shared_step(batch, "val")
        every = self.hparams.panel_every
        if batch_idx == 0 and every and self.current_epoch % every == 0 and self.global_rank == 0:
            self._write_panel(batch, estimates)

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._shared_step(batch, "test")

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        output = self(batch["blurred"], batch["kernel"])[-1].clamp(0, 1)
        return {"deblurred": output, "edges": self.edge_head.binary(output), "edge_probability": self.edge_head(output)}

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)

    @torch.no_grad()
    def _write_panel(self, batch: dict, estimates: list[torch.Tensor]) -> None:
        """One row per example (at most 2): blurred, f⁰ … f^N, sharp, soft edges of f^N, ground truth."""
        rows = []
        for i in range(min(2, batch["blurred"].shape[0])):
            tiles = [batch["blurred"][i], *(e[i].clamp(0, 1) for e in estimates), batch["sharp"][i]]
            tiles += [self.edge_head(estimates[-1][i : i + 1].clamp(0, 1))[0], batch["edges"][i]]
            rows.append(torch.cat([t[:1] for t in tiles], dim=-1))
        panel = torch.cat(rows, dim=-2)[0].float().cpu().numpy()
        # Not trainer.log_dir: under DDP it is a collective, and only rank 0 gets here.
        folder = Path(self.trainer.default_root_dir) / "panels"
        with atomic_path(folder / f"val_epoch{self.current_epoch:03d}.png") as tmp:
            cv2.imwrite(str(tmp), (np.clip(panel, 0, 1) * 255).astype(np.uint8))
        experiment = getattr(self.logger, "experiment", None)
        if hasattr(experiment, "add_image"):
            experiment.add_image("val/panel", torch.from_numpy(panel)[None], self.global_step)
