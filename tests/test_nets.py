"""DnCNN and DualPathUNet: the stated architectures and parameter counts, shapes, gradients, bad input."""

from __future__ import annotations

import copy

import kornia
import pytest
import torch
from torch import nn

from imuedge.nets import DnCNN, DualPathUNet


def _conv(c_in: int, c_out: int, k: int = 3, bias: bool = True) -> int:
    return c_in * c_out * k * k + (c_out if bias else 0)


def _double_conv(c_in: int, c_out: int) -> int:
    # (conv without bias + BN (γ, β)) twice: batch norm makes a conv bias redundant.
    return _conv(c_in, c_out, bias=False) + 2 * c_out + _conv(c_out, c_out, bias=False) + 2 * c_out


def _count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def test_paper_dncnn_has_17_convolutions_64_channels_and_15_batch_norms():
    with torch.device("meta"):  # sizes only: skips the orthogonal initialisation
        net = DnCNN()
    convs = [m for m in net.modules() if isinstance(m, nn.Conv2d)]
    norms = [m for m in net.modules() if isinstance(m, nn.BatchNorm2d)]
    assert len(convs) == 17 and len(norms) == 15
    assert [c.out_channels for c in convs] == [64] * 16 + [1]
    assert all(c.kernel_size == (3, 3) for c in convs)
    assert [c.bias is not None for c in convs] == [True] + [False] * 15 + [True]
    assert all(n.eps == 1e-4 for n in norms)
    expected = _conv(1, 64) + 15 * (_conv(64, 64, bias=False) + 2 * 64) + _conv(64, 1)
    assert _count(net) == expected == 556_097


def test_paper_dual_path_unet_matches_nan_and_ji():
    with torch.device("meta"):
        net = DualPathUNet()
    c = 64
    ups = [net.up1, net.up2, net.up3]
    # Nan & Ji: up1 (12c → 2c), up2 (4c → c), up3 (2c → c), bilinear ×2, skips from the residual path.
    assert [(u.conv[0].in_channels, u.conv[-3].out_channels) for u in ups] == [(12 * c, 2 * c), (4 * c, c), (2 * c, c)]
    encoder = _double_conv(1, 64) + _double_conv(64, 128) + _double_conv(128, 256) + _double_conv(256, 256)
    decoder = _double_conv(768, 128) + _double_conv(256, 64) + _double_conv(128, 64) + _conv(64, 1, k=1)
    assert _count(net.residual_path) == _count(net.image_path) == encoder
    assert _count(net) == 2 * encoder + decoder == 5_979_841


