"""The work of ``imuedge-predict`` (:mod:`imuedge.cli.predict`), imported only once its inputs are checked."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch
from rich.progress import track

from imuedge.io import atomic_path, read_gray, read_kernel
from imuedge.lit import load_module


def _write(path: Path, image: torch.Tensor) -> None:
    with atomic_path(path) as tmp:
        cv2.imwrite(str(tmp), (image.clamp(0, 1)[0, 0].cpu().numpy() * 255).round().astype(np.uint8))


def _restorer_step(method: str, options: dict | None, device: str):
    # A training-free method of the registry, with the default edge head of a trained module.
    from imuedge.edges import CannyEdgeHead
    from imuedge.methods import make_restorer

    restore, head = make_restorer(method, options), CannyEdgeHead().to(device)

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

    ``method="checkpoint"`` runs the module of ``ckpt``; any other method of
    :data:`imuedge.methods.RESTORERS` (``fstep``, ``wiener``, ``hl``, ``blurred``) runs with ``options``.
    """
    if method == "checkpoint":
        step = load_module(ckpt, map_location=device).predict_step
    else:
        step = _restorer_step(method, options, device)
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
