"""Blur kernel of one pixel from the camera motion (Algorithm 1 steps 4–5).

The kernel of pixel ``c`` is the blurred image of a delta at ``c`` (eq. 1 applied to a delta),
cropped to a ``k × k`` window centred on ``c``: its centre pixel is ``c`` at shutter open, and
pose ``t`` puts ``1/P`` of the mass at the offset ``H_t c - c`` where the point is seen then. With
that kernel, blurring is true convolution, ``g = f ⊛ k`` (see :func:`imuedge.blur.kernel_blur`).

Three renderings of the same kernel:

* ``"warp"`` (default): the delta image warped to every pose (bilinear), as in Algorithm 1. A
  warped delta is non-zero only within about a pixel of the projected point, so each pose's warp
  is evaluated on the 5 × 5 output window around that point only, in closed form: a window pixel
  ``p`` takes the bilinear weight of the delta at ``H⁻¹ p``, ``max(0, 1 − |dx|) · max(0, 1 − |dy|)``,
  which is what :func:`kornia.geometry.transform.warp_perspective` computes there. Identical to
  warping the whole canvas with Kornia (``"warp_full"``, kept as the literal reference) at a
  fraction of the cost.
* ``"splat"``: the projected trajectory splatted bilinearly onto the grid; an independent route
  used to cross-check the warp.

A trajectory that leaves the support raises ``ValueError`` with the kernel size it needs: the
support is never grown silently, because callers batch kernels of one size.
"""

from __future__ import annotations

import math

import torch
from kornia.geometry.transform import warp_perspective
from torch import nn

from imuedge._checks import check_choice, check_int, check_odd_size, check_shape, check_tensor
from imuedge.geometry import INTEGRATION_METHODS, imu_to_homographies, project_points

RENDER_METHODS = ("warp", "splat", "warp_full")
_WINDOW = 5  # output window per pose for the "warp" route; covers the warped delta's support
_MARGIN = 2  # padding of the "splat" canvas so every tent fits


def _translation(dx: torch.Tensor, dy: torch.Tensor) -> torch.Tensor:
    """Batched 3 × 3 translation matrices ``x ↦ x + (dx, dy)``."""
    # broadcast_tensors, not torch.broadcast_shapes: that imports sympy on its first call (0.5 s).
    dx, dy = torch.broadcast_tensors(dx, dy)
    m = torch.eye(3, dtype=dx.dtype, device=dx.device).expand(*dx.shape, 3, 3).clone()
    m[..., 0, 2] = dx
    m[..., 1, 2] = dy
    return m


class KernelSupportError(ValueError):
    """The blur trajectory leaves the kernel support; ``needed`` is the smallest odd size that holds it."""

    def __init__(self, message: str, needed: int):
        super().__init__(message)
        self.needed = needed


def _check_support(offsets: torch.Tensor, kernel_size: int) -> None:
    radius = kernel_size // 2
    extent = offsets.detach().abs().amax(dim=(1, 2))  # per item, px
    if bool((extent > radius - 1).any()):
        item = int(extent.argmax())
        needed = 2 * math.ceil(float(extent[item])) + 3
        raise KernelSupportError(
            f"kernel_size={kernel_size} is too small: the trajectory of item {item} reaches "
            f"{float(extent[item]):.1f} px from the centre; use kernel_size >= {needed}",
            needed,
        )


def _normalised_crop(canvas: torch.Tensor) -> torch.Tensor:
    """The ``(B, 1, k, k)`` kernel of a canvas padded by ``_MARGIN``, scaled to sum 1."""
    kernel = canvas[..., _MARGIN:-_MARGIN, _MARGIN:-_MARGIN]
    return kernel / kernel.sum(dim=(-2, -1), keepdim=True)


