"""The work of ``imuedge-predict`` (:mod:`imuedge.cli.predict`), imported only once its inputs are checked.

Every method goes through :func:`imuedge.methods.make_restorer`, the path of ``imuedge-eval`` and
``imuedge-deblur``: the training-free ones and ours (its network alone) without importing Lightning.
A checkpoint's edges come from its own edge-head settings (:func:`imuedge.checkpoints.edge_head_settings`).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch
from rich.progress import track

from imuedge.io import atomic_path, read_gray, read_kernel


def _write(path: Path, image: torch.Tensor) -> None:
    with atomic_path(path) as tmp:
        cv2.imwrite(str(tmp), (image.clamp(0, 1)[0, 0].cpu().numpy() * 255).round().astype(np.uint8))


def predictor(method: str, options: dict | None, checkpoint: Path | str | None, device: str = "cpu"):
    """``step({"blurred", "kernel"}) → {"deblurred", "edges", "edge_probability"}`` for any method.

    ``checkpoint`` is read for ``method="checkpoint"`` (a file or a shipped model's name); ``tls``
    is the shipped model. The edge head is the checkpoint's (its stored settings), else the default.
    """
    from imuedge.checkpoints import edge_head_settings, read_checkpoint
    from imuedge.edges import CannyEdgeHead
    from imuedge.methods import make_restorer
    from imuedge.paths import existing_checkpoint

    if method in ("checkpoint", "tls"):
        checkpoint = "small" if method == "tls" else checkpoint
        settings = edge_head_settings(read_checkpoint(existing_checkpoint(checkpoint)))
    else:
        checkpoint, settings = None, {}
    restore = make_restorer(method, options, checkpoint=None if checkpoint is None else str(checkpoint), device=device)
    head = CannyEdgeHead(**settings).to(device)

    def step(batch: dict, batch_idx: int = 0) -> dict:
        output = restore(batch["blurred"], batch["kernel"]).clamp(0, 1)
        return {"deblurred": output, "edges": head.binary(output), "edge_probability": head(output)}

    return step


def predict_files(
    ckpt: Path | None,
    files: list[Path],
    kernels: Path,
    out: Path,
    device: str = "cpu",
    method: str = "checkpoint",
    options: dict | None = None,
) -> list[Path]:
    """Deblur the checked image ``files`` (:func:`imuedge.cli.predict.check_inputs`); returns the deblurred paths.

    ``method="checkpoint"`` runs the checkpoint ``ckpt``; any other method of
    :data:`imuedge.methods.RESTORERS` (``tls``, ``fstep``, ``wiener``, ``hl``, ``blurred``) runs with ``options``.
    """
    step = predictor(method, options, ckpt, device)
    written = []
    for path in track(files, description="deblurring"):
        blurred = torch.from_numpy(read_gray(path))[None, None].to(device)
        kernel = torch.from_numpy(read_kernel(kernels / f"{path.stem}.npy"))[None, None].to(device)
        with torch.no_grad():
            result = step({"blurred": blurred, "kernel": kernel}, 0)
        _write(out / f"{path.stem}_deblurred.png", result["deblurred"])
        _write(out / f"{path.stem}_edges.png", result["edges"])
        _write(out / f"{path.stem}_edge_probability.png", result["edge_probability"])
        written.append(out / f"{path.stem}_deblurred.png")
    return written
