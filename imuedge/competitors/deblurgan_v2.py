"""DeblurGAN-v2 (Kupyn et al., ICCV 2019): a blind FPN-MobileNetV2 generator trained as a relativistic LS-GAN.

The method sees only the blurred image: no kernel, no IMU (``forward`` ignores its ``kernel``
argument). It is built untrained; this module re-implements, from the paper and the facts of the
authors' code (VITA-Group/DeblurGANv2, ``fpn_mobilenet.py``, ``losses.py``, ``train.py``):

* Generator (:class:`DeblurGANv2Generator`): a MobileNetV2 backbone tapped after ``features[0:2]``,
  ``[2:4]``, ``[4:7]``, ``[7:11]``, ``[11:16]`` (16/24/32/64/160 channels at strides 2/4/8/16/32),
  a feature pyramid (1 × 1 laterals, nearest top-down upsampling, 3 × 3 conv + norm + ReLU), four
  two-conv heads brought to stride 4 and concatenated, two smoothing convs (the second after adding
  the stride-2 lateral), and a final 3 × 3 conv whose ``tanh`` is a residual:
  ``output = clamp(tanh(final) + x, −1, 1)`` in ``[−1, 1]`` image units.
* Discriminator (:class:`DoubleScaleDiscriminator`, ``d_name: double_gan``): a 3-layer PatchGAN and a
  5-layer "full" NLayerDiscriminator; their losses are averaged.
* Loss (:class:`RelativisticLSLoss`, ``ragan-ls``): relativistic least squares against the mean of
  50-sample pools of past predictions, one pair of pools per discriminator.
* Content loss (:class:`ContentLoss`), Adam 1e-4 for both networks, D step then G step on one
  generator forward, ``adv_lambda = 0.001``; the D loss is also scaled by ``adv_lambda``, as in
  the authors' ``train.py``.

Deviations from the original (each also named where it happens):

* grey input and output (``channels = 1``); the original is RGB;
* no ImageNet weights: the backbone starts from the MobileNetV2 reference initialisation, so the
  3 warm-up epochs with a frozen backbone are dropped;
* the VGG19 conv3_3 term of the content loss (0.006 · feature MSE) needs ImageNet weights; it is
  replaced by an L1 loss on Sobel image gradients (weight 0.25, which makes it as large as the
  0.5 · MSE pixel term on blurred inputs of the default dead-leaves data: measured ratio 0.28,
  median 0.23, over 48 pairs);
* only ``features[0:16]`` of MobileNetV2 are built (the original builds and never uses the rest);
* instance norm without running statistics, so ``eval()`` gives the same instance statistics as
  ``train()`` (the original tracks running stats but runs inference in train mode, which is the
  same for instance norm); the backbone's batch norm uses its running statistics in ``eval()``
  (the original used batch statistics at inference too);
* inputs are padded at the bottom/right by reflection (replication when too small) to the next
  multiple of 32 and cropped back; the original pads with zeros to ``(h // 32 + 1) · 32``;
* no linear learning-rate decay from epoch 50 of 200 (the epoch budget is the trainer's).

Under DDP use ``strategy="ddp_find_unused_parameters_true"``: each backward reaches only one network.
"""

from __future__ import annotations

from collections import deque
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from kornia.filters import spatial_gradient
from torch import nn

from imuedge._checks import check_finite, check_image, check_int, check_number, check_shape, check_tensor
from imuedge.nets.init import channels_last

#: MobileNetV2 inverted-residual settings ``(expansion t, channels c, repeats n, first stride s)``.
MOBILENET_V2_SETTINGS: tuple[tuple[int, int, int, int], ...] = (
    (1, 16, 1, 1),
    (6, 24, 2, 2),
    (6, 32, 3, 2),
    (6, 64, 4, 2),
    (6, 96, 3, 1),
    (6, 160, 3, 2),
    (6, 320, 1, 1),
)
#: End indices (exclusive) of the ``features`` slices the FPN taps: ``[0:2], [2:4], [4:7], [7:11], [11:16]``.
TAP_ENDS: tuple[int, ...] = (2, 4, 7, 11, 16)
#: The generator needs sizes that are multiples of this (its coarsest stride).
SIZE_MULTIPLE = 32


