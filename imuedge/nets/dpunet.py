"""Dual-Path U-Net (Nan & Ji 2020): the u-step that estimates the kernel-error term (eq. 11).

Two encoders of the same shape read the residual ``g − k̂ ⊛ f`` and the estimate ``f``; their
bottlenecks are concatenated, and the decoder takes its skip connections from the residual path
only. With ``widths = (c1, c2, c3, c4)``:

* encoder: double conv ``1 → c1``, then three × (max-pool 2, double conv) to ``c2, c3, c4``;
* decoder: bilinear up + concat skip + double conv ``2 c4 + c3 → c2``, ``2 c2 → c1``,
  ``2 c1 → c1``, then a 1 × 1 conv to one channel.

A double conv is (Conv 3 × 3 + BN + ReLU) × 2; its convolutions have no bias when batch norm follows
(Nan & Ji's have one, which batch norm cancels: 3,328 fewer parameters at the paper's widths,
the same function). The paper's widths ``(64, 128, 256, 256)`` give
Nan & Ji's ``up1 (12c → 2c)``, ``up2 (4c → c)``, ``up3 (2c → c)`` with ``c = 64``. Upsampling
goes to the skip's exact size, so any ``H, W ≥ 8`` works (e.g. 321 × 481).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from imuedge._checks import check_int, check_same_device_dtype, check_shape, check_tensor
from imuedge.nets.init import channels_last, orthogonal_init, zero_init


def _double_conv(in_channels: int, out_channels: int, batch_norm: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for channels in (in_channels, out_channels):
        # No bias before batch norm: its mean subtraction cancels it (the bias is BN's shift).
        layers.append(nn.Conv2d(channels, out_channels, 3, padding=1, bias=not batch_norm))
        if batch_norm:
            layers.append(nn.BatchNorm2d(out_channels))
        layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class _Encoder(nn.Module):
    def __init__(self, in_channels: int, widths: Sequence[int], batch_norm: bool):
        super().__init__()
        self.inc = _double_conv(in_channels, widths[0], batch_norm)
        self.downs = nn.ModuleList(_double_conv(a, b, batch_norm) for a, b in zip(widths[:-1], widths[1:], strict=True))

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        features = [self.inc(x)]
        for down in self.downs:
            features.append(down(F.max_pool2d(features[-1], 2)))
        return features


class _Up(nn.Module):
    def __init__(self, in_channels: int, out_channels: int, batch_norm: bool):
        super().__init__()
        self.conv = _double_conv(in_channels, out_channels, batch_norm)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=True)
        return self.conv(torch.cat((skip, x), dim=1))


class DualPathUNet(nn.Module):
    """Dual-encoder U-Net ``u = net(residual, image)`` (module docstring).

    Args:
        in_channels: channels of each input (1 in the deblurring network).
        widths: encoder widths ``(c1, c2, c3, c4)``; the paper's are ``(64, 128, 256, 256)``.
        batch_norm: batch normalisation in every double conv.
        zero_last: zero-initialise the 1 × 1 output convolution, so that an untrained network
            returns ``u = 0`` (no kernel-error correction until it has learned one).

    Shape:
        ``forward(residual (B, C, H, W), image (B, C, H, W))`` → ``(B, 1, H, W)``, ``H, W ≥ 8``.

    Examples:
        >>> net = DualPathUNet(widths=(4, 8, 8, 8))
        >>> net(torch.rand(1, 1, 20, 24), torch.rand(1, 1, 20, 24)).shape
        torch.Size([1, 1, 20, 24])
    """

    def __init__(
        self,
        in_channels: int = 1,
        widths: Sequence[int] = (64, 128, 256, 256),
        batch_norm: bool = True,
        zero_last: bool = False,
    ):
        super().__init__()
        check_int("in_channels", in_channels, 1)
        widths = tuple(widths)
        if len(widths) != 4:
            raise ValueError(f"widths must hold 4 encoder widths (c1, c2, c3, c4), got {widths}")
        for width in widths:
            check_int("widths", width, 1)
        c1, c2, c3, c4 = widths
        self.in_channels = in_channels
        self.widths = widths
        self.residual_path = _Encoder(in_channels, widths, batch_norm)
        self.image_path = _Encoder(in_channels, widths, batch_norm)
        self.up1 = _Up(2 * c4 + c3, c2, batch_norm)
        self.up2 = _Up(2 * c2, c1, batch_norm)
        self.up3 = _Up(2 * c1, c1, batch_norm)
        self.out = nn.Conv2d(c1, 1, 1)
        orthogonal_init(self)
        if zero_last:
            zero_init(self.out)
        channels_last(self)

    def forward(self, residual: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
        check_tensor("residual", residual)
        check_shape("residual", residual, ("B", self.in_channels, "H", "W"))
        check_tensor("image", image)
        check_shape("image", image, tuple(residual.shape))
        check_same_device_dtype(("residual", residual), ("image", image))
        if min(residual.shape[-2:]) < 8:
            raise ValueError(f"residual must be at least 8 × 8 (three poolings), got {tuple(residual.shape[-2:])}")
        r1, r2, r3, r4 = self.residual_path(residual)
        i4 = self.image_path(image)[-1]
        x = torch.cat((r4, i4), dim=1)
        x = self.up1(x, r3)
        x = self.up2(x, r2)
        x = self.up3(x, r1)
        return self.out(x)

    def extra_repr(self) -> str:
        return f"widths={self.widths}"
