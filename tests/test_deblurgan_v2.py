"""DeblurGAN-v2 (imuedge.competitors.deblurgan_v2): generator, discriminators, RaGAN-LS loss, training."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from helpers import quiet_trainer
from torch import nn
from torch.utils.data import DataLoader

import imuedge.competitors.deblurgan_v2 as dg
from imuedge.competitors.deblurgan_v2 import (
    ContentLoss,
    DeblurGANv2Generator,
    DoubleScaleDiscriminator,
    MobileNetV2Encoder,
    NLayerDiscriminator,
    RelativisticLSLoss,
)
from imuedge.competitors.training import DeblurGANv2Module
from imuedge.lit import load_module

TINY_G = {"width_mult": 0.25, "num_filters": 8, "num_filters_fpn": 16}
TINY_D = {"ndf": 4}


def _tiny_generator(seed: int = 0) -> DeblurGANv2Generator:
    torch.manual_seed(seed)
    return DeblurGANv2Generator(**TINY_G)


def _tiny_module(**kwargs) -> DeblurGANv2Module:
    torch.manual_seed(0)
    return DeblurGANv2Module(overrides=TINY_G, discriminator_overrides=TINY_D, **kwargs)


def _batches(count: int = 3, size: int = 2, side: int = 64) -> list[dict]:
    gen = torch.Generator().manual_seed(1)
    items = []
    for _ in range(count * size):
        kernel = torch.rand(1, 33, 33, generator=gen)
        sharp = torch.rand(1, side, side, generator=gen)
        blurred = F.avg_pool2d(sharp[None], 5, stride=1, padding=2, count_include_pad=False)[0]
        edges = (torch.rand(1, side, side, generator=gen) > 0.9).float()
        items.append({"blurred": blurred, "kernel": kernel / kernel.sum(), "sharp": sharp, "edges": edges})
    return items


def _snapshot(tensors) -> list[torch.Tensor]:
    return [t.detach().clone() for t in tensors]


def _same(before: list[torch.Tensor], tensors) -> bool:
    return all(torch.equal(a, b.detach()) for a, b in zip(before, tensors, strict=True))


def test_make_divisible_rounds_to_multiples_of_eight():
    assert [dg._make_divisible(v) for v in (32, 16, 12, 8, 4, 80, 48, 41)] == [32, 16, 16, 8, 8, 80, 48, 40]


def test_backbone_taps_channels_and_strides_at_width_one(one_thread):
    encoder = MobileNetV2Encoder(in_channels=1, width_mult=1.0).eval()
    assert len(encoder.features) == 16
    taps = encoder(torch.rand(1, 1, 64, 96))
    assert [t.shape[1] for t in taps] == [16, 24, 32, 64, 160] == list(encoder.tap_channels)
    assert [(64 // t.shape[2], 96 // t.shape[3]) for t in taps] == [(s, s) for s in (2, 4, 8, 16, 32)]
    # The stem: 3 × 3 conv stride 2 to 32 channels + BN + ReLU6; block 1 is the t = 1 block (no expansion conv).
    stem = encoder.features[0]
    assert (stem[0].in_channels, stem[0].out_channels, stem[0].stride, stem[0].kernel_size) == (1, 32, (2, 2), (3, 3))
    assert isinstance(stem[1], nn.BatchNorm2d) and isinstance(stem[2], nn.ReLU6)
    assert sum(isinstance(m, nn.Conv2d) for m in encoder.features[1].modules()) == 2
    # Skip connections exactly where stride 1 keeps the channels.
    assert [block.use_skip for block in encoder.features[1:]] == [
        False,
        False,
        True,
        False,
        True,
        True,
        False,
        True,
        True,
        True,
        False,
        True,
        True,
        False,
        True,
    ]


def test_backbone_width_multiplier_scales_taps(one_thread):
    encoder = MobileNetV2Encoder(in_channels=1, width_mult=0.5)
    assert encoder.tap_channels == (8, 16, 16, 32, 80)
    assert all(c % 8 == 0 for c in encoder.tap_channels)


def test_generator_output_in_unit_range_and_residual_bound(one_thread):
    net = _tiny_generator()
    nn.init.normal_(net.final.weight, std=5.0)  # large residuals, so the clamp and tanh bound matter
    gen = torch.Generator().manual_seed(0)
    inputs = [torch.rand(2, 1, 40, 36, generator=gen), torch.zeros(2, 1, 40, 36), torch.ones(2, 1, 40, 36)]
    for mode in (net.train, net.eval):
        mode()
        for blurred in inputs:
            [out] = net(blurred)
            assert out.shape == blurred.shape and out.min() >= 0 and out.max() <= 1
            assert (out - blurred).abs().max() <= 0.5  # |tanh| ≤ 1 in [−1, 1] units
        # Inputs outside [0, 1] (noise) still give an image in [0, 1].
        [out] = net(torch.rand(2, 1, 40, 36, generator=gen) * 4 - 1.5)
        assert out.min() >= 0 and out.max() <= 1


def test_generator_is_identity_plus_residual(one_thread):
    net = _tiny_generator()
    blurred = torch.rand(2, 1, 45, 71)
    with torch.no_grad():
        net.final.weight.zero_()
        net.final.bias.zero_()
    torch.testing.assert_close(net(blurred)[0], blurred, rtol=0, atol=1e-7)
    with torch.no_grad():
        net.final.bias.fill_(100.0)  # tanh saturates at +1 (0.5 in [0, 1] units)
    torch.testing.assert_close(net(blurred)[0], (blurred + 0.5).clamp(max=1), rtol=0, atol=1e-6)
    with torch.no_grad():
        net.final.bias.fill_(-100.0)
    torch.testing.assert_close(net(blurred)[0], (blurred - 0.5).clamp(min=0), rtol=0, atol=1e-6)


@pytest.mark.parametrize("size", [(45, 71), (64, 64), (33, 20), (7, 5), (1, 1)])
def test_generator_keeps_any_size(size, one_thread):
    net = _tiny_generator().eval()
    blurred = torch.rand(1, 1, *size)
    assert net(blurred)[0].shape == blurred.shape


def test_generator_pads_reflect_to_multiple_of_32_and_crops(one_thread):
    net = _tiny_generator().eval()
    blurred = torch.rand(2, 1, 45, 71)
    x = F.pad(2 * blurred - 1, (0, 96 - 71, 0, 64 - 45), mode="reflect")
    with torch.no_grad():
        by_hand = ((torch.tanh(net.residual_logits(x)) + x).clamp(-1, 1)[..., :45, :71] + 1) / 2
        torch.testing.assert_close(net(blurred)[0], by_hand, rtol=0, atol=1e-6)
    # Too small to reflect: replicate.
    tiny = torch.rand(1, 1, 10, 40)
    torch.testing.assert_close(dg._pad_to_multiple(tiny, 32), F.pad(tiny, (0, 24, 0, 22), mode="replicate"))
    assert dg._pad_to_multiple(x, 32) is x


def test_generator_pyramid_shapes(one_thread):
    net = DeblurGANv2Generator.from_preset("paper").eval()
    maps = net.pyramid(torch.rand(1, 1, 64, 64))
    assert [tuple(m.shape[1:]) for m in maps] == [(64, 32, 32), (128, 16, 16), (128, 8, 8), (128, 4, 4), (128, 2, 2)]
    assert net.final.in_channels == 32 and net.smooth[0].in_channels == 256


def test_generator_ignores_kernel_and_backpropagates(one_thread):
    net = _tiny_generator()
    blurred = torch.rand(2, 1, 32, 32, requires_grad=True)
    kernel = torch.full((2, 1, 33, 33), 1 / 33**2)
    first = net(blurred, kernel)[0]
    torch.testing.assert_close(first, net(blurred)[0])
    first.sum().backward()
    assert blurred.grad is not None and torch.isfinite(blurred.grad).all()


def test_generator_bad_inputs():
    net = _tiny_generator()
    with pytest.raises(TypeError, match="blurred must be a torch.Tensor"):
        net([[0.0]])
    with pytest.raises(TypeError, match="blurred must be a floating-point"):
        net(torch.zeros(1, 1, 8, 8, dtype=torch.uint8))
    with pytest.raises(ValueError, match=r"blurred must have shape \(B, C, H, W\)"):
        net(torch.rand(1, 8, 8))
    with pytest.raises(ValueError, match=r"blurred must have shape \(B, 1, H, W\)"):
        net(torch.rand(1, 3, 8, 8))
    with pytest.raises(ValueError, match="blurred must be finite"):
        net(torch.full((1, 1, 8, 8), float("nan")))
    with pytest.raises(ValueError, match="num_filters_fpn == 2"):
        DeblurGANv2Generator(num_filters=32, num_filters_fpn=128)
    with pytest.raises(ValueError, match="width_mult must be a finite number > 0"):
        DeblurGANv2Generator(width_mult=0.0)
    with pytest.raises(ValueError, match=r"preset must be one of \['small', 'paper'\]"):
        DeblurGANv2Generator.from_preset("huge")
    with pytest.raises(ValueError, match="preset must be one of"):
        DoubleScaleDiscriminator.from_preset("huge")
    with pytest.raises(TypeError, match="unexpected keyword"):
        DeblurGANv2Generator.from_preset("small", depth=3)


def _convs(module: nn.Module) -> list[nn.Conv2d]:
    return [m for m in module.modules() if isinstance(m, nn.Conv2d)]


@pytest.mark.parametrize(
    ("n_layers", "channels", "strides"),
    [(3, [64, 128, 256, 512, 1], [2, 2, 2, 1, 1]), (5, [64, 128, 256, 512, 512, 512, 1], [2, 2, 2, 2, 2, 1, 1])],
)
def test_nlayer_discriminator_layout(n_layers, channels, strides):
    net = NLayerDiscriminator(1, ndf=64, n_layers=n_layers)
    convs = _convs(net)
    assert [c.out_channels for c in convs] == channels and [c.stride[0] for c in convs] == strides
    assert all(c.kernel_size == (4, 4) and c.padding == (2, 2) and c.bias is not None for c in convs)
    norms = [m for m in net.modules() if isinstance(m, nn.InstanceNorm2d)]
    assert len(norms) == n_layers and not any(n.affine or n.track_running_stats for n in norms)
    slopes = {m.negative_slope for m in net.modules() if isinstance(m, nn.LeakyReLU)}
    assert slopes == {0.2}


def test_double_discriminator_scores_per_sample(one_thread):
    torch.manual_seed(0)
    net = DoubleScaleDiscriminator(ndf=4)
    images = torch.rand(3, 1, 48, 40)
    together = net(images)
    alone = net(images[1:2])
    assert [tuple(p.shape) for p in together] == [(3, 1, 9, 8), (3, 1, 5, 5)]
    for batch_scores, single in zip(together, alone, strict=True):
        torch.testing.assert_close(batch_scores[1:2], single, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match=r"images must have shape \(B, 1, H, W\)"):
        net(torch.rand(1, 2, 16, 16))


def test_relativistic_ls_hand_computed_with_pool():
    loss = RelativisticLSLoss(pool_size=3)
    # Two samples of 1 × 1 × 2 scores each.
    real1 = torch.tensor([[[[1.0, 2.0]]], [[[3.0, 4.0]]]])
    fake1 = torch.tensor([[[[0.0, 0.0]]], [[[1.0, 1.0]]]])
    # Pools {fake1}, {real1}: means 0.5, 2.5. ½[mean((r − 1.5)²) + mean((f − 1.5)²)] = ½[2.25 + 1.25].
    assert loss.discriminator_loss(real1, fake1).item() == pytest.approx(1.75, abs=1e-12)
    real2 = torch.tensor([[[[0.0, 0.0]]], [[[2.0, 2.0]]]])
    fake2 = torch.tensor([[[[-1.0, -1.0]]], [[[1.0, 3.0]]]])
    # FIFO of 3 samples: fake pool {fake1[1], fake2} mean 2/3, real pool {real1[1], real2} mean 11/6.
    assert loss.discriminator_loss(real2, fake2).item() == pytest.approx(155 / 72, abs=1e-6)
    assert len(loss.fake_pool) == len(loss.real_pool) == 3
    # Generator loss: same pools, not updated: ½[mean((r2 + 1/3)²) + mean((f2 − 17/6)²)] = ½[25/9 + 295/36].
    assert loss.generator_loss(real2, fake2).item() == pytest.approx(395 / 72, abs=1e-6)
    assert loss.generator_loss(real2, fake2).item() == pytest.approx(395 / 72, abs=1e-6)
    assert len(loss.fake_pool) == 3
    loss.reset()
    assert not loss.fake_pool and not loss.real_pool


def test_relativistic_ls_without_pool_uses_current_batch():
    real = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    fake = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    expected_d = 0.5 * ((real - 0.5 - 1).pow(2).mean() + (fake - 2.5 + 1).pow(2).mean())
    expected_g = 0.5 * ((real - 0.5 + 1).pow(2).mean() + (fake - 2.5 - 1).pow(2).mean())
    no_pool = RelativisticLSLoss(pool_size=0)
    assert no_pool.discriminator_loss(real, fake).item() == pytest.approx(expected_d.item())
    assert no_pool.generator_loss(real, fake).item() == pytest.approx(expected_g.item())
    assert not no_pool.fake_pool
    # A pooled loss before its first discriminator step reads the current batch too.
    assert RelativisticLSLoss(pool_size=5).generator_loss(real, fake).item() == pytest.approx(expected_g.item())


def test_relativistic_ls_pool_is_detached_and_gradcheck():
    loss = RelativisticLSLoss(pool_size=4)
    real = torch.randn(2, 1, 3, 3, dtype=torch.float64, requires_grad=True)
    fake = torch.randn(2, 1, 3, 3, dtype=torch.float64, requires_grad=True)
    loss.discriminator_loss(real, fake).backward()
    # Only the direct terms carry gradient: d/dr ½ mean((r − f̄ − 1)²) = (r − f̄ − 1) / numel.
    fake_mean, real_mean = fake.detach().mean(), real.detach().mean()
    torch.testing.assert_close(real.grad, (real.detach() - fake_mean - 1) / real.numel())
    torch.testing.assert_close(fake.grad, (fake.detach() - real_mean + 1) / fake.numel())
    assert torch.autograd.gradcheck(lambda r, f: loss.generator_loss(r, f), (real, fake))


def test_relativistic_ls_bad_inputs():
    with pytest.raises(ValueError, match="pool_size must be >= 0"):
        RelativisticLSLoss(pool_size=-1)
    with pytest.raises(TypeError, match="pred_fake must be a torch.Tensor"):
        RelativisticLSLoss().discriminator_loss(torch.zeros(2, 1), [0.0])
    with pytest.raises(ValueError, match="batch dimension"):
        RelativisticLSLoss().generator_loss(torch.tensor(1.0), torch.tensor(0.0))


def test_content_loss_pixel_and_gradient_terms(dtype):
    width = 16
    ramp = (0.01 * torch.arange(width, dtype=dtype)).expand(1, 1, 8, width)
    flat = torch.zeros_like(ramp)
    pixel = ContentLoss(pixel_weight=0.5, gradient_weight=0.0)(ramp, flat)
    torch.testing.assert_close(pixel, 0.5 * ramp.pow(2).mean())
    # Normalised Sobel of a slope-a ramp: a inside, a / 2 on the two replicated border columns, 0 across.
    gradient = ContentLoss(pixel_weight=0.0, gradient_weight=1.0)(ramp, flat)
    torch.testing.assert_close(gradient, torch.tensor(0.01 * (width - 1) / (2 * width), dtype=dtype))
    torch.testing.assert_close(ContentLoss()(ramp, flat), pixel + 0.25 * gradient)
    assert ContentLoss()(ramp, ramp).item() == 0.0


def test_content_loss_bad_inputs():
    with pytest.raises(ValueError, match="gradient_weight must be a finite number >= 0"):
        ContentLoss(gradient_weight=-1.0)
    with pytest.raises(ValueError, match="same shape"):
        ContentLoss()(torch.rand(1, 1, 8, 8), torch.rand(1, 1, 8, 9))
    with pytest.raises(ValueError, match=r"sharp must have shape \(B, C, H, W\)"):
        ContentLoss()(torch.rand(1, 1, 8, 8), torch.rand(8, 8))


def test_module_bad_arguments():
    with pytest.raises(ValueError, match="preset must be one of"):
        DeblurGANv2Module(preset="huge")
    with pytest.raises(ValueError, match="lr must be a finite number > 0"):
        DeblurGANv2Module(lr=0.0)
    with pytest.raises(ValueError, match="adv_lambda must be a finite number >= 0"):
        DeblurGANv2Module(adv_lambda=-0.1)


def test_module_steps_touch_only_their_network(tmp_path, one_thread):
    module = _tiny_module()
    d_params, g_params = list(module.discriminator.parameters()), list(module.generator.parameters())
    g_state = list(module.generator.state_dict().values())
    seen: dict[str, bool] = {}
    d_step, g_step = module.discriminator_step, module.generator_step

    def discriminator_step(fake, sharp, optimizer):
        before_g, before_state, before_d = _snapshot(g_params), _snapshot(g_state), _snapshot(d_params)
        loss = d_step(fake, sharp, optimizer)
        seen["d keeps G"] = _same(before_g, g_params) and _same(before_state, g_state)
        seen["d moves D"] = not _same(before_d, d_params)
        seen["no G grads"] = all(p.grad is None for p in g_params)
        return loss

    def generator_step(fake, sharp, optimizer):
        before_d, before_grads, before_g = _snapshot(d_params), _snapshot(p.grad for p in d_params), _snapshot(g_params)
        losses = g_step(fake, sharp, optimizer)
        seen["g keeps D"] = _same(before_d, d_params) and _same(before_grads, (p.grad for p in d_params))
        seen["g moves G"] = not _same(before_g, g_params)
        seen["requires_grad restored"] = all(p.requires_grad for p in module.parameters())
        return losses

    module.discriminator_step, module.generator_step = discriminator_step, generator_step
    quiet_trainer(tmp_path, fast_dev_run=True, limit_val_batches=0).fit(module, DataLoader(_batches(1), batch_size=2))
    assert seen == dict.fromkeys(seen, True) and len(seen) == 6, seen


@pytest.mark.filterwarnings("ignore:You're resuming from a checkpoint that ended before the epoch ended")
def test_module_trains_reloads_and_resumes(tmp_path, one_thread):
    module = _tiny_module()
    before_g, before_d = _snapshot(module.generator.parameters()), _snapshot(module.discriminator.parameters())
    loader = DataLoader(_batches(3), batch_size=2)
    trainer = quiet_trainer(tmp_path, fast_dev_run=True)
    trainer.fit(module, loader, DataLoader(_batches(1), batch_size=2))
    logged = {"train/loss", "train/d_loss", "train/adv", "train/content", "val/loss", "val/psnr"}
    assert logged <= set(trainer.callback_metrics)
    assert not _same(before_g, module.generator.parameters())
    assert not _same(before_d, module.discriminator.parameters())
    assert all(len(criterion.fake_pool) == 2 for criterion in module.adversarial)
    path = tmp_path / "m.ckpt"
    trainer.save_checkpoint(path)

    reloaded = load_module(path)
    assert type(reloaded) is DeblurGANv2Module and reloaded.hparams.overrides == TINY_G
    blurred, kernel = torch.rand(2, 1, 45, 71), torch.full((2, 1, 33, 33), 1 / 33**2)
    with torch.no_grad():
        torch.testing.assert_close(reloaded(blurred, kernel)[-1], module.eval()(blurred, kernel)[-1], rtol=0, atol=0)
    batch = {"blurred": blurred, "sharp": blurred.flip(-1)}
    torch.testing.assert_close(reloaded.evaluation_loss([blurred], batch), ContentLoss()(blurred, blurred.flip(-1)))

    # Resume: weights, both Adam states and the loop come back; two more batches (2 optimiser steps each).
    resumed = _tiny_module()
    middle_g, middle_d = _snapshot(module.generator.parameters()), _snapshot(module.discriminator.parameters())
    resume = quiet_trainer(tmp_path, max_steps=6, limit_val_batches=0)
    resume.fit(resumed, loader, ckpt_path=path)
    steps = [[float(state["step"]) for state in opt.state_dict()["state"].values()] for opt in resume.optimizers]
    assert all(set(s) == {3.0} for s in steps) and len(steps) == 2
    assert not _same(middle_g, resumed.generator.parameters())
    assert not _same(middle_d, resumed.discriminator.parameters())
