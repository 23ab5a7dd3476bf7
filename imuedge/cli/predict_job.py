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


def predict_files(ckpt: Path, files: list[Path], kernels: Path, out: Path, device: str = "cpu") -> list[Path]:
    """Deblur the checked image ``files`` (:func:`imuedge.cli.predict.check_inputs`); returns the deblurred paths."""
    module = load_module(ckpt, map_location=device)
    written = []
    for path in track(files, description="deblurring"):
        blurred = torch.from_numpy(read_gray(path))[None, None].to(device)
        kernel = torch.from_numpy(read_kernel(kernels / f"{path.stem}.npy"))[None, None].to(device)
        with torch.no_grad():
            result = module.predict_step({"blurred": blurred, "kernel": kernel}, 0)
        _write(out / f"{path.stem}_deblurred.png", result["deblurred"])
        _write(out / f"{path.stem}_edges.png", result["edges"])
        _write(out / f"{path.stem}_edge_probability.png", result["edge_probability"])
        written.append(out / f"{path.stem}_deblurred.png")
    return written