def _make_divisible(value: float, divisor: int = 8) -> int:
    # MobileNetV2's channel rounding: nearest multiple of `divisor`, never below 90 % of `value`.
    rounded = max(divisor, int(value + divisor / 2) // divisor * divisor)
    return rounded + divisor if rounded < 0.9 * value else rounded


def _instance_norm(channels: int) -> nn.InstanceNorm2d:
    # No running statistics: eval() then normalises exactly like train(), which is how the original
    # (running stats tracked but inference in train mode) behaves.
    return nn.InstanceNorm2d(channels, affine=False, track_running_stats=False)


def _preset(presets: dict[str, dict], name: str) -> dict:
    if name not in presets:
        raise ValueError(f"preset must be one of {list(presets)}, got {name!r}")
    return dict(presets[name])


class InvertedResidual(nn.Module):
    """MobileNetV2 block: 1 × 1 expansion (skipped for ``t = 1``), 3 × 3 depthwise, linear 1 × 1 projection.

    Batch norm after every conv, ReLU6 after the first two; a skip connection when the stride is 1
    and the channels are kept.

    Args:
        in_channels, out_channels: channels in and out. stride: of the depthwise conv (1 or 2).
        expand_ratio: ``t``, hidden channels ``round(in_channels · t)``.

    Shape:
        ``(B, in_channels, H, W)`` → ``(B, out_channels, ⌈H / stride⌉, ⌈W / stride⌉)``.

    Examples:
        >>> InvertedResidual(16, 24, stride=2, expand_ratio=6)(torch.rand(1, 16, 8, 8)).shape
        torch.Size([1, 24, 4, 4])
    """

    def __init__(self, in_channels: int, out_channels: int, stride: int, expand_ratio: int):
        super().__init__()
        if stride not in (1, 2):
            raise ValueError(f"stride must be 1 or 2, got {stride}")
        hidden = round(in_channels * expand_ratio)
        layers: list[nn.Module] = []
        if expand_ratio != 1:
            layers += [nn.Conv2d(in_channels, hidden, 1, bias=False), nn.BatchNorm2d(hidden), nn.ReLU6(inplace=True)]
        layers += [
            nn.Conv2d(hidden, hidden, 3, stride, 1, groups=hidden, bias=False),
            nn.BatchNorm2d(hidden),
            nn.ReLU6(inplace=True),
            nn.Conv2d(hidden, out_channels, 1, bias=False),
            nn.BatchNorm2d(out_channels),
        ]
        self.conv = nn.Sequential(*layers)
        self.use_skip = stride == 1 and in_channels == out_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv(x) if self.use_skip else self.conv(x)


class MobileNetV2Encoder(nn.Module):
    """The MobileNetV2 layers DeblurGAN-v2's FPN taps: ``features[0:16]``, returned as five encoder maps.

    ``features[0]`` is the stem (3 × 3 conv, stride 2, 32 · width channels, BN, ReLU6), then the
    inverted-residual blocks of :data:`MOBILENET_V2_SETTINGS` in order. The taps are the outputs of
    ``features[0:2]``, ``[2:4]``, ``[4:7]``, ``[7:11]``, ``[11:16]``: for ``width_mult = 1`` 16, 24,
    32, 64 and 160 channels at strides 2, 4, 8, 16 and 32 (channels scale with ``width_mult``,
    rounded to multiples of 8). Weights start from the MobileNetV2 reference initialisation (He
    normal, fan-out), not from ImageNet.

    Args:
        in_channels: image channels. width_mult: channel multiplier.

    Shape:
        ``(B, in_channels, H, W)`` with ``H, W`` multiples of 32 → five ``(B, C_i, H / s_i, W / s_i)``.

    Examples:
        >>> encoder = MobileNetV2Encoder(in_channels=1)
        >>> [tuple(t.shape[1:]) for t in encoder(torch.rand(1, 1, 64, 64))]
        [(16, 32, 32), (24, 16, 16), (32, 8, 8), (64, 4, 4), (160, 2, 2)]
    """

    def __init__(self, in_channels: int = 1, width_mult: float = 1.0):
        super().__init__()
        check_int("in_channels", in_channels, 1)
        check_number("width_mult", width_mult)
        channels = _make_divisible(32 * width_mult)
        layers: list[nn.Module] = [
            nn.Sequential(
                nn.Conv2d(in_channels, channels, 3, 2, 1, bias=False), nn.BatchNorm2d(channels), nn.ReLU6(inplace=True)
            )
        ]
        for expand, base_channels, repeats, stride in MOBILENET_V2_SETTINGS:
            out_channels = _make_divisible(base_channels * width_mult)
            for index in range(repeats):
                layers.append(InvertedResidual(channels, out_channels, stride if index == 0 else 1, expand))
                channels = out_channels
        # Only what the FPN reads: the original builds the rest (features[16:], classifier) and never uses it.
        self.features = nn.Sequential(*layers[: TAP_ENDS[-1]])
        self.tap_channels = tuple(self._out_channels(self.features[end - 1]) for end in TAP_ENDS)
        self._init_weights()

    @staticmethod
    def _out_channels(layer: nn.Module) -> int:
        return [m for m in layer.modules() if isinstance(m, nn.Conv2d)][-1].out_channels

    def _init_weights(self) -> None:
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out")
            elif isinstance(module, nn.BatchNorm2d):
                nn.init.ones_(module.weight)
                nn.init.zeros_(module.bias)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        taps, start = [], 0
        for end in TAP_ENDS:
            for index in range(start, end):
                x = self.features[index](x)
            taps.append(x)
            start = end
        return taps


def _conv_norm_relu(in_channels: int, out_channels: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(in_channels, out_channels, 3, padding=1), _instance_norm(out_channels), nn.ReLU())


def _fpn_head(in_channels: int, channels: int) -> nn.Sequential:
    # FPNHead(F, N, N): two bias-free 3 × 3 convs with ReLU, no norm.
    return nn.Sequential(
        nn.Conv2d(in_channels, channels, 3, padding=1, bias=False),
        nn.ReLU(),
        nn.Conv2d(channels, channels, 3, padding=1, bias=False),
        nn.ReLU(),
    )


def _upsample(x: torch.Tensor, factor: int) -> torch.Tensor:
    return x if factor == 1 else F.interpolate(x, scale_factor=factor, mode="nearest")


def _pad_to_multiple(x: torch.Tensor, multiple: int) -> torch.Tensor:
    """Pad ``x`` at the bottom and right to the next multiple (reflect; replicate when the image is too small)."""
    height, width = x.shape[-2:]
    pad_h, pad_w = -height % multiple, -width % multiple
    if pad_h == 0 and pad_w == 0:
        return x
    mode = "reflect" if pad_h < height and pad_w < width else "replicate"
    return F.pad(x, (0, pad_w, 0, pad_h), mode=mode)


class DeblurGANv2Generator(nn.Module):
    """DeblurGAN-v2's FPN-MobileNetV2 generator, blind: the image in, the deblurred image out.

    The image ``x`` in ``[0, 1]`` is mapped to ``2x − 1``, padded to a multiple of 32, and
    restored as ``clamp(tanh(final) + (2x − 1), −1, 1)``; the result is cropped back and mapped to
    ``[0, 1]``. So the output is always in ``[0, 1]`` and differs from the input by at most 0.5
    (the tanh residual's bound of 1 in ``[−1, 1]`` units).

    Args:
        channels: image channels (1: grey; the original is RGB).
        width_mult: MobileNetV2 width multiplier (channels rounded to multiples of 8).
        num_filters: ``N``, channels of the four heads (the second smoothing conv has ``N / 2``).
        num_filters_fpn: ``F``, channels of the pyramid; the stride-2 lateral has ``F / 2``, which is
            added to the ``N`` smoothed channels, so ``F = 2 N`` (as in the original's 128 / 64).

    Shape:
        ``forward(blurred (B, channels, H, W), kernel=None)`` → ``[output (B, channels, H, W)]``, any
        ``H, W``; the kernel is ignored (the method is blind).

    Examples:
        >>> net = DeblurGANv2Generator.from_preset("small")
        >>> [out] = net(torch.rand(2, 1, 45, 71))
        >>> out.shape, bool(out.min() >= 0 and out.max() <= 1)
        (torch.Size([2, 1, 45, 71]), True)
    """

    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {
        "small": {"width_mult": 0.5, "num_filters": 32, "num_filters_fpn": 64},
        "paper": {"width_mult": 1.0, "num_filters": 64, "num_filters_fpn": 128},
    }

    def __init__(self, channels: int = 1, width_mult: float = 1.0, num_filters: int = 64, num_filters_fpn: int = 128):
        super().__init__()
        check_int("channels", channels, 1)
        check_int("num_filters", num_filters, 2)
        check_int("num_filters_fpn", num_filters_fpn, 2)
        if num_filters % 2 or num_filters_fpn != 2 * num_filters:
            raise ValueError(
                "num_filters must be even and num_filters_fpn == 2 * num_filters (the stride-2 lateral of "
                f"num_filters_fpn / 2 channels is added to num_filters channels), got num_filters={num_filters}, "
                f"num_filters_fpn={num_filters_fpn}"
            )
        self.channels, self.width_mult = channels, float(width_mult)
        self.num_filters, self.num_filters_fpn = num_filters, num_filters_fpn
        self.encoder = MobileNetV2Encoder(channels, width_mult)
        c0, c1, c2, c3, c4 = self.encoder.tap_channels
        fpn = num_filters_fpn
        self.lateral0 = nn.Conv2d(c0, fpn // 2, 1, bias=False)
        self.lateral1 = nn.Conv2d(c1, fpn, 1, bias=False)
        self.lateral2 = nn.Conv2d(c2, fpn, 1, bias=False)
        self.lateral3 = nn.Conv2d(c3, fpn, 1, bias=False)
        self.lateral4 = nn.Conv2d(c4, fpn, 1, bias=False)
        self.td1, self.td2, self.td3 = (_conv_norm_relu(fpn, fpn) for _ in range(3))
        self.head1, self.head2, self.head3, self.head4 = (_fpn_head(fpn, num_filters) for _ in range(4))
        self.smooth = _conv_norm_relu(4 * num_filters, num_filters)
        self.smooth2 = _conv_norm_relu(num_filters, num_filters // 2)
        self.final = nn.Conv2d(num_filters // 2, channels, 3, padding=1)
        channels_last(self)

    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> DeblurGANv2Generator:
        """Build a preset (``"small"`` or ``"paper"``) with some arguments replaced."""
        return cls(**{**_preset(cls.PRESETS, name), **overrides})

    def pyramid(self, x: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The FPN of ``x`` (``[−1, 1]`` units, sizes multiples of 32): ``(lateral0, map1, map2, map3, map4)``."""
        enc0, enc1, enc2, enc3, enc4 = self.encoder(x)
        map4 = self.lateral4(enc4)
        map3 = self.td1(self.lateral3(enc3) + _upsample(map4, 2))
        map2 = self.td2(self.lateral2(enc2) + _upsample(map3, 2))
        map1 = self.td3(self.lateral1(enc1) + _upsample(map2, 2))
        return self.lateral0(enc0), map1, map2, map3, map4

    def residual_logits(self, x: torch.Tensor) -> torch.Tensor:
        """The final conv's output (before tanh) for ``x`` in ``[−1, 1]`` units with sizes multiples of 32."""
        map0, map1, map2, map3, map4 = self.pyramid(x)
        heads = [
            _upsample(self.head4(map4), 8),
            _upsample(self.head3(map3), 4),
            _upsample(self.head2(map2), 2),
            self.head1(map1),
        ]
        smoothed = _upsample(self.smooth(torch.cat(heads, dim=1)), 2)
        smoothed = _upsample(self.smooth2(smoothed + map0), 2)
        return self.final(smoothed)

    def forward(self, blurred: torch.Tensor, kernel: torch.Tensor | None = None) -> list[torch.Tensor]:
        check_image("blurred", blurred)
        check_shape("blurred", blurred, ("B", self.channels, "H", "W"))
        check_finite("blurred", blurred)
        height, width = blurred.shape[-2:]
        x = _pad_to_multiple(2 * blurred - 1, SIZE_MULTIPLE)
        restored = (torch.tanh(self.residual_logits(x)) + x).clamp(-1, 1)
        return [(restored[..., :height, :width] + 1) / 2]

    def extra_repr(self) -> str:
        return f"width_mult={self.width_mult}, num_filters={self.num_filters}, num_filters_fpn={self.num_filters_fpn}"


class NLayerDiscriminator(nn.Module):
    """pix2pix-style discriminator with instance norm: a map of real/fake scores (no sigmoid).

    ``Conv4×4(s2, p2)`` + LeakyReLU(0.2); ``n_layers − 1`` × [``Conv4×4(s2, p2)`` + IN + LeakyReLU] with
    ``ndf · min(2^n, 8)`` channels; ``Conv4×4(s1, p2)`` to ``ndf · min(2^n_layers, 8)`` + IN + LeakyReLU;
    ``Conv4×4(s1, p2)`` → 1 channel. Every conv has a bias (the original's ``use_bias`` with instance norm).

    Args:
        in_channels: image channels. ndf: channels of the first conv. n_layers: stride-2 convs.

    Shape:
        ``(B, in_channels, H, W)`` → ``(B, 1, h, w)``.

    Examples:
        >>> NLayerDiscriminator(1, ndf=8, n_layers=3)(torch.rand(2, 1, 64, 64)).shape
        torch.Size([2, 1, 11, 11])
    """

    def __init__(self, in_channels: int = 1, ndf: int = 64, n_layers: int = 3):
        super().__init__()
        check_int("in_channels", in_channels, 1)
        check_int("ndf", ndf, 1)
        check_int("n_layers", n_layers, 1)
        self.n_layers = n_layers
        layers: list[nn.Module] = [nn.Conv2d(in_channels, ndf, 4, 2, 2), nn.LeakyReLU(0.2, inplace=True)]
        previous = ndf
        for n in range(1, n_layers + 1):
            # Stride 2 up to n_layers − 1, then one stride-1 conv before the 1-channel output.
            channels = ndf * min(2**n, 8)
            stride = 2 if n < n_layers else 1
            layers += [nn.Conv2d(previous, channels, 4, stride, 2), _instance_norm(channels), nn.LeakyReLU(0.2, True)]
            previous = channels
        layers.append(nn.Conv2d(channels, 1, 4, 1, 2))
        self.body = nn.Sequential(*layers)
        channels_last(self)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x)


class DoubleScaleDiscriminator(nn.Module):
    """DeblurGAN-v2's ``double_gan``: a PatchGAN (``patch_layers = 3``) and a "full" one (``full_layers = 5``).

    Args:
        in_channels: image channels. ndf: first-layer channels of both.
        patch_layers, full_layers: ``n_layers`` of the two :class:`NLayerDiscriminator`.

    Shape:
        ``(B, in_channels, H, W)`` → ``[patch scores (B, 1, h, w), full scores (B, 1, h', w')]``.

    Examples:
        >>> net = DoubleScaleDiscriminator.from_preset("small")
        >>> [tuple(p.shape) for p in net(torch.rand(2, 1, 64, 64))]
        [(2, 1, 11, 11), (2, 1, 5, 5)]
    """

    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {
        "small": {"ndf": 16, "patch_layers": 3, "full_layers": 5},
        "paper": {"ndf": 64, "patch_layers": 3, "full_layers": 5},
    }

    def __init__(self, in_channels: int = 1, ndf: int = 64, patch_layers: int = 3, full_layers: int = 5):
        super().__init__()
        check_int("in_channels", in_channels, 1)
        self.in_channels = in_channels
        self.patch = NLayerDiscriminator(in_channels, ndf, patch_layers)
        self.full = NLayerDiscriminator(in_channels, ndf, full_layers)

    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> DoubleScaleDiscriminator:
        """Build a preset (``"small"`` or ``"paper"``) with some arguments replaced."""
        return cls(**{**_preset(cls.PRESETS, name), **overrides})

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        check_image("images", images)
        check_shape("images", images, ("B", self.in_channels, "H", "W"))
        return [self.patch(images), self.full(images)]


class RelativisticLSLoss(nn.Module):
    """Relativistic least-squares GAN loss with pools of past predictions (DeblurGAN-v2's ``ragan-ls``).

    With ``r = D(real)``, ``f = D(fake)`` and the means ``r̄``, ``f̄`` of the (detached) pools,

    * :meth:`discriminator_loss`: first adds every sample's predictions to the pools (FIFO of
      ``pool_size`` samples), then returns ``½ [mean((r − f̄ − 1)²) + mean((f − r̄ + 1)²)]``;
    * :meth:`generator_loss`: queries the pools without adding and returns
      ``½ [mean((r − f̄ + 1)²) + mean((f − r̄ − 1)²)]``.

    ``f̄`` is the mean of all pooled elements (as the original's ``mean(cat(pool))``). With
    ``pool_size = 0``, or before any discriminator step, the means are those of the current
    (detached) predictions. The pools are not part of the state dict (a resumed run refills them
    within ``pool_size / batch`` steps).

    Args:
        pool_size: pooled samples per side (original 50), ``≥ 0``.

    Shape:
        ``pred_real``, ``pred_fake``: ``(B, ...)`` score maps → scalar.

    Examples:
        >>> loss = RelativisticLSLoss(pool_size=0)
        >>> loss.discriminator_loss(torch.ones(2, 1, 3, 3), -torch.ones(2, 1, 3, 3)).item()
        1.0
    """

    def __init__(self, pool_size: int = 50):
        super().__init__()
        self.pool_size = check_int("pool_size", pool_size, 0)
        self.real_pool: deque[torch.Tensor] = deque(maxlen=max(pool_size, 1))
        self.fake_pool: deque[torch.Tensor] = deque(maxlen=max(pool_size, 1))

    def reset(self) -> None:
        """Empty both pools."""
        self.real_pool.clear()
        self.fake_pool.clear()

    def _add(self, pool: deque[torch.Tensor], predictions: torch.Tensor) -> None:
        if self.pool_size > 0:
            # A copy: the pool must not see later in-place changes of the predictions.
            pool.extend(predictions.detach().flatten(1).clone().unbind(0))

    def _mean(self, pool: deque[torch.Tensor], predictions: torch.Tensor) -> torch.Tensor:
        if self.pool_size == 0 or not pool:
            return predictions.detach().mean()
        return torch.cat(list(pool)).mean()

    @staticmethod
    def _check(pred_real: torch.Tensor, pred_fake: torch.Tensor) -> None:
        check_tensor("pred_real", pred_real)
        check_tensor("pred_fake", pred_fake)
        if pred_real.dim() < 1 or pred_fake.dim() < 1:
            raise ValueError("pred_real and pred_fake must have a batch dimension, got scalars")

    def discriminator_loss(self, pred_real: torch.Tensor, pred_fake: torch.Tensor) -> torch.Tensor:
        """The discriminator's loss; adds this batch to the pools first."""
        self._check(pred_real, pred_fake)
        self._add(self.fake_pool, pred_fake)
        self._add(self.real_pool, pred_real)
        fake_mean, real_mean = self._mean(self.fake_pool, pred_fake), self._mean(self.real_pool, pred_real)
        return 0.5 * ((pred_real - fake_mean - 1).pow(2).mean() + (pred_fake - real_mean + 1).pow(2).mean())

    def generator_loss(self, pred_real: torch.Tensor, pred_fake: torch.Tensor) -> torch.Tensor:
        """The generator's adversarial loss; the pools are read, not updated."""
        self._check(pred_real, pred_fake)
        fake_mean, real_mean = self._mean(self.fake_pool, pred_fake), self._mean(self.real_pool, pred_real)
        return 0.5 * ((pred_real - fake_mean + 1).pow(2).mean() + (pred_fake - real_mean - 1).pow(2).mean())

    def extra_repr(self) -> str:
        return f"pool_size={self.pool_size}"


class ContentLoss(nn.Module):
    """``pixel_weight · MSE + gradient_weight · L1(Sobel gradients)`` between an estimate and the sharp image.

    The original's content loss is ``0.5 · MSE + 0.006 · MSE(VGG19 conv3_3)``; the VGG term needs
    ImageNet weights, so it is replaced by a weight-free L1 loss on normalised Sobel gradients
    (:func:`kornia.filters.spatial_gradient`, mean over both directions), which also rewards sharp
    edges. Its default weight 0.25 makes it as large as the pixel term on blurred inputs of the
    default dead-leaves data.

    Args:
        pixel_weight, gradient_weight: weights ``≥ 0`` of the two terms.

    Shape:
        ``(B, C, H, W)``, ``(B, C, H, W)`` → scalar.

    Examples:
        >>> image = torch.rand(1, 1, 16, 16)
        >>> ContentLoss()(image, image).item()
        0.0
    """

    def __init__(self, pixel_weight: float = 0.5, gradient_weight: float = 0.25):
        super().__init__()
        self.pixel_weight = check_number("pixel_weight", pixel_weight, inclusive=True)
        self.gradient_weight = check_number("gradient_weight", gradient_weight, inclusive=True)

    def forward(self, estimate: torch.Tensor, sharp: torch.Tensor) -> torch.Tensor:
        check_image("estimate", estimate)
        check_image("sharp", sharp)
        if estimate.shape != sharp.shape:
            raise ValueError(
                f"estimate and sharp must have the same shape, got {tuple(estimate.shape)} and {tuple(sharp.shape)}"
            )
        loss = self.pixel_weight * F.mse_loss(estimate, sharp)
        if self.gradient_weight:
            difference = spatial_gradient(estimate, normalized=True) - spatial_gradient(sharp, normalized=True)
            loss = loss + self.gradient_weight * difference.abs().mean()
        return loss

    def extra_repr(self) -> str:
        return f"pixel_weight={self.pixel_weight}, gradient_weight={self.gradient_weight}"
