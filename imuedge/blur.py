"""Motion blur: spatially varying from a pose sequence (eq. 1), or uniform from a kernel."""

from __future__ import annotations

import torch
from kornia.filters import filter2d
from kornia.geometry.transform import warp_perspective
from torch import nn

from imuedge._checks import (
    check_choice,
    check_image,
    check_int,
    check_kernel,
    check_same_device_dtype,
    check_shape,
    check_tensor,
)

PADDING_MODES = ("zeros", "border", "reflection")
BORDER_TYPES = ("constant", "reflect", "replicate", "circular")


def homography_blur(
    image: torch.Tensor,
    homographies: torch.Tensor,
    padding_mode: str = "reflection",
    chunk_size: int = 8,
) -> torch.Tensor:
    """Spatially varying motion blur, eq. (1): the mean of the image seen at every pose.

    ``g(y) = (1 / P) Σ_t f(H_t⁻¹ y)`` where ``H_t`` maps a sharp-image pixel to where its scene
    point is seen at pose ``t`` (the source → destination matrix of Kornia's
    ``warp_perspective``; the paper writes the same blur as ``f(H_t x)`` with the inverse
    matrix, see :mod:`imuedge.geometry`). Poses are warped ``chunk_size`` at a time, so memory
    stays at ``O(B · chunk_size · C · H · W)`` whatever ``P`` is.

    Args:
        image: ``(B, C, H, W)`` sharp image.
        homographies: ``(B, P, 3, 3)`` from :func:`imuedge.imu_to_homographies`, same dtype.
        padding_mode: where a pose looks outside the image: ``"reflection"``, ``"border"``,
            ``"zeros"``.
        chunk_size: poses warped per call.

    Returns:
        ``(B, C, H, W)`` blurred image (no noise added).

    Examples:
        >>> import torch
        >>> from imuedge import imu_to_homographies, pinhole_intrinsics
        >>> from imuedge.imu import constant_motion_trace
        >>> trace = constant_motion_trace(duration=0.05, gyro=(0.0, 0.2, 0.0))
        >>> h = imu_to_homographies(**trace, intrinsics=pinhole_intrinsics(500.0, (64, 64)))
        >>> homography_blur(torch.rand(1, 3, 64, 64), h).shape
        torch.Size([1, 3, 64, 64])
    """
    check_tensor("image", image)
    check_shape("image", image, ("B", "C", "H", "W"))
    check_tensor("homographies", homographies)
    check_shape("homographies", homographies, (image.shape[0], "P", 3, 3))
    check_same_device_dtype(("image", image), ("homographies", homographies))
    check_choice("padding_mode", padding_mode, PADDING_MODES)
    check_int("chunk_size", chunk_size, 1)
    batch, channels, height, width = image.shape
    poses = homographies.shape[1]
    total = torch.zeros_like(image)
    for start in range(0, poses, chunk_size):
        chunk = homographies[:, start : start + chunk_size]
        count = chunk.shape[1]
        repeated = image.unsqueeze(1).expand(batch, count, channels, height, width)
        warped = warp_perspective(
            repeated.reshape(batch * count, channels, height, width),
            chunk.reshape(batch * count, 3, 3),
            (height, width),
            padding_mode=padding_mode,
            align_corners=True,
        )
        total = total + warped.view(batch, count, channels, height, width).sum(1)
    return total / poses


class HomographyBlur(nn.Module):
    """Module form of :func:`homography_blur`.

    Shape:
        ``forward(image (B, C, H, W), homographies (B, P, 3, 3))`` → ``(B, C, H, W)``.
    """

    def __init__(self, padding_mode: str = "reflection", chunk_size: int = 8):
        super().__init__()
        check_choice("padding_mode", padding_mode, PADDING_MODES)
        check_int("chunk_size", chunk_size, 1)
        self.padding_mode = padding_mode
        self.chunk_size = chunk_size

    def forward(self, image: torch.Tensor, homographies: torch.Tensor) -> torch.Tensor:
        return homography_blur(image, homographies, padding_mode=self.padding_mode, chunk_size=self.chunk_size)

    def extra_repr(self) -> str:
        return f"padding_mode={self.padding_mode!r}, chunk_size={self.chunk_size}"


def kernel_blur(image: torch.Tensor, kernel: torch.Tensor, border_type: str = "reflect") -> torch.Tensor:
    """Uniform blur by true convolution, ``g = f ⊛ k``, with one kernel per batch item.

    Kornia's ``filter2d`` computes correlation, so the kernel is flipped first; with the kernels
    of :func:`imuedge.imu_to_kernel` this reproduces :func:`homography_blur` wherever the motion
    is uniform over the kernel's neighbourhood.

    Args:
        image: ``(B, C, H, W)``. kernel: ``(B, 1, k, k)`` or ``(1, 1, k, k)``, odd ``k``.
        border_type: ``"reflect"``, ``"replicate"``, ``"constant"`` or ``"circular"``.

    Returns:
        ``(B, C, H, W)``.
    """
    check_image("image", image)
    check_kernel(kernel, image)
    check_choice("border_type", border_type, BORDER_TYPES)
    flipped = kernel[:, 0].flip(-2, -1)
    return filter2d(image, flipped, border_type=border_type, padding="same")
