"""The work of ``imuedge-predict`` (:mod:`imuedge.cli.predict`), imported only once its inputs are checked."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch
from rich.progress import track

from imuedge.io import atomic_path
from imuedge.lit import load_module

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


def _read_gray(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"image file {path} could not be decoded")
    scale = 65535.0 if image.dtype == np.uint16 else 255.0
    if image.ndim == 3:
        image = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2GRAY)
    return image.astype(np.float32) / scale


def _read_kernel(path: Path) -> np.ndarray:
    if not path.is_file():
        raise FileNotFoundError(f"kernel file {path} does not exist (one <name>.npy per image)")
    kernel = np.load(path).astype(np.float32)
    if kernel.ndim != 2 or kernel.shape[0] != kernel.shape[1] or kernel.shape[0] % 2 == 0:
        raise ValueError(f"kernel file {path} must hold a square 2-D array of odd size, got {kernel.shape}")
    if not np.isfinite(kernel).all():
        raise ValueError(f"kernel file {path} holds {int((~np.isfinite(kernel)).sum())} NaN/Inf value(s)")
    if kernel.min() < 0 or kernel.sum() <= 0:
        raise ValueError(f"kernel file {path} must be non-negative with a positive sum")
    return kernel / kernel.sum()


def _write(path: Path, image: torch.Tensor) -> None:
    with atomic_path(path) as tmp:
        cv2.imwrite(str(tmp), (image.clamp(0, 1)[0, 0].cpu().numpy() * 255).round().astype(np.uint8))


def predict_folder(ckpt: Path, images: Path, kernels: Path, out: Path, device: str = "cpu") -> list[Path]:
    """Deblur every image of ``images``; returns the written deblurred paths."""
    for name, folder in (("--images", images), ("--kernels", kernels)):
        if not folder.is_dir():
            raise FileNotFoundError(f"{name} folder {folder} does not exist")
    files = sorted(p for p in images.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise FileNotFoundError(f"--images folder {images} holds no {'/'.join(IMAGE_SUFFIXES)} file")
    module = load_module(ckpt, map_location=device)
    written = []
    for path in track(files, description="deblurring"):
        blurred = torch.from_numpy(_read_gray(path))[None, None].to(device)
        kernel = torch.from_numpy(_read_kernel(kernels / f"{path.stem}.npy"))[None, None].to(device)
        if kernel.shape[-1] > min(blurred.shape[-2:]):
            raise ValueError(
                f"kernel file {kernels / f'{path.stem}.npy'} is {kernel.shape[-1]} px wide, larger than its image "
                f"{path} ({blurred.shape[-1]}x{blurred.shape[-2]} px)"
            )
        with torch.no_grad():
            result = module.predict_step({"blurred": blurred, "kernel": kernel}, 0)
        _write(out / f"{path.stem}_deblurred.png", result["deblurred"])
        _write(out / f"{path.stem}_edges.png", result["edges"])
        _write(out / f"{path.stem}_edge_probability.png", result["edge_probability"])
        written.append(out / f"{path.stem}_deblurred.png")
    return written