def test_dncnn_residual_learning_and_plain_output():
    torch.manual_seed(0)
    x = torch.rand(2, 1, 16, 16)
    residual, plain = DnCNN(depth=4, width=8).eval(), DnCNN(depth=4, width=8, residual=False).eval()
    plain.load_state_dict(residual.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(residual(x), x - plain(x))
        torch.testing.assert_close(plain(x), plain.body(x))


@pytest.mark.parametrize(("depth", "width", "batch_norm"), [(2, 4, True), (5, 16, True), (3, 8, False)])
def test_dncnn_sizes_are_configurable(depth, width, batch_norm):
    net = DnCNN(depth=depth, width=width, batch_norm=batch_norm)
    convs = [m for m in net.modules() if isinstance(m, nn.Conv2d)]
    assert len(convs) == depth and convs[0].out_channels == width
    assert sum(isinstance(m, nn.BatchNorm2d) for m in net.modules()) == (depth - 2 if batch_norm else 0)
    assert net(torch.rand(1, 1, 9, 11)).shape == (1, 1, 9, 11)


@pytest.mark.parametrize("size", [(8, 8), (21, 33), (40, 24)])
def test_dual_path_unet_takes_any_size_from_eight(size):
    net = DualPathUNet(widths=(4, 8, 8, 8))
    out = net(torch.rand(2, 1, *size), torch.rand(2, 1, *size))
    assert out.shape == (2, 1, *size)


def test_dual_path_unet_decoder_reads_only_the_residual_paths_skips():
    torch.manual_seed(0)
    net = DualPathUNet(widths=(4, 8, 8, 8)).eval()
    residual, image = torch.rand(1, 1, 16, 16), torch.rand(1, 1, 16, 16)
    captured = {}

    def keep_only_bottleneck(module, inputs, outputs):
        captured["features"] = outputs
        # Replace the image path's skip features with noise: the output must not change.
        return [torch.randn_like(f) for f in outputs[:-1]] + [outputs[-1]]

    with torch.no_grad():
        before = net(residual, image)
        handle = net.image_path.register_forward_hook(keep_only_bottleneck)
        after = net(residual, image)
        handle.remove()
        changed_residual = net(residual, image + 0.1)
    torch.testing.assert_close(before, after)
    assert (changed_residual - before).abs().max().item() > 1e-6  # the image path still matters, via the bottleneck


def test_gradients_reach_every_parameter_of_both_nets():
    for net, inputs in (
        (DnCNN(depth=4, width=8), (torch.rand(2, 1, 12, 12),)),
        (DualPathUNet(widths=(4, 8, 8, 8)), (torch.rand(2, 1, 16, 16), torch.rand(2, 1, 16, 16))),
    ):
        net(*inputs).square().mean().backward()
        missing = [n for n, p in net.named_parameters() if p.grad is None or not bool((p.grad != 0).any())]
        assert not missing


def test_nets_drop_into_a_sequential_with_kornia_ops():
    pipeline = nn.Sequential(
        kornia.color.RgbToGrayscale(),
        kornia.filters.GaussianBlur2d((3, 3), (0.8, 0.8)),
        DnCNN(depth=3, width=8),
        kornia.enhance.Normalize(torch.tensor([0.5]), torch.tensor([0.5])),
    )
    out = pipeline(torch.rand(2, 3, 16, 16))
    assert out.shape == (2, 1, 16, 16)


def test_device_and_dtype(device, dtype):
    net = DualPathUNet(widths=(2, 4, 4, 4)).to(device=device, dtype=dtype)
    x = torch.rand(1, 1, 16, 16, device=device, dtype=dtype)
    assert net(x, x).dtype == dtype
    assert DnCNN(depth=3, width=4).to(device=device, dtype=dtype)(x).dtype == dtype


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="^depth must be >= 2"):
        DnCNN(depth=1)
    with pytest.raises(TypeError, match="^width must be an int"):
        DnCNN(width=8.0)
    with pytest.raises(ValueError, match="^residual=True needs out_channels == in_channels"):
        DnCNN(in_channels=3, out_channels=1)
    with pytest.raises(ValueError, match="^x must have shape"):
        DnCNN(depth=3, width=4)(torch.rand(1, 3, 8, 8))
    with pytest.raises(ValueError, match="^widths must hold 4"):
        DualPathUNet(widths=(8, 16, 32))
    with pytest.raises(ValueError, match="^widths must be >= 1"):
        DualPathUNet(widths=(8, 0, 32, 32))
    net = DualPathUNet(widths=(2, 2, 2, 2))
    with pytest.raises(ValueError, match="^image must have shape"):
        net(torch.rand(1, 1, 16, 16), torch.rand(1, 1, 16, 12))
    with pytest.raises(ValueError, match="^residual must be at least 8"):
        net(torch.rand(1, 1, 4, 16), torch.rand(1, 1, 4, 16))
    with pytest.raises(TypeError, match="^image has dtype"):
        net(torch.rand(1, 1, 8, 8), torch.rand(1, 1, 8, 8, dtype=torch.float64))


def _with_running_statistics(net: torch.nn.Module, seed: int = 0) -> torch.nn.Module:
    # Fresh batch norms are the identity (mean 0, var 1, γ 1, β 0): give them trained-looking values.
    gen = torch.Generator().manual_seed(seed)
    for norm in (m for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d)):
        count = norm.num_features
        norm.running_mean.copy_(0.3 * torch.randn(count, generator=gen))
        norm.running_var.copy_(0.5 + torch.rand(count, generator=gen))
        norm.weight.data.copy_(1 + 0.2 * torch.randn(count, generator=gen))
        norm.bias.data.copy_(0.1 * torch.randn(count, generator=gen))
    return net.eval()


def test_fused_batch_norm_gives_the_unfused_outputs_in_float64():
    from imuedge.nets import fuse_batch_norm

    x = torch.rand(2, 1, 24, 20, dtype=torch.float64)
    dncnn = _with_running_statistics(DnCNN(width=8, depth=5).double())
    with torch.no_grad():
        expected = dncnn(x)
        fused = fuse_batch_norm(copy.deepcopy(dncnn))
        torch.testing.assert_close(fused(x), expected, rtol=1e-12, atol=1e-12)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in dncnn.modules())  # the copy was fused, not this
    unet = _with_running_statistics(DualPathUNet(widths=(4, 8, 8, 8)).double(), seed=1)
    residual, image = torch.rand(2, 2, 1, 24, 24, dtype=torch.float64)
    with torch.no_grad():
        expected = unet(residual, image)
        got = fuse_batch_norm(copy.deepcopy(unet))(residual, image)
    torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-12)


def test_batch_norm_in_training_mode_is_not_folded():
    from imuedge.nets import fuse_batch_norm

    with pytest.raises(ValueError, match="^module must be in eval mode"):
        fuse_batch_norm(DnCNN(width=4, depth=3))
