"""Canny edge head (paper §3.3): a soft, differentiable edge probability and the binary Canny map.

Both come from :func:`kornia.filters.canny`. Its non-maximum-suppressed (NMS) gradient magnitude
``m`` is differentiable with respect to the image; its binary edge map (thresholds + hysteresis)
is not. The trainable output is therefore

    ``p = sigmoid((m − threshold) / temperature)``

per pixel: close to 1 on a suppressed-magnitude ridge well above ``threshold``, and
``sigmoid(−threshold / temperature)`` (small) off the ridges, where ``m = 0``. The binary map, for
evaluation, is Kornia's own, at the same blur and thresholds. The soft output's magnitude is computed
here, by the same rules (:func:`_blurred_sobel`, :func:`_suppressed_magnitude`): 3 × faster forward and
backward than Kornia's convolutions on CPU, equal to rounding; where two neighbours tie exactly (an ideal
step), rounding decides which one is kept, and the two routes can decide differently.

``soft="gradient"`` uses the magnitude *before* non-maximum suppression instead. The reason is a
training one: Kornia multiplies the suppressed magnitude by a hard 0/1 ridge mask, so off the
ridges the gradient of any loss of ``p`` is exactly zero. A loss of the NMS probability can
therefore only weaken edges that exist; it cannot create a missing one (a blurred edge whose
ridge is displaced or too weak gets no signal). The unsuppressed magnitude is smooth everywhere,
so an edge loss of it (matched within a tolerance, see :func:`imuedge.losses.tolerant_edge_bce`)
can pull contrast towards where an edge should be.

Units. Kornia 0.9 thresholds compare against the **unnormalised** Sobel magnitude of the
blurred image: an axis-aligned ramp of slope ``s`` reads ``8 |s|``, and a unit step in a [0, 1]
image reads about 2.59 after the default 5 × 5, σ = 1 blur. So a step of contrast ``c`` reads about
``2.59 c``; the defaults (low 0.2, high 0.5, soft threshold 0.35, temperature 0.1) keep steps of
contrast above about 0.08 (low) / 0.19 (high), and the soft probability crosses ½ at
contrast ≈ 0.135.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from kornia.color import rgb_to_grayscale
from kornia.filters import canny, gaussian_blur2d, get_gaussian_kernel1d, spatial_gradient
from scipy import ndimage
from torch import nn

from imuedge._checks import check_choice, check_image

#: What the soft edge probability is made of (:class:`CannyEdgeHead`'s ``soft``).
SOFT_MAPS = ("nms", "gradient")


def track_edges(marked: torch.Tensor) -> torch.Tensor:
    """Canny's hysteresis of a thresholded map ``(B, 1, H, W)`` (0 below the low threshold, 0.5 weak,
    1 strong, :func:`kornia.filters.canny` with ``hysteresis=False``): 1 on every pixel 8-connected to
    a strong one through pixels above the low threshold, else 0.

    The map Kornia's hysteresis makes, by one connected-component labelling
    (:func:`scipy.ndimage.label`) instead of a dilation per step along the longest chain.

    Examples:
        >>> marked = torch.tensor([[[[1.0, 0.5, 0.5, 0.0, 0.5]]]])
        >>> track_edges(marked).flatten().tolist()
        [1.0, 1.0, 1.0, 0.0, 0.0]
    """
    above = (marked > 0).cpu().numpy()
    strong = (marked >= 1).cpu().numpy()
    structure = np.zeros((3, 3, 3, 3), dtype=bool)
    structure[1, 1] = True  # 8-connected within each image, never across the batch or channels
    labels, _ = ndimage.label(above, structure=structure)
    kept = np.unique(labels[strong])
    tracked = np.isin(labels, kept[kept > 0])
    return torch.from_numpy(tracked).to(device=marked.device, dtype=marked.dtype)


def _check_grey_or_rgb(image: torch.Tensor) -> None:
    check_image("image", image)
    if image.shape[1] not in (1, 3):
        raise ValueError(f"image must have 1 or 3 channels (RGB is converted to gray), got {image.shape[1]}")


def _as_sigma(sigma: object) -> tuple[float, float] | torch.Tensor:
    # Kornia's canny takes a tuple or a tensor only: a list (or a Hydra ListConfig) raises there.
    if isinstance(sigma, torch.Tensor):
        return sigma
    if isinstance(sigma, int | float) and not isinstance(sigma, bool):
        values = (float(sigma), float(sigma))
    elif not isinstance(sigma, str) and (isinstance(sigma, Sequence) or hasattr(sigma, "__iter__")):
        values = tuple(float(value) for value in sigma)  # type: ignore[union-attr]
    else:
        raise TypeError(f"sigma must be a number, a pair or a tensor, got {type(sigma).__name__}")
    if len(values) != 2 or min(values) <= 0:
        raise ValueError(f"sigma must be two values > 0 (sigma_y, sigma_x), got {values}")
    return values


def _as_kernel_size(kernel_size: object) -> tuple[int, int]:
    values = (kernel_size, kernel_size) if isinstance(kernel_size, int) else tuple(kernel_size)  # type: ignore[arg-type]
    if len(values) != 2 or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 or v % 2 == 0 for v in values):
        raise ValueError(f"kernel_size must be an odd int or a pair of odd ints, got {kernel_size!r}")
    return values  # type: ignore[return-value]


def _check_thresholds(low_threshold: float, high_threshold: float) -> None:
    if not 0 < low_threshold <= high_threshold:
        raise ValueError(
            f"low_threshold must satisfy 0 < low_threshold <= high_threshold, got low_threshold={low_threshold}, "
            f"high_threshold={high_threshold} (Kornia 0.9 units: a unit step reads about 2.59)"
        )


def _check_soft(threshold: float, temperature: float) -> None:
    if not threshold >= 0:
        raise ValueError(f"threshold must be >= 0, got {threshold}")
    if not temperature > 0:
        raise ValueError(f"temperature must be > 0, got {temperature}")


def kornia_blurred_sobel(
    grey: torch.Tensor, kernel_size: tuple[int, int], sigma: tuple[float, float] | torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(gx, gy)`` of Kornia's own blur and unnormalised Sobel: the reference :func:`_blurred_sobel` equals."""
    gradient = spatial_gradient(gaussian_blur2d(grey, kernel_size, sigma), normalized=False)
    return gradient[:, :, 0], gradient[:, :, 1]


