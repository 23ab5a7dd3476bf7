"""DnCNN (Zhang et al. 2017): the z-step denoiser of the TLS scheme (eq. 10)."""

from __future__ import annotations

import torch
from torch import nn

from imuedge._checks import check_int, check_shape, check_tensor
from imuedge.nets.init import channels_last, orthogonal_init, zero_init


class DnCNN(nn.Module):
    """Plain convolutional denoiser: Conv+ReLU, ``depth − 2`` × (Conv+BN+ReLU), Conv.

    With the paper's sizes (``depth=17``, ``width=64``) it has 17 convolutions of 3 × 3 and batch
    normalisation in the 15 middle layers (whose convolutions have no bias, BN ``eps=1e-4``).
    ``residual=True`` (default) returns ``x − net(x)``, the residual learning of the original
    DnCNN; ``residual=False`` returns ``net(x)`` as Nan & Ji's denoiser does.

    Args:
        in_channels, out_channels: image channels (``out_channels == in_channels`` if residual).
        depth: number of convolutions, ``≥ 2``.
        width: channels of the hidden layers.
        batch_norm: batch normalisation in the middle layers (else they get a bias).
        residual: predict the noise and subtract it.
        zero_last: zero-initialise the last convolution, so that an untrained residual DnCNN is
            the identity (and a non-residual one returns 0).

    Shape:
        ``(B, in_channels, H, W)`` → ``(B, out_channels, H, W)``.

    Examples:
        >>> net = DnCNN(depth=5, width=8)
        >>> net(torch.rand(2, 1, 16, 16)).shape
        torch.Size([2, 1, 16, 16])
    """

    def __init__(
        self,
        in_channels: int = 1,
        out_channels: int = 1,
        depth: int = 17,
        width: int = 64,
        batch_norm: bool = True,
        residual: bool = True,
        zero_last: bool = False,
    ):
        super().__init__()
        check_int("in_channels", in_channels, 1)
        check_int("out_channels", out_channels, 1)
        check_int("depth", depth, 2)
        check_int("width", width, 1)
        if residual and in_channels != out_channels:
            raise ValueError(
                f"residual=True needs out_channels == in_channels, got in_channels={in_channels}, "
                f"out_channels={out_channels}"
            )
        self.in_channels = in_channels
        self.depth = depth
        self.width = width
        self.residual = residual
        layers: list[nn.Module] = [nn.Conv2d(in_channels, width, 3, padding=1), nn.ReLU(inplace=True)]
        for _ in range(depth - 2):
            layers.append(nn.Conv2d(width, width, 3, padding=1, bias=not batch_norm))
            if batch_norm:
                layers.append(nn.BatchNorm2d(width, eps=1e-4))
            layers.append(nn.ReLU(inplace=True))
        layers.append(nn.Conv2d(width, out_channels, 3, padding=1))
        self.body = nn.Sequential(*layers)
        orthogonal_init(self)
        if zero_last:
            zero_init(self.body[-1])
        channels_last(self)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        check_tensor("x", x)
        check_shape("x", x, ("B", self.in_channels, "H", "W"))
        out = self.body(x)
        return x - out if self.residual else out

    def extra_repr(self) -> str:
        return f"depth={self.depth}, width={self.width}, residual={self.residual}"
