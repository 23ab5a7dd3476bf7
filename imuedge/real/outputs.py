"""What ``imuedge-deblur`` writes for a frame: the deblurred photo at its size, its edges, the panel.

The correction a method makes at the working scale is added to the photo at its own size
(:func:`at_native_size`); the edge maps are the working scale's, brought to the output size
(:func:`at_output_size`); the panel shows the blurred frame, its tile kernels drawn on it, the
deblurred frame and its edges. Every file is written atomically, and a frame's files as a unit
(:func:`write_images`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np
import torch
from kornia.color import rgb_to_ycbcr, ycbcr_to_rgb
from kornia.filters import gaussian_blur2d
from torch.nn import functional as F

from imuedge.io import atomic_paths


def write_image(path: Path, image: np.ndarray) -> None:
    """``image`` ``(H, W)`` grey or ``(H, W, 3)`` RGB in [0, 1], as 8 bits at ``path`` (atomically)."""
    write_images({path: image})


def write_images(images: Mapping[Path, np.ndarray]) -> None:
    """Each ``{path: image}`` as :func:`write_image` writes it, as one unit: all of them, or none.

    Every file is encoded to a temporary beside it first, then all are moved into place together
    (:func:`imuedge.io.atomic_paths`): an error or Ctrl-C on the way leaves no partial set.
    """
    with atomic_paths(list(images)) as temporaries:
        for (path, image), temporary in zip(images.items(), temporaries, strict=True):
            _encode(temporary, image, path)


def _encode(file: Path, image: np.ndarray, path: Path) -> None:
    array = (np.clip(image, 0, 1) * 255).round().astype(np.uint8)
    if array.ndim == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(file), array):
        raise OSError(f"could not write {path}")


def rgb(image: torch.Tensor) -> np.ndarray:
    """The first image of a ``(B, 3, H, W)`` batch as an ``(H, W, 3)`` float array."""
    return image[0].permute(1, 2, 0).float().numpy()


def kernels_on_photo(photo: np.ndarray, kernels: torch.Tensor, centres: np.ndarray) -> np.ndarray:
    """The photo darkened, with each tile's kernel drawn in green at its tile centre."""
    canvas = 0.5 * photo.copy()
    height, width = canvas.shape[:2]
    size = kernels.shape[-1]
    for kernel, (x, y) in zip(kernels.reshape(-1, size, size), centres.reshape(-1, 2), strict=True):
        k = (kernel / kernel.max().clamp_min(1e-12)).sqrt().numpy()  # sqrt: faint tails stay visible
        top, left = int(round(y)) - size // 2, int(round(x)) - size // 2
        y0, x0 = max(top, 0), max(left, 0)
        y1, x1 = min(top + size, height), min(left + size, width)
        patch = k[y0 - top : y1 - top, x0 - left : x1 - left]
        canvas[y0:y1, x0:x1, 1] = np.maximum(canvas[y0:y1, x0:x1, 1], patch)
    return canvas


def panel(columns: list[tuple[str, np.ndarray]]) -> np.ndarray:
    """Images side by side, each with its title written on it."""
    tiles = []
    for title, image in columns:
        image = np.repeat(image[..., None], 3, axis=2) if image.ndim == 2 else image
        tile = (np.clip(image, 0, 1) * 255).astype(np.uint8).copy()
        scale = max(tile.shape[0] / 540, 0.5)
        cv2.putText(tile, title, (10, int(30 * scale)), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 0), 2)
        tiles.append(tile)
    return np.concatenate(tiles, axis=1).astype(np.float32) / 255.0


def kernel_extent(kernels: torch.Tensor) -> float:
    """Largest side of the bounding box of a kernel's mass above 1 % of its peak, pixels, over the tiles."""
    extents = []
    for kernel in kernels.reshape(-1, kernels.shape[-2], kernels.shape[-1]):
        ys, xs = torch.nonzero(kernel > 0.01 * kernel.max(), as_tuple=True)
        extents.append(max(int(ys.max() - ys.min()), int(xs.max() - xs.min())) + 1)
    return float(max(extents))


def at_native_size(deblurred: torch.Tensor, blurred: torch.Tensor, native: torch.Tensor) -> torch.Tensor:
    """The correction a method made at the working scale, added to the blurred photo at its own size.

    ``native + resize(deblurred − blurred)``: the photo keeps the detail the working scale lost,
    and gets the sharpening at the working scale's resolution (bicubic).
    """
    # float32, as the frames are deblurred: float64 took 2-3 x as long for changes of 2e-7.
    size = native.shape[-2:]
    correction = F.interpolate(deblurred.float() - blurred.float(), size=size, mode="bicubic", align_corners=False)
    return (native.float() + correction).clamp(0, 1)


def coarse_and_fine(coarse: torch.Tensor, fine: torch.Tensor, sigma: float) -> torch.Tensor:
    """``coarse``'s luminance below a Gaussian of ``sigma`` px and ``fine``'s above it; ``coarse``'s colour.

    Two RGB ``(1, 3, H, W)`` frames in YCbCr: ``Y = G_σ ⊛ Y_coarse + (Y_fine − G_σ ⊛ Y_fine)``, the
    colour differences ``coarse``'s. The working scale's output (``coarse``, at the photo's size)
    holds the coarse band well, a weakly regularised deconvolution at the photo's size (``fine``)
    the detail the working scale cannot, and its kernel null space (bands some 80 px apart under a
    150-280 px blur) lies in the coarse band it does not give; colour carries little detail and
    its fine band is mostly noise. ``sigma`` = 1 / the working scale (one working pixel).

    Examples:
        >>> frame = torch.rand(1, 3, 32, 32)
        >>> torch.allclose(coarse_and_fine(frame, frame, 2.0), frame, atol=1e-5)
        True
    """
    size = 2 * math.ceil(3 * sigma) + 1
    coarse, fine = rgb_to_ycbcr(coarse.float()), rgb_to_ycbcr(fine.float())[:, :1]

    def low(image: torch.Tensor) -> torch.Tensor:
        return gaussian_blur2d(image, (size, size), (sigma, sigma), border_type="reflect")

    luma = low(coarse[:, :1]) + fine - low(fine)
    return ycbcr_to_rgb(torch.cat((luma, coarse[:, 1:]), dim=1)).clamp(0, 1)


def at_output_size(edge_map: torch.Tensor, output: torch.Tensor) -> torch.Tensor:
    """A working-scale edge map ``(B, 1, h, w)`` at the output's size (nearest: edges stay 0 or 1)."""
    if edge_map.shape[-2:] == output.shape[-2:]:
        return edge_map
    return F.interpolate(edge_map.float(), size=output.shape[-2:], mode="nearest")
