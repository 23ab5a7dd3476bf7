"""``DeblurEdgeModule``: TLSDeblur + CannyEdgeHead + the selected loss, as a LightningModule.

Every deblurring method that ``imuedge-train`` trains (this one and the competitors of
:mod:`imuedge.competitors`) derives from :class:`DeblurModule`, which gives them the same
validation/test metrics, example panels, ``predict_step`` and a checkpoint tag naming the method
family, so :func:`load_module` reloads any of them from its checkpoint alone.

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

import importlib
from pathlib import Path
from typing import Any, ClassVar

import cv2
import lightning as L
import numpy as np
import torch
import torch.nn.functional as F

from imuedge.deconv import TLSDeblur
from imuedge.edges import CannyEdgeHead
from imuedge.io import atomic_path
from imuedge.losses import LOSS_MODES, DeblurLoss
from imuedge.quality import psnr


def tolerant_f_measure(edges: torch.Tensor, truth: torch.Tensor, tolerance: int = 2) -> torch.Tensor:
    """Pixel F-measure of binary ``edges`` vs ``truth > 0`` with a square tolerance, over the batch."""
    size = 2 * tolerance + 1
    predicted, target = edges > 0.5, truth > 0
    near_truth = F.max_pool2d(target.float(), size, stride=1, padding=tolerance) > 0
    near_edges = F.max_pool2d(predicted.float(), size, stride=1, padding=tolerance) > 0
    precision = (predicted & near_truth).sum() / predicted.sum().clamp_min(1)
    recall = (target & near_edges).sum() / target.sum().clamp_min(1)
    return 2 * precision * recall / (precision + recall).clamp_min(1e-12)


#: Method family → ``module:Class`` of its LightningModule (the ``family`` of ``conf/model``).
MODULE_FAMILIES: dict[str, str] = {
    "tls": "imuedge.lit:DeblurEdgeModule",
    "ircnn": "imuedge.competitors.training:IRCNNModule",
    "fdn": "imuedge.competitors.training:FDNModule",
    "deblurgan_v2": "imuedge.competitors.training:DeblurGANv2Module",
}
_FAMILY_KEY = "imuedge_family"


def module_class(family: str) -> type[DeblurModule]:
    """The LightningModule class of a method family (a key of :data:`MODULE_FAMILIES`)."""
    if family not in MODULE_FAMILIES:
        raise ValueError(f"family must be one of {list(MODULE_FAMILIES)}, got {family!r}")
    module_name, class_name = MODULE_FAMILIES[family].split(":")
    return getattr(importlib.import_module(module_name), class_name)


def read_checkpoint(checkpoint: str | Path) -> dict[str, Any]:
    """The stored dictionary of a checkpoint file, or a one-line ``ValueError`` saying it is not one.

    A truncated download or a text file named ``.ckpt`` makes ``torch.load`` fail with advice about
    zip serialisation that does not apply; this names the file and what it holds instead.
    """
    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(path)!r} is not an existing .ckpt file")
    try:
        stored = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception as error:  # torch raises RuntimeError, UnpicklingError, EOFError, … for a bad file
        raise ValueError(
            f"checkpoint {str(path)!r} is not a readable PyTorch checkpoint ({type(error).__name__}); "
            "is it a complete .ckpt written by imuedge-train?"
        ) from None
    if not isinstance(stored, dict) or "state_dict" not in stored:
        raise ValueError(f"checkpoint {str(path)!r} holds no state_dict: not an imuedge-train checkpoint")
    return stored


def load_module(checkpoint: str | Path, map_location: str | torch.device = "cpu", **hparams: Any) -> DeblurModule:
    """Reload any ``imuedge-train`` checkpoint as its own LightningModule class, in eval mode.

    The class comes from the family tag :class:`DeblurModule` writes into every checkpoint
    (checkpoints without one are ``DeblurEdgeModule``'s). ``hparams`` replace stored
    hyperparameters that do not change the weights' shapes, e.g. IRCNN's ``final_sigma``.
    """
    path = Path(checkpoint)
    stored = read_checkpoint(path)  # names a missing or unreadable file
    family = stored.get(_FAMILY_KEY, "tls")
    return module_class(family).load_from_checkpoint(path, map_location=map_location, **hparams).eval()


def column_labels(labels: list[str], tile_width: int, height: int = 16) -> np.ndarray:
    """A white strip of ``height`` rows with ``labels`` written centred over tiles of ``tile_width``."""
    strip = np.full((height, tile_width * len(labels)), 255, dtype=np.uint8)  # putText draws on 8-bit images
    scale = min(0.4, tile_width / 260)
    for index, label in enumerate(labels):
        (width, _), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        x = index * tile_width + max(0, (tile_width - width) // 2)
        cv2.putText(strip, label, (x, height - 4), cv2.FONT_HERSHEY_SIMPLEX, scale, 0, 1, cv2.LINE_AA)
    return strip.astype(np.float32) / 255


class DeblurModule(L.LightningModule):
    """What every trained deblurring method shares: metrics, panels, prediction, checkpoint tag.

    A subclass sets ``family`` (a key of :data:`MODULE_FAMILIES`) and ``self.edge_head`` (a
    :class:`CannyEdgeHead`, used for the edge metrics, panels and predictions), and implements
    ``forward(blurred, kernel) → list of estimates`` (the last one is the result),
    ``training_step`` and :meth:`evaluation_loss` (logged as ``val/loss`` and ``test/loss``, which
    the best checkpoint monitors).
    """

    family: ClassVar[str] = ""
    edge_head: CannyEdgeHead

    def evaluation_loss(self, estimates: list[torch.Tensor], batch: dict) -> torch.Tensor:
        raise NotImplementedError

    def log_training_loss(self, loss: torch.Tensor, batch_size: int) -> None:
        """Log ``train/loss`` per step and per epoch (on the progress bar), as every method does."""
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True, batch_size=batch_size, sync_dist=True)

    def configure_optimizers(self) -> torch.optim.Optimizer:
        """Adam over every parameter with the module's ``lr`` and ``weight_decay`` hyperparameters."""
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)

    def _evaluate(self, batch: dict, stage: str) -> list[torch.Tensor]:
        estimates = self(batch["blurred"], batch["kernel"])
        loss = self.evaluation_loss(estimates, batch)
        size = batch["blurred"].shape[0]
        self.log(f"{stage}/loss", loss, on_epoch=True, prog_bar=True, batch_size=size, sync_dist=True)
        with torch.no_grad():
            self.log(f"{stage}/psnr", psnr(estimates[-1], batch["sharp"]), batch_size=size, sync_dist=True)
            blurred_psnr = psnr(batch["blurred"], batch["sharp"])
            self.log(f"{stage}/psnr_blurred", blurred_psnr, batch_size=size, sync_dist=True)
            edges = self.edge_head.binary(estimates[-1].clamp(0, 1))
            self.log(f"{stage}/edge_f", tolerant_f_measure(edges, batch["edges"]), batch_size=size, sync_dist=True)
            reference = tolerant_f_measure(self.edge_head.binary(batch["blurred"]), batch["edges"])
            self.log(f"{stage}/edge_f_blurred", reference, batch_size=size, sync_dist=True)
        return estimates

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        estimates = self._evaluate(batch, "val")
        every = self.hparams.get("panel_every", 1)
        if batch_idx == 0 and every and self.current_epoch % every == 0 and self.global_rank == 0:
            self._write_panel(batch, estimates)

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._evaluate(batch, "test")

    def predict_step(self, batch: dict, batch_idx: int = 0) -> dict[str, torch.Tensor]:
        output = self(batch["blurred"], batch["kernel"])[-1].clamp(0, 1)
        return {"deblurred": output, "edges": self.edge_head.binary(output), "edge_probability": self.edge_head(output)}

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[_FAMILY_KEY] = self.family

    @torch.no_grad()
    def _write_panel(self, batch: dict, estimates: list[torch.Tensor]) -> None:
        """One row per example (at most 2): blurred, every estimate, sharp, soft edges of the last, ground truth."""
        rows = []
        for i in range(min(2, batch["blurred"].shape[0])):
            tiles = [batch["blurred"][i], *(e[i].clamp(0, 1) for e in estimates), batch["sharp"][i]]
            tiles += [self.edge_head(estimates[-1][i : i + 1].clamp(0, 1))[0], batch["edges"][i]]
            rows.append(torch.cat([t[:1] for t in tiles], dim=-1))
        panel = torch.cat(rows, dim=-2)[0].float().cpu().numpy()
        count = len(estimates)
        labels = ["blurred", *(f"stage {n + 1}" for n in range(count - 1)), "output", "sharp", "edges (output)",
                  "edges (truth)"]  # fmt: skip
        panel = np.concatenate([column_labels(labels, batch["blurred"].shape[-1]), panel], axis=0)
        # Not trainer.log_dir: under DDP it is a collective, and only rank 0 gets here.
        folder = Path(self.trainer.default_root_dir) / "panels"
        with atomic_path(folder / f"val_epoch{self.current_epoch:03d}.png") as tmp:
            cv2.imwrite(str(tmp), (np.clip(panel, 0, 1) * 255).astype(np.uint8))
        experiment = getattr(self.logger, "experiment", None)
        if hasattr(experiment, "add_image"):
            experiment.add_image("val/panel", torch.from_numpy(panel)[None], self.global_step)