def _render_splat(offsets: torch.Tensor, kernel_size: int) -> torch.Tensor:
    batch, poses, _ = offsets.shape
    size = kernel_size + 2 * _MARGIN
    position = offsets + (kernel_size // 2 + _MARGIN)
    base = torch.floor(position.detach())
    frac = position - base
    base = base.long()
    canvas = offsets.new_zeros(batch, size * size)
    for dy in (0, 1):
        for dx in (0, 1):
            wx = frac[..., 0] if dx else 1 - frac[..., 0]
            wy = frac[..., 1] if dy else 1 - frac[..., 1]
            index = (base[..., 1] + dy) * size + base[..., 0] + dx
            canvas.scatter_add_(1, index, wx * wy)
    return _normalised_crop(canvas.view(batch, 1, size, size))


def _adjugate(matrix: torch.Tensor) -> torch.Tensor:
    """Adjugate of ``(..., 3, 3)`` matrices (``det · inverse``): rows are cross products of the columns.

    It is the inverse up to scale, all a homography needs, without a batched LU (3 × faster here).
    """
    c0, c1, c2 = matrix.unbind(-1)
    return torch.stack((torch.linalg.cross(c1, c2), torch.linalg.cross(c2, c0), torch.linalg.cross(c0, c1)), dim=-2)


def _render_warp_windows(local: torch.Tensor, offsets: torch.Tensor, kernel_size: int) -> torch.Tensor:
    """The ``(B, 1, k, k)`` kernel (sum 1, as every renderer returns it) from each pose's 5 × 5 window."""
    batch, poses = offsets.shape[:2]
    radius = kernel_size // 2
    # Window origin (kernel px): the window spans origin .. origin + 4 around the projected delta.
    origin = torch.floor(offsets.detach()) + radius - (_WINDOW // 2)
    steps = torch.arange(_WINDOW, device=offsets.device)
    along = steps.to(offsets.dtype)
    rows, cols = torch.meshgrid(along, along, indexing="ij")
    # Each window pixel, in kernel-local coordinates, pulled back through the pose: the warped
    # delta (at local pixel (radius, radius)) there is its bilinear weight, a product of two tents.
    # Evaluated directly on the 25 pixels (Kornia's warp_perspective of a 3 x 3 patch gave the same
    # values to 3e-15 in float64, through normalised grids and grid_sample: 1.6 x slower).
    x = origin[..., 0, None] + cols.reshape(-1)  # (B, P, 25)
    y = origin[..., 1, None] + rows.reshape(-1)
    inverse = _adjugate(local)[..., None]  # (B, P, 3, 3, 1)
    mapped = [inverse[..., i, 0, :] * x + inverse[..., i, 1, :] * y + inverse[..., i, 2, :] for i in range(3)]
    source_x, source_y = mapped[0] / mapped[2], mapped[1] / mapped[2]
    windows = (1 - (source_x - radius).abs()).clamp_min(0) * (1 - (source_y - radius).abs()).clamp_min(0)
    # Normalised before accumulating: the windows hold all of the kernel's mass (the support check
    # keeps every non-zero weight inside it), and this divides 25 P values per kernel instead of k².
    windows = windows / windows.sum(dim=(1, 2), keepdim=True)
    # Window pixels outside the kernel have zero weight (the support check leaves a pixel of room):
    # clamping their indices adds those zeros to an edge pixel instead of cropping a padded canvas.
    row = (origin[..., 1].long()[..., None, None] + steps[:, None]).clamp(0, kernel_size - 1)
    col = (origin[..., 0].long()[..., None, None] + steps[None, :]).clamp(0, kernel_size - 1)
    index = (row * kernel_size + col).reshape(batch, -1)
    kernel = offsets.new_zeros(batch, kernel_size * kernel_size)
    kernel.scatter_add_(1, index, windows.reshape(batch, -1))  # in place: a fresh zero canvas, no copy
    return kernel.view(batch, 1, kernel_size, kernel_size)


def _render_warp_full(local: torch.Tensor, kernel_size: int) -> torch.Tensor:
    batch, poses = local.shape[:2]
    radius = kernel_size // 2
    delta = local.new_zeros(batch * poses, 1, kernel_size, kernel_size)
    delta[:, :, radius, radius] = 1
    warped = warp_perspective(
        delta, local.reshape(-1, 3, 3), (kernel_size, kernel_size), padding_mode="zeros", align_corners=True
    )
    kernel = warped.view(batch, poses, kernel_size, kernel_size).sum(1, keepdim=True)
    return kernel / kernel.sum(dim=(-2, -1), keepdim=True)


def kernel_centroid(kernel: torch.Tensor) -> torch.Tensor:
    """Centroid ``(x, y)`` in pixels of kernels ``(..., k, k)`` (``(k − 1) / 2`` is the centre)."""
    grid = torch.arange(kernel.shape[-1], dtype=kernel.dtype, device=kernel.device)
    mass = kernel.sum((-2, -1)).clamp_min(1e-12)
    x = (kernel.sum(-2) * grid).sum(-1) / mass
    y = (kernel.sum(-1) * grid).sum(-1) / mass
    return torch.stack((x, y), dim=-1)


def kernel_ncc(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Normalised cross-correlation of two batches of kernels ``(B, ...)``, per item (1: the same shape).

    Examples:
        >>> k = torch.rand(2, 1, 5, 5)
        >>> torch.allclose(kernel_ncc(k, 3 * k), torch.ones(2))
        True
    """
    a = a.flatten(1) - a.flatten(1).mean(1, keepdim=True)
    b = b.flatten(1) - b.flatten(1).mean(1, keepdim=True)
    return (a * b).sum(1) / (a.norm(dim=1) * b.norm(dim=1)).clamp_min(1e-12)


def kernel_from_homographies(
    homographies: torch.Tensor,
    center: torch.Tensor,
    kernel_size: int = 65,
    method: str = "warp",
) -> torch.Tensor:
    """Blur kernel of pixel ``center`` under the pose sequence ``homographies``.

    Args:
        homographies: ``(B, P, 3, 3)`` source → destination (see :mod:`imuedge.geometry`).
        center: ``(B, 2)`` pixel (x, y) whose kernel is rendered.
        kernel_size: odd ``k ≥ 3``.
        method: ``"warp"``, ``"splat"`` or ``"warp_full"`` (module docstring).

    Returns:
        ``(B, 1, k, k)``, non-negative, sums to 1, pose 0 at the centre pixel ``(k // 2, k // 2)``.
    """
    check_tensor("homographies", homographies)
    check_shape("homographies", homographies, ("B", "P", 3, 3))
    check_tensor("center", center)
    check_shape("center", center, (homographies.shape[0], 2))
    check_odd_size("kernel_size", kernel_size)
    check_choice("method", method, RENDER_METHODS)
    center = center.to(homographies)
    offsets = project_points(homographies, center) - center[:, None, :]  # (B, P, 2) px
    _check_support(offsets, kernel_size)
    if method == "splat":
        return _render_splat(offsets, kernel_size)
    # Kernel-local coordinates: kernel pixel u is image pixel u + center - radius.
    shift = center - kernel_size // 2
    local = _translation(-shift[:, 0], -shift[:, 1])[:, None] @ homographies
    local = local @ _translation(shift[:, 0], shift[:, 1])[:, None]
    if method == "warp":
        return _render_warp_windows(local, offsets, kernel_size)
    return _render_warp_full(local, kernel_size)


def imu_to_kernel(
    timestamps: torch.Tensor,
    gyro: torch.Tensor,
    accel: torch.Tensor,
    intrinsics: torch.Tensor,
    exposure: torch.Tensor,
    depth: float | torch.Tensor = 1.0,
    center: torch.Tensor | None = None,
    kernel_size: int = 65,
    num_poses: int = 30,
    integration: str = "exp",
    method: str = "warp",
) -> torch.Tensor:
    """IMU trace → blur kernel of one pixel (Algorithm 1 steps 1–5).

    Args:
        timestamps, gyro, accel, intrinsics, exposure, depth, num_poses, integration: as in
            :func:`imuedge.imu_to_homographies`.
        center: ``(B, 2)`` pixel (x, y); default the principal point ``(K[0, 2], K[1, 2])``.
        kernel_size: odd ``k``; a trajectory beyond ``k // 2 - 1`` px raises ``ValueError``.
        method: ``"warp"`` (Kornia warp of a delta), ``"splat"`` or ``"warp_full"``.

    Returns:
        ``(B, 1, k, k)`` kernel, non-negative, sum 1, for ``g = f ⊛ k`` (true convolution).
        The trajectory is drawn by ``num_poses`` points: use at least about one pose per pixel
        of blur length for a continuous kernel.

    Examples:
        >>> from imuedge import pinhole_intrinsics
        >>> from imuedge.imu import constant_motion_trace
        >>> trace = constant_motion_trace(duration=0.05, gyro=(0.0, 0.2, 0.0))  # pan right
        >>> k = imu_to_kernel(**trace, intrinsics=pinhole_intrinsics(500.0, (256, 256)), kernel_size=15)
        >>> k.shape, round(float(k.sum()), 6)
        (torch.Size([1, 1, 15, 15]), 1.0)
    """
    homographies = imu_to_homographies(
        timestamps, gyro, accel, intrinsics, exposure, depth=depth, num_poses=num_poses, integration=integration
    )
    if center is None:
        k = intrinsics if intrinsics.dim() == 3 else intrinsics.unsqueeze(0)
        center = k[:, :2, 2].expand(homographies.shape[0], 2)
    return kernel_from_homographies(homographies, center, kernel_size=kernel_size, method=method)


class IMUToKernel(nn.Module):
    """Module form of :func:`imu_to_kernel`.

    Args:
        kernel_size: odd kernel size ``k``. num_poses: poses over the exposure.
        integration: ``"exp"`` or ``"first_order"``. method: ``"warp"``, ``"splat"``, ``"warp_full"``.

    Shape:
        ``forward(timestamps (B, T), gyro (B, T, 3), accel (B, T, 3), intrinsics (B, 3, 3),
        exposure (B, 2), depth=1.0, center=None (B, 2))`` → ``(B, 1, k, k)``.
    """

    def __init__(self, kernel_size: int = 65, num_poses: int = 30, integration: str = "exp", method: str = "warp"):
        super().__init__()
        check_odd_size("kernel_size", kernel_size)
        check_int("num_poses", num_poses, 2)
        check_choice("integration", integration, INTEGRATION_METHODS)
        check_choice("method", method, RENDER_METHODS)
        self.kernel_size = kernel_size
        self.num_poses = num_poses
        self.integration = integration
        self.method = method

    def forward(
        self,
        timestamps: torch.Tensor,
        gyro: torch.Tensor,
        accel: torch.Tensor,
        intrinsics: torch.Tensor,
        exposure: torch.Tensor,
        depth: float | torch.Tensor = 1.0,
        center: torch.Tensor | None = None,
    ) -> torch.Tensor:
        return imu_to_kernel(
            timestamps,
            gyro,
            accel,
            intrinsics,
            exposure,
            depth=depth,
            center=center,
            kernel_size=self.kernel_size,
            num_poses=self.num_poses,
            integration=self.integration,
            method=self.method,
        )

    def extra_repr(self) -> str:
        return (
            f"kernel_size={self.kernel_size}, num_poses={self.num_poses}, "
            f"integration={self.integration!r}, method={self.method!r}"
        )