@functools.lru_cache(maxsize=32)
def _gaussian_taps(size: int, sigma: float, dtype: torch.dtype, device: torch.device) -> tuple[float, ...]:
    # Kornia's normalised 1-D Gaussian in the image's dtype, as Python floats: made once per setting, not
    # at every call of the loss (on CUDA, reading it back would also wait for the device).
    return tuple(get_gaussian_kernel1d(size, sigma, dtype=dtype, device=device).reshape(-1).tolist())


def _blurred_sobel(
    grey: torch.Tensor, kernel_size: tuple[int, int], sigma: tuple[float, float] | torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(gx, gy)`` of ``spatial_gradient(gaussian_blur2d(grey, kernel_size, sigma), normalized=False)``.

    The same filters and borders (reflect for the blur, replicate for the Sobel), summed from shifted slices:
    the convolutions of one-channel images were 8 x slower forward and backward on CPU (a 4 × 128² batch),
    and the training loss runs one per stage. Equal to Kornia's to rounding; a ``sigma`` tensor (one per
    image) or a half-precision image goes through Kornia itself.
    """
    if isinstance(sigma, torch.Tensor) or grey.dtype not in (torch.float32, torch.float64):
        return kornia_blurred_sobel(grey, kernel_size, sigma)
    (size_y, size_x), (sigma_y, sigma_x) = kernel_size, sigma
    height, width = grey.shape[-2:]
    blurred = F.pad(grey, (size_x // 2, size_x // 2, size_y // 2, size_y // 2), mode="reflect")
    for size, std, dim, length in ((size_x, sigma_x, -1, width), (size_y, sigma_y, -2, height)):
        taps = _gaussian_taps(size, std, grey.dtype, grey.device)
        total = taps[0] * blurred.narrow(dim, 0, length)
        for offset in range(1, size):
            total = total.add(blurred.narrow(dim, offset, length), alpha=taps[offset])
        blurred = total
    padded = F.pad(blurred, (1, 1, 1, 1), mode="replicate")
    across = padded[..., 2:] - padded[..., :-2]  # x-difference, then [1, 2, 1] down the rows
    gx = (across[..., :-2, :] + across[..., 2:, :]).add(across[..., 1:-1, :], alpha=2)
    down = padded[..., 2:, :] - padded[..., :-2, :]
    gy = (down[..., :-2] + down[..., 2:]).add(down[..., 1:-1], alpha=2)
    return gx, gy


def _magnitude(gx: torch.Tensor, gy: torch.Tensor, eps: float) -> torch.Tensor:
    # Kornia's canny: √(gx² + gy² + eps), so that no gradient has magnitude √eps, not 0.
    return torch.sqrt(gx.square() + gy.square() + eps)


def _suppressed_magnitude(gx: torch.Tensor, gy: torch.Tensor, eps: float) -> torch.Tensor:
    """Kornia's non-maximum-suppressed magnitude (:func:`kornia.filters.canny`) of the gradient ``(gx, gy)``.

    The rules are Kornia 0.9's (OpenCV's): the direction is ``atan2(gy, gx)`` rounded to a multiple of 45°;
    along a horizontal (vertical) gradient a pixel must exceed its left (upper) neighbour and be at least
    its right (lower) one, along a diagonal exceed both; the border, one pixel beyond the image, has the
    magnitude ``√eps`` of no gradient, and no pixel at or below it is kept. Kept pixels keep ``√(gx² + gy² + eps)``,
    the others are 0. Written here to run on :func:`_blurred_sobel`'s gradient (Kornia's canny computes its
    own with convolutions); a test compares both routes. An exact tie is decided by rounding, here as there.
    """
    padded = _magnitude(F.pad(gx, (1, 1, 1, 1)), F.pad(gy, (1, 1, 1, 1)), eps)
    magnitude = padded[..., 1:-1, 1:-1]
    sector = (torch.atan2(gy, gx) * (4 / math.pi)).round().remainder(4)
    across = (magnitude > padded[..., 1:-1, :-2]) & (magnitude >= padded[..., 1:-1, 2:])
    down = (magnitude > padded[..., :-2, 1:-1]) & (magnitude >= padded[..., 2:, 1:-1])
    falling = (magnitude > padded[..., :-2, :-2]) & (magnitude > padded[..., 2:, 2:])
    rising = (magnitude > padded[..., :-2, 2:]) & (magnitude > padded[..., 2:, :-2])
    kept = torch.where(sector == 0, across, torch.where(sector == 2, down, torch.where(sector == 1, falling, rising)))
    return magnitude * (kept & (magnitude > padded[..., :1, :1]))


def canny_edge_logits(
    image: torch.Tensor,
    threshold: float = 0.35,
    temperature: float = 0.1,
    kernel_size: int | tuple[int, int] = (5, 5),
    sigma: float | tuple[float, float] | torch.Tensor = (1.0, 1.0),
    eps: float = 1e-6,
    suppress: bool = True,
) -> torch.Tensor:
    """Logits ``(m − threshold) / temperature`` of the soft Canny edge probability.

    Args:
        image: ``(B, 1, H, W)`` or RGB ``(B, 3, H, W)`` in [0, 1].
        threshold: magnitude where the probability is ½, Kornia 0.9 units (module docstring).
        temperature: width of the sigmoid, same units.
        kernel_size, sigma: the Gaussian blur before the Sobel gradient (``sigma`` as
            ``(sigma_y, sigma_x)``; a list is accepted and converted).
        eps: inside the magnitude's square root, as in :func:`kornia.filters.canny`.
        suppress: ``m`` is Kornia's non-maximum-suppressed magnitude (``True``) or the same
            magnitude before suppression (``False``: a gradient at every pixel, module docstring).

    Returns:
        ``(B, 1, H, W)``.
    """
    _check_grey_or_rgb(image)
    _check_soft(threshold, temperature)
    kernel_size, sigma = _as_kernel_size(kernel_size), _as_sigma(sigma)
    # Kornia's canny up to its thresholds: grey, Gaussian blur, unnormalised Sobel, magnitude (suppressed
    # or not); the thresholds' binary map and its hysteresis are not needed here.
    grey = rgb_to_grayscale(image) if image.shape[1] == 3 else image
    gx, gy = _blurred_sobel(grey, kernel_size, sigma)
    if suppress:
        magnitude = _suppressed_magnitude(gx, gy, eps)
    else:
        magnitude = _magnitude(gx, gy, eps)
    return (magnitude - threshold) / temperature


def gradient_edge_logits(image: torch.Tensor, *args, **kwargs) -> torch.Tensor:
    """:func:`canny_edge_logits` with ``suppress=False``: Canny's magnitude *before* suppression.

    The same blur, Sobel gradient and units as :func:`kornia.filters.canny` (so a unit step peaks
    at about 2.59 and the thresholds mean the same), and a gradient at every pixel.
    """
    return canny_edge_logits(image, *args, suppress=False, **kwargs)


def canny_edge_probability(
    image: torch.Tensor,
    threshold: float = 0.35,
    temperature: float = 0.1,
    kernel_size: int | tuple[int, int] = (5, 5),
    sigma: float | tuple[float, float] | torch.Tensor = (1.0, 1.0),
    eps: float = 1e-6,
) -> torch.Tensor:
    """Soft, differentiable edge probability ``sigmoid((m − threshold) / temperature)``.

    Args: as :func:`canny_edge_logits`.

    Returns:
        ``(B, 1, H, W)`` in (0, 1).

    Examples:
        >>> image = torch.zeros(1, 1, 16, 16)
        >>> image[..., 8:] = 1.0  # a vertical unit step: NMS magnitude ≈ 2.59 on one column
        >>> p = canny_edge_probability(image)
        >>> round(p[0, 0, 8, 7].item(), 3), round(p[0, 0, 8, 2].item(), 3)
        (1.0, 0.029)
    """
    return torch.sigmoid(canny_edge_logits(image, threshold, temperature, kernel_size, sigma, eps))


class CannyEdgeHead(nn.Module):
    """Canny on a deblurred image: soft probability for training, binary edges for evaluation.

    Args:
        low_threshold, high_threshold: hysteresis thresholds of the binary map, Kornia 0.9 units
            (a unit step reads about 2.59; module docstring). ``0 < low ≤ high``.
        threshold: where the soft probability is ½; ``None`` = ``(low + high) / 2``.
        temperature: sigmoid width of the soft probability, same units.
        kernel_size, sigma: Gaussian blur of :func:`kornia.filters.canny` (``sigma`` is stored as
            a tuple, so a list or a Hydra ListConfig works).
        hysteresis: hysteresis tracking for the binary map.
        eps: as in :func:`kornia.filters.canny`.
        soft: what the soft probability is made of: ``"nms"`` (the suppressed magnitude, thin
            edges, no gradient off the ridges) or ``"gradient"`` (the magnitude before
            suppression, wide edges, a gradient everywhere; for training, module docstring).

    Shape:
        ``forward(image (B, 1 or 3, H, W))`` → soft probability ``(B, 1, H, W)``;
        :meth:`logits` the same before the sigmoid; :meth:`binary` → Kornia's edges ``(B, 1, H, W)``
        in {0, 1}, without gradient; :meth:`detect` → ``(probability, edges)`` from one Canny pass.

    Examples:
        >>> head = CannyEdgeHead()
        >>> image = torch.rand(2, 3, 32, 32, requires_grad=True)
        >>> head(image).sum().backward()
        >>> image.grad.shape, head.binary(image).unique().tolist() in ([0.0, 1.0], [0.0], [1.0])
        (torch.Size([2, 3, 32, 32]), True)
    """

    def __init__(
        self,
        low_threshold: float = 0.2,
        high_threshold: float = 0.5,
        threshold: float | None = None,
        temperature: float = 0.1,
        kernel_size: int | tuple[int, int] = (5, 5),
        sigma: float | tuple[float, float] | torch.Tensor = (1.0, 1.0),
        hysteresis: bool = True,
        eps: float = 1e-6,
        soft: str = "nms",
    ):
        super().__init__()
        check_choice("soft", soft, SOFT_MAPS)
        _check_thresholds(low_threshold, high_threshold)
        threshold = 0.5 * (low_threshold + high_threshold) if threshold is None else threshold
        _check_soft(threshold, temperature)
        self.low_threshold = float(low_threshold)
        self.high_threshold = float(high_threshold)
        self.threshold = float(threshold)
        self.temperature = float(temperature)
        self.kernel_size = _as_kernel_size(kernel_size)
        self.sigma = _as_sigma(sigma)
        self.hysteresis = bool(hysteresis)
        self.eps = float(eps)
        self.soft = soft

    def logits(self, image: torch.Tensor) -> torch.Tensor:
        suppress = self.soft == "nms"
        return canny_edge_logits(
            image, self.threshold, self.temperature, self.kernel_size, self.sigma, self.eps, suppress
        )

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(image))

    def _canny(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        _check_grey_or_rgb(image)
        # On the CPU the hysteresis is one labelling (track_edges), not Kornia's loop of dilations,
        # which runs once per pixel of the longest weak chain: the same map, 0.14 s against 0.6-0.8 s
        # on the shared 1080p frames (experiments/results/hysteresis_benchmark.md).
        labelled = self.hysteresis and image.device.type == "cpu" and not torch.jit.is_tracing()
        magnitude, edges = canny(
            image,
            self.low_threshold,
            self.high_threshold,
            self.kernel_size,
            self.sigma,
            hysteresis=self.hysteresis and not labelled,
            eps=self.eps,
        )
        return magnitude, track_edges(edges) if labelled else edges

    @torch.no_grad()
    def binary(self, image: torch.Tensor) -> torch.Tensor:
        """Kornia's Canny edges at this head's settings, ``(B, 1, H, W)`` in {0, 1}."""
        return self._canny(image)[1]

    def detect(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(soft probability, binary edges)``, from a single Canny pass when ``soft="nms"``."""
        magnitude, edges = self._canny(image)
        if self.soft != "nms":
            return self(image), edges.detach()
        return torch.sigmoid((magnitude - self.threshold) / self.temperature), edges.detach()

    def extra_repr(self) -> str:
        return (
            f"low_threshold={self.low_threshold}, high_threshold={self.high_threshold}, threshold={self.threshold}, "
            f"temperature={self.temperature}, kernel_size={self.kernel_size}, sigma={self.sigma}, "
            f"hysteresis={self.hysteresis}, soft={self.soft!r}"
        )
