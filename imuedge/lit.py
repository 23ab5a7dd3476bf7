"""``DeblurEdgeModule``: TLSDeblur + CannyEdgeHead + the selected loss, as a LightningModule.

Every deblurring method that ``imuedge-train`` trains (this one and the competitors of
:mod:`imuedge.competitors`) derives from :class:`DeblurModule`, which gives them the same
validation/test metrics, example panels, ``predict_step`` and a checkpoint tag naming the method
family, so :func:`load_module` reloads any of them from its checkpoint alone.

Every one takes the same first arguments (``preset``, ``overrides``, ``lr``, ``weight_decay``,
``edge_head``, ``panel_every``) and then its own, all primitive (preset names, numbers, plain
dicts), so ``imuedge-train`` builds any of them with one ``hydra.utils.instantiate`` of its
``conf/model/*.yaml`` (``_target_``; :func:`build_module`) and a checkpoint reloads with
Lightning's defaults (``torch.load(weights_only=True)``): ``DeblurEdgeModule.load_from_checkpoint(path)``.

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

from imuedge.checkpoints import (
    CLASS_KEY,
    FAMILY_KEY,
    TLS_RENAMED_HPARAMS,
    checkpoint_family,
    read_checkpoint,
    rename_hparams,
)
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


#: Method family → ``module:Class`` of its LightningModule (the class's ``family``; the ``_target_``
#: of ``conf/model/*.yaml``). Checkpoints name their family, so a class may move without breaking them.
MODULE_FAMILIES: dict[str, str] = {
    "tls": "imuedge.lit:DeblurEdgeModule",
    "ircnn": "imuedge.competitors.training:IRCNNModule",
    "fdn": "imuedge.competitors.training:FDNModule",
    "deblurgan_v2": "imuedge.competitors.training:DeblurGANv2Module",
}


def module_class(family: str) -> type[DeblurModule]:
    """The LightningModule class of a method family (a key of :data:`MODULE_FAMILIES`)."""
    if family not in MODULE_FAMILIES:
        raise ValueError(f"family must be one of {list(MODULE_FAMILIES)}, got {family!r}")
    return _import_class(MODULE_FAMILIES[family])


def _import_class(path: str) -> type:
    module_name, class_name = path.split(":")
    return getattr(importlib.import_module(module_name), class_name)


def checkpoint_class(stored: dict[str, Any], source: str = "checkpoint") -> type[DeblurModule]:
    """The LightningModule class that wrote ``stored`` (a dictionary from :func:`read_checkpoint`).

    A family of :data:`MODULE_FAMILIES` gives its class there; any other method's checkpoint
    names its class (``module:Class``), whose module must be importable (on ``sys.path``).
    Checkpoints without a tag are ``DeblurEdgeModule``'s (written before the tag existed).
    """
    family = checkpoint_family(stored)
    if family in MODULE_FAMILIES:
        return module_class(family)
    path = stored.get(CLASS_KEY)
    if path is None:
        raise ValueError(f"{source} has family {family!r}, not one of {list(MODULE_FAMILIES)}, and names no class")
    try:
        cls = _import_class(path)
    except (ImportError, AttributeError, ValueError) as error:
        raise ValueError(f"{source} was written by {path!r}, which does not import here ({error})") from None
    if not (isinstance(cls, type) and issubclass(cls, DeblurModule)):
        raise ValueError(f"{source} names {path!r}, which is not an imuedge.lit.DeblurModule")
    return cls


def build_module(cfg: Any) -> DeblurModule:
    """The LightningModule a composed ``imuedge-train`` config describes: ``instantiate(cfg.model)``.

    ``cfg.model`` (a ``conf/model/*.yaml``) names the class in ``_target_`` and holds its
    arguments; ours takes the ``loss`` group's settings by interpolation. A new method is one
    class deriving from :class:`DeblurModule` and one such YAML.
    """
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    node = cfg.model
    if node.get("_target_") is None:
        raise ValueError("model has no _target_: a conf/model/*.yaml names its LightningModule class in _target_")
    try:
        module = instantiate(node, _convert_="all")
    except InstantiationException as error:
        # Hydra wraps the class's own one-line error (a bad argument) in three lines: raise the error itself.
        cause = error.__cause__ or error
        if isinstance(cause, ImportError | AttributeError):  # a misspelt _target_: its module or class
            raise ValueError(f"model._target_={node._target_!r} does not import here ({cause})") from None
        raise cause from None
    if not isinstance(module, DeblurModule):
        raise ValueError(f"model._target_={node._target_!r} is not an imuedge.lit.DeblurModule")
    return module


def load_module(checkpoint: str | Path, map_location: str | torch.device = "cpu", **hparams: Any) -> DeblurModule:
    """Reload any ``imuedge-train`` checkpoint as its own LightningModule class, in eval mode.

    The class comes from the family tag :class:`DeblurModule` writes into every checkpoint
    (checkpoints without one are ``DeblurEdgeModule``'s; :func:`checkpoint_class`). ``hparams``
    replace stored hyperparameters that do not change the weights' shapes, e.g. IRCNN's
    ``final_sigma``; hyperparameters under names a class used before are renamed
    (:attr:`DeblurModule.renamed_hparams`).
    """
    path = Path(checkpoint)
    stored = read_checkpoint(path)  # names a missing or unreadable file
    cls = checkpoint_class(stored, f"checkpoint {str(path)!r}")
    return cls._load_stored(path, stored, map_location=map_location, **hparams).eval()


def column_labels(labels: list[str], tile_width: int, height: int = 16) -> np.ndarray:
    """A white strip of ``height`` rows with ``labels`` written centred over tiles of ``tile_width``."""
    strip = np.full((height, tile_width * len(labels)), 255, dtype=np.uint8)  # putText draws on 8-bit images
    scale = min(0.4, tile_width / 260)
    for index, label in enumerate(labels):
        (width, _), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        x = index * tile_width + max(0, (tile_width - width) // 2)
        cv2.putText(strip, label, (x, height - 4), cv2.FONT_HERSHEY_SIMPLEX, scale, 0, 1, cv2.LINE_AA)
    return strip.astype(np.float32) / 255


def adam(params, **settings) -> torch.optim.Adam:
    """``torch.optim.Adam``, fused (one kernel per parameter) where every parameter is a float on CPU or CUDA.

    The same update to rounding; torch's default on CPU is a loop of about ten operations per parameter
    tensor, 9 ms of ours' (small preset, 329 tensors) training step against 2.4 ms fused.
    """
    params = list(params)
    tensors = [p for group in params for p in (group["params"] if isinstance(group, dict) else [group])]
    fused = all(p.is_floating_point() and p.device.type in ("cpu", "cuda") for p in tensors)
    return torch.optim.Adam(params, fused=fused or None, **settings)


class DeblurModule(L.LightningModule):
    """What every trained deblurring method shares: metrics, panels, prediction, checkpoint tag.

    A subclass sets ``family`` (a key of :data:`MODULE_FAMILIES`), passes its ``edge_head``
    argument to ``super().__init__`` (the :class:`CannyEdgeHead` of the edge metrics, panels and
    predictions, ``self.edge_head``), and implements ``forward(blurred, kernel) → list of
    estimates`` (the last one is the result), ``training_step`` and :meth:`evaluation_loss`
    (logged as ``val/loss`` and ``test/loss``, which the best checkpoint monitors).
    """

    family: ClassVar[str] = ""
    #: Old hyperparameter name → today's, for checkpoints written before a rename.
    renamed_hparams: ClassVar[dict[str, str]] = {}
    edge_head: CannyEdgeHead

    def __init__(self, edge_head: dict[str, Any] | None = None):
        super().__init__()
        self.edge_head = CannyEdgeHead(**(edge_head or {}))  # no parameters or buffers: the state dict is the net's

    @classmethod
    def upgrade_hparams(cls, hparams: dict[str, Any]) -> dict[str, Any]:
        """``hparams`` with the names of :attr:`renamed_hparams` replaced by today's."""
        return rename_hparams(hparams, cls.renamed_hparams)

    @classmethod
    def load_from_checkpoint(cls, checkpoint_path: str | Path, *args: Any, **kwargs: Any) -> DeblurModule:
        """Lightning's ``load_from_checkpoint``, which also reads checkpoints from before a renamed hyperparameter.

        Lightning drops stored hyperparameters that ``__init__`` does not take, so a renamed one
        would silently fall back to its default; here it is passed under today's name.
        """
        stored = read_checkpoint(checkpoint_path) if cls.renamed_hparams else {}
        return cls._load_stored(checkpoint_path, stored, *args, **kwargs)

    @classmethod
    def _load_stored(cls, checkpoint_path: str | Path, stored: dict, *args: Any, **kwargs: Any) -> DeblurModule:
        # load_from_checkpoint for a checkpoint already read (``stored``: its dictionary).
        hparams = stored.get(cls.CHECKPOINT_HYPER_PARAMS_KEY, {})
        renamed = cls.upgrade_hparams({k: v for k, v in hparams.items() if k in cls.renamed_hparams})
        return super().load_from_checkpoint(checkpoint_path, *args, **{**renamed, **cls.upgrade_hparams(kwargs)})

    def evaluation_loss(self, estimates: list[torch.Tensor], batch: dict) -> torch.Tensor:
        raise NotImplementedError

    def log_training_loss(self, loss: torch.Tensor, batch_size: int) -> None:
        """Log ``train/loss`` per step and per epoch (on the progress bar), as every method does."""
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True, batch_size=batch_size, sync_dist=True)

    def configure_optimizers(self) -> torch.optim.Optimizer:
        """Adam over every parameter with the module's ``lr`` and ``weight_decay`` hyperparameters."""
        return adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)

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
        checkpoint[FAMILY_KEY] = self.family
        cls = type(self)
        checkpoint[CLASS_KEY] = f"{cls.__module__}:{cls.__qualname__}"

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
        labels = [
            "blurred",
            *(f"stage {n + 1}" for n in range(count - 1)),
            "output",
            "sharp",
            "edges (output)",
            "edges (truth)",
        ]
        panel = np.concatenate([column_labels(labels, batch["blurred"].shape[-1]), panel], axis=0)
        # Not trainer.log_dir: under DDP it is a collective, and only rank 0 gets here.
        folder = Path(self.trainer.default_root_dir) / "panels"
        with atomic_path(folder / f"val_epoch{self.current_epoch:03d}.png") as tmp:
            cv2.imwrite(str(tmp), (np.clip(panel, 0, 1) * 255).astype(np.uint8))
        experiment = getattr(self.logger, "experiment", None)
        if hasattr(experiment, "add_image"):
            experiment.add_image("val/panel", torch.from_numpy(panel)[None], self.global_step)


def network_weights(path: str | Path) -> dict[str, torch.Tensor]:
    """A ``TLSDeblur`` state dict from ``path``: an imuedge checkpoint's ``net.`` weights, or a saved state dict."""
    from imuedge.checkpoints import network_state, read_checkpoint

    source = Path(path)
    if not source.is_file():
        raise FileNotFoundError(f"init_weights must name an existing weights file, got {str(path)!r}")
    if source.suffix == ".ckpt":
        weights = network_state(read_checkpoint(source))
        if not weights:
            raise ValueError(f"init_weights={source}: its state_dict holds no 'net.' weights (not ours)")
        return weights
    try:
        weights = torch.load(source, map_location="cpu", weights_only=True)
    except Exception as error:  # a truncated or foreign file
        raise ValueError(f"init_weights={source} is not a readable weights file ({type(error).__name__})") from None
    if not isinstance(weights, dict) or not all(isinstance(v, torch.Tensor) for v in weights.values()):
        raise ValueError(f"init_weights={source} holds no state dict of tensors")
    return weights


class DeblurEdgeModule(DeblurModule):
    """The paper's method as a LightningModule.

    Args:
        preset: ``TLSDeblur`` preset name (``"small"`` or ``"paper"``).
        overrides: ``TLSDeblur`` arguments that replace the preset's (e.g. ``num_iters``).
        loss: ``"none"`` (eq. 12), ``"output"`` or ``"all"`` (eq. 14).
        mu: weight of intermediate stages. balance: HED class balancing of the edge BCE.
        image_weight: weight of eq. (12) added to an edge loss (0 in the paper).
        tolerance: pixels within which the edge loss matches edges (:func:`imuedge.losses.tolerant_edge_bce`;
            0, the paper's plain cross-entropy).
        edge_head: ``CannyEdgeHead`` arguments (thresholds in Kornia 0.9 units).
        lr: Adam learning rate (paper 1e-4). weight_decay: Adam weight decay.
        lambda_lr: learning rate of learned f-step weights (``overrides.learn_lambdas``,
            log-parametrised); ``None`` = ``lr``. Each Adam step moves ``log λ`` by about this much.
        panel_every: write an example panel every this many validation epochs (0: never).
        init_weights: start training from these network weights instead of the initialisation: an
            imuedge checkpoint of ours (its ``net.`` weights) or a saved ``TLSDeblur`` state dict of
            the same shape (e.g. a pretrained prior, ``experiments/delay/pretrain_prior.py``). Read when a
            fit starts afresh (no ``ckpt_path``), so a resumed run and a reloaded checkpoint do not need the file.

    Shape:
        ``forward(blurred (B, 1, H, W), kernel (B, 1, k, k))`` → list of ``N + 1`` estimates.
    """

    family = "tls"
    # Checkpoints written before every method took preset/overrides (the shipped small.ckpt among them).
    renamed_hparams = TLS_RENAMED_HPARAMS

    def __init__(
        self,
        preset: str = "small",
        overrides: dict[str, Any] | None = None,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        edge_head: dict[str, Any] | None = None,
        panel_every: int = 1,
        loss: str = "all",
        mu: float = 0.8,
        balance: bool = False,
        image_weight: float = 0.0,
        tolerance: int = 0,
        lambda_lr: float | None = None,
        init_weights: str | None = None,
    ):
        super().__init__(edge_head)
        if loss not in LOSS_MODES:
            raise ValueError(f"loss must be one of {list(LOSS_MODES)}, got {loss!r}")
        self.save_hyperparameters()
        self.net = TLSDeblur.from_preset(preset, **(overrides or {}))
        self.criterion = DeblurLoss(
            loss, head=self.edge_head, mu=mu, balance=balance, image_weight=image_weight, tolerance=tolerance
        )

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor) -> list[torch.Tensor]:
        return self.net(blurred, kernel)

    def on_fit_start(self) -> None:
        # Only a fresh fit reads them: a resumed one (ckpt_path) has its own weights.
        if self.hparams.get("init_weights") and self.trainer.ckpt_path is None:
            self.net.load_state_dict(network_weights(self.hparams["init_weights"]))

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
        groups = [
            {"params": others, "weight_decay": self.hparams.weight_decay},
            {"params": lambdas, "lr": lambda_lr, "weight_decay": 0.0},
        ]
        return adam(groups, lr=self.hparams.lr)