class DeblurEdgeModule(DeblurModule):
    """The paper's method as a LightningModule.

    Args:
        model: ``TLSDeblur`` preset name (``"small"`` or ``"paper"``).
        model_overrides: ``TLSDeblur`` arguments that replace the preset's (e.g. ``num_iters``).
        loss: ``"none"`` (eq. 12), ``"output"`` or ``"all"`` (eq. 14).
        mu: weight of intermediate stages. balance: HED class balancing of the edge BCE.
        image_weight: weight of eq. (12) added to an edge loss (0 in the paper).
        tolerance: pixels within which the edge loss matches edges (:func:`imuedge.losses.tolerant_edge_bce`;
            0, the paper's plain cross-entropy).
        edge_head: ``CannyEdgeHead`` arguments (thresholds in Kornia 0.9 units).
        lr: Adam learning rate (paper 1e-4). weight_decay: Adam weight decay.
        lambda_lr: learning rate of learned f-step weights (``model_overrides.learn_lambdas``,
            log-parametrised); ``None`` = ``lr``. Each Adam step moves ``log λ`` by about this much.
        panel_every: write an example panel every this many validation epochs (0: never).

    Shape:
        ``forward(blurred (B, 1, H, W), kernel (B, 1, k, k))`` → list of ``N + 1`` estimates.
    """

    family = "tls"

    def __init__(
        self,
        model: str = "small",
        model_overrides: dict[str, Any] | None = None,
        loss: str = "all",
        mu: float = 0.8,
        balance: bool = False,
        image_weight: float = 0.0,
        edge_head: dict[str, Any] | None = None,
        tolerance: int = 0,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        panel_every: int = 1,
        lambda_lr: float | None = None,
    ):
        super().__init__()
        if loss not in LOSS_MODES:
            raise ValueError(f"loss must be one of {list(LOSS_MODES)}, got {loss!r}")
        self.save_hyperparameters()
        self.net = TLSDeblur.from_preset(model, **(model_overrides or {}))
        self.edge_head = CannyEdgeHead(**(edge_head or {}))
        self.criterion = DeblurLoss(
            loss, head=self.edge_head, mu=mu, balance=balance, image_weight=image_weight, tolerance=tolerance
        )

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> list[torch.Tensor]:
        return self.net(blurred, kernel)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        estimates = self(batch["blurred"], batch["kernel"])
        loss = self.criterion(estimates, batch["sharp"], batch["edges"])
        self.log_training_loss(loss, batch["blurred"].shape[0])
        return loss

    def evaluation_loss(self, estimates: list[torch.Tensor], batch: dict) -> torch.Tensor:
        return self.criterion(estimates, batch["sharp"], batch["edges"])

    def configure_optimizers(self) -> torch.optim.Optimizer:
        lambda_lr = self.hparams.get("lambda_lr")
        if lambda_lr is None:
            return super().configure_optimizers()
        # The learned λ (LearnableLambda.log_value) get their own rate and no weight decay.
        others, lambdas = [], []
        for name, parameter in self.named_parameters():
            (lambdas if name.endswith("log_value") else others).append(parameter)
        groups = [{"params": others, "weight_decay": self.hparams.weight_decay},
                  {"params": lambdas, "lr": lambda_lr, "weight_decay": 0.0}]  # fmt: skip
        return torch.optim.Adam(groups, lr=self.hparams.lr)
