"""IRCNN: the denoiser's architecture and receptive field, the bank's bands, the HQS schedule and
x-step against closed forms, the HQS loop, the training step, and a Lightning fit + reload."""

from __future__ import annotations

import math

import pytest
import torch
from helpers import quiet_trainer
from torch import nn

from imuedge.competitors.ircnn import (
    DILATIONS,
    IRCNNDeblur,
    IRCNNDenoiser,
    IRCNNDenoiserBank,
    hqs_data_step,
    hqs_schedule,
)
from imuedge.competitors.training import IRCNNModule
from imuedge.deconv import kernel_to_otf
from imuedge.lit import MODULE_FAMILIES, load_module

pytestmark = pytest.mark.usefixtures("one_thread")


def _count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def _random_kernel(batch: int, size: int, seed: int = 0, dtype=torch.float32) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    kernel = torch.rand(batch, 1, size, size, generator=gen, dtype=dtype)
    return kernel / kernel.sum(dim=(-2, -1), keepdim=True)


def _tiny_batch(batch: int = 2, size: int = 48, kernel_size: int = 9, seed: int = 0) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    return {
        "blurred": torch.rand(batch, 1, size, size, generator=gen),
        "kernel": _random_kernel(batch, kernel_size, seed),
        "sharp": torch.rand(batch, 1, size, size, generator=gen),
        "edges": (torch.rand(batch, 1, size, size, generator=gen) > 0.9).float(),
    }


# --- the denoiser -------------------------------------------------------------------------------


def test_denoiser_has_seven_dilated_3x3_convolutions_and_six_relus():
    net = IRCNNDenoiser()
    convs = [m for m in net.modules() if isinstance(m, nn.Conv2d)]
    assert DILATIONS == (1, 2, 3, 4, 3, 2, 1)
    assert [c.dilation[0] for c in convs] == [c.dilation[1] for c in convs] == list(DILATIONS)
    assert [c.padding for c in convs] == [(d, d) for d in DILATIONS]  # keeps the size
    assert all(c.kernel_size == (3, 3) for c in convs)
    assert [(c.in_channels, c.out_channels) for c in convs] == [(1, 64)] + [(64, 64)] * 5 + [(64, 1)]
    assert all(c.bias is not None for c in convs)
    # ReLU after every convolution but the last; no batch norm by default.
    kinds = [type(m).__name__ for m in net.body]
    assert kinds == ["Conv2d", "ReLU"] * 6 + ["Conv2d"]
    assert not any(isinstance(m, nn.BatchNorm2d) for m in net.modules())
    assert _count(net) == (9 * 64 + 64) + 5 * (9 * 64 * 64 + 64) + (9 * 64 + 1) == 185_857


def test_batch_norm_option_goes_in_layers_two_to_six():
    net = IRCNNDenoiser(width=8, batch_norm=True)
    kinds = [type(m).__name__ for m in net.body]
    assert kinds == ["Conv2d", "ReLU"] + ["Conv2d", "BatchNorm2d", "ReLU"] * 5 + ["Conv2d"]
    convs = [m for m in net.modules() if isinstance(m, nn.Conv2d)]
    assert [c.bias is not None for c in convs] == [True] + [False] * 5 + [True]
    assert net(torch.rand(2, 1, 12, 12)).shape == (2, 1, 12, 12)


def test_denoiser_receptive_field_is_exactly_33_by_33():
    torch.manual_seed(0)
    net = IRCNNDenoiser(width=32).double()
    assert net.receptive_field == 33 == 1 + 2 * sum(DILATIONS)
    x = torch.rand(1, 1, 65, 65, dtype=torch.float64, requires_grad=True)
    net(x)[0, 0, 32, 32].backward()
    support = x.grad[0, 0] != 0
    expected = torch.zeros(65, 65, dtype=torch.bool)
    expected[16:49, 16:49] = True
    assert torch.equal(support, expected)


def test_denoiser_is_identity_minus_the_predicted_residual():
    torch.manual_seed(0)
    net = IRCNNDenoiser(width=8).eval()
    x = torch.rand(2, 1, 20, 20)
    with torch.no_grad():
        torch.testing.assert_close(net(x), x - net.body(x))
        last = net.body[-1]
        last.weight.zero_()
        last.bias.fill_(0.25)  # the network now predicts a constant noise of 0.25
        torch.testing.assert_close(net(x), x - 0.25)


# --- the bank ---------------------------------------------------------------------------------


def test_bank_picks_ceil_sigma_over_two_like_the_original():
    with torch.device("meta"):  # indices only: skips the initialisation
        bank = IRCNNDenoiserBank(25, width=4)
    assert len(bank) == 25 and bank.band_width == 2.0
    cases = {0.01: 0, 1.0: 0, 2.0: 0, 2.01: 1, 4.0: 1, 4.5: 2, 13.0: 6, 49.0: 24, 50.0: 24, 80.0: 24}
    for sigma, index in cases.items():
        # The original's 1-based min(25, max(ceil(σ / 2), 1)), minus one.
        assert bank.index(sigma) == index == min(25, max(math.ceil(sigma / 2), 1)) - 1
    assert bank.band(0) == (0.0, 2.0) and bank.band(24) == (48.0, 50.0)


def test_bank_with_coarse_bands_and_band_edges():
    with torch.device("meta"):
        bank = IRCNNDenoiserBank(5, max_sigma=50, width=4)
    assert bank.band_width == 10.0
    assert [bank.index(s) for s in (1, 10, 10.5, 20, 30, 40, 49, 60)] == [0, 0, 1, 1, 2, 3, 4, 4]
    with torch.device("meta"):
        thirds = IRCNNDenoiserBank(3, max_sigma=50, width=4)
    # 50 / 3 does not round-trip exactly: a band edge must still stay in the lower band.
    assert [thirds.index(k * 50 / 3) for k in (1, 2, 3)] == [0, 1, 2]
    x = torch.rand(1, 1, 8, 8)
    small = IRCNNDenoiserBank(2, width=4)
    torch.testing.assert_close(small(x, 30.0), small[1](x))
    torch.testing.assert_close(small(x, 3.0), small[0](x))


# --- the HQS schedule ------------------------------------------------------------------------


@pytest.mark.parametrize(("noise_std", "final_sigma", "num_iters"), [(0.01, None, 30), (0.02, 13.0, 30), (0.05, 3, 7)])
def test_schedule_matches_the_original_formula(noise_std, final_sigma, num_iters):
    sigmas, rhos = hqs_schedule(noise_std, final_sigma, num_iters)
    final = min(max(noise_std * 255, 1), 15) if final_sigma is None else final_sigma
    assert sigmas.dtype == rhos.dtype == torch.float64 and sigmas.shape == rhos.shape == (num_iters,)
    assert sigmas[0].item() == 49.0 and sigmas[-1].item() == pytest.approx(final, rel=1e-12)
    # logspace(log10(49), log10(final), n): a geometric sequence.
    expected = torch.tensor([49 * (final / 49) ** (i / (num_iters - 1)) for i in range(num_iters)], dtype=torch.float64)
    torch.testing.assert_close(sigmas, expected, rtol=1e-12, atol=0)
    ratios = sigmas[1:] / sigmas[:-1]
    torch.testing.assert_close(ratios, torch.full_like(ratios, (final / 49) ** (1 / (num_iters - 1))))
    # ρ_i = λ · 255² / σ_i², λ = σ_n² / 3.
    lamda = noise_std**2 / 3
    torch.testing.assert_close(rhos, lamda * 255**2 / expected**2, rtol=1e-12, atol=0)


def test_schedule_defaults_and_single_iteration():
    assert hqs_schedule(0.01)[0].shape == (30,)
    assert hqs_schedule(0.01)[0][-1].item() == pytest.approx(2.55)  # 255 σ_n
    assert hqs_schedule(0.2)[0][-1].item() == 15.0  # clamped to the original's largest final level
    assert hqs_schedule(0.001)[0][-1].item() == 1.0  # and to its smallest
    sigmas, rhos = hqs_schedule(0.01, 5.0, 1)  # MATLAB's logspace(a, b, 1) is 10^b
    assert sigmas.tolist() == [5.0] and rhos.item() == pytest.approx(0.01**2 / 3 * 255**2 / 25)
    # The first ρ of the original demo (σ_n = 0.01): tiny, so the first x-step is nearly a plain inverse filter.
    assert hqs_schedule(0.01)[1][0].item() == pytest.approx(2.55**2 / 3 / 49**2)


# --- the x-step ------------------------------------------------------------------------------


def _psf2otf_full(kernel: torch.Tensor, height: int, width: int) -> torch.Tensor:
    # MATLAB's psf2otf built by hand: the kernel centre goes to (0, 0), the rest wraps around.
    k = kernel.shape[-1]
    padded = torch.zeros(*kernel.shape[:-2], height, width, dtype=kernel.dtype)
    for i in range(k):
        for j in range(k):
            padded[..., (i - k // 2) % height, (j - k // 2) % width] = kernel[..., i, j]
    return torch.fft.fft2(padded)


def test_data_step_equals_the_closed_form_with_circular_boundaries():
    gen = torch.Generator().manual_seed(1)
    y = torch.rand(2, 1, 20, 24, generator=gen, dtype=torch.float64)
    z = torch.rand(2, 1, 20, 24, generator=gen, dtype=torch.float64)
    kernel = _random_kernel(2, 5, seed=2, dtype=torch.float64)
    rho = torch.tensor([0.03, 2.0], dtype=torch.float64)
    result = hqs_data_step(y, kernel, z, rho, boundary="circular")
    rho_b = rho.reshape(-1, 1, 1, 1)
    # Route 1: full spectrum with a hand-made OTF, real(ifft2(...)) as in Demo_deblur.m.
    otf = _psf2otf_full(kernel, 20, 24)
    full = (otf.conj() * torch.fft.fft2(y) + rho_b * torch.fft.fft2(z)) / (otf.abs().square() + rho_b)
    torch.testing.assert_close(result, torch.fft.ifft2(full).real, rtol=0, atol=1e-12)
    # Route 2: half spectrum with the project's kernel_to_otf.
    half_otf = kernel_to_otf(kernel, (20, 24))
    torch.testing.assert_close(half_otf, otf[..., : 24 // 2 + 1])
    half = (half_otf.conj() * torch.fft.rfft2(y) + rho_b * torch.fft.rfft2(z)) / (half_otf.abs().square() + rho_b)
    torch.testing.assert_close(result, torch.fft.irfft2(half, s=(20, 24)), rtol=0, atol=1e-12)


def test_data_step_minimises_the_hqs_objective():
    gen = torch.Generator().manual_seed(3)
    y = torch.rand(1, 1, 16, 16, generator=gen, dtype=torch.float64)
    z = torch.rand(1, 1, 16, 16, generator=gen, dtype=torch.float64)
    kernel = _random_kernel(1, 3, seed=4, dtype=torch.float64)
    x = hqs_data_step(y, kernel, z, 0.1, boundary="circular").requires_grad_(True)
    otf = kernel_to_otf(kernel, (16, 16))
    blurred_x = torch.fft.irfft2(torch.fft.rfft2(x) * otf, s=(16, 16))
    objective = (blurred_x - y).square().sum() + 0.1 * (x - z).square().sum()
    (gradient,) = torch.autograd.grad(objective, x)
    assert gradient.abs().max().item() < 1e-12


def test_data_step_with_delta_kernel_and_taper_on_flat_images():
    gen = torch.Generator().manual_seed(5)
    y, z = torch.rand(1, 1, 10, 10, generator=gen), torch.rand(1, 1, 10, 10, generator=gen)
    delta = torch.ones(1, 1, 1, 1)
    # No blur: (y + ρ z) / (1 + ρ), whatever the boundary.
    for boundary in ("circular", "taper"):
        torch.testing.assert_close(hqs_data_step(y, delta, z, 0.5, boundary=boundary), (y + 0.5 * z) / 1.5)
    # A flat image and prior stay flat through replicate padding + edgetaper.
    flat = torch.full((1, 1, 16, 16), 0.3)
    out = hqs_data_step(flat, _random_kernel(1, 7), flat.clone(), 1e-3, boundary="taper")
    torch.testing.assert_close(out, flat, rtol=0, atol=1e-5)


def test_data_step_gradcheck_float64():
    gen = torch.Generator().manual_seed(6)
    y = torch.rand(2, 1, 8, 9, generator=gen, dtype=torch.float64, requires_grad=True)
    z = torch.rand(2, 1, 8, 9, generator=gen, dtype=torch.float64, requires_grad=True)
    kernel = _random_kernel(2, 3, seed=7, dtype=torch.float64).requires_grad_(True)
    rho = torch.tensor([0.05, 0.7], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda *a: hqs_data_step(*a, boundary="taper"), (y, kernel, z, rho))


# --- the HQS loop ----------------------------------------------------------------------------


def test_hqs_loop_alternates_data_step_and_the_denoiser_of_each_level():
    torch.manual_seed(0)
    net = IRCNNDeblur(num_denoisers=5, width=4, num_iters=8, noise_std=0.02, final_sigma=4.0).double()
    offsets = [0.01 * (i + 1) for i in range(5)]
    with torch.no_grad():
        for denoiser, offset in zip(net.denoisers, offsets, strict=True):
            denoiser.body[-1].weight.zero_()
            denoiser.body[-1].bias.fill_(offset)  # denoiser i subtracts offsets[i]: shows which one ran
    gen = torch.Generator().manual_seed(8)
    blurred = torch.rand(2, 1, 20, 20, generator=gen, dtype=torch.float64)
    kernel = _random_kernel(2, 5, seed=9, dtype=torch.float64)
    with torch.no_grad():
        first, final = net(blurred, kernel)
    sigmas, rhos = hqs_schedule(0.02, 4.0, 8)
    z, xs, used = blurred, [], []
    for sigma, rho in zip(sigmas.tolist(), rhos.tolist(), strict=True):
        x = hqs_data_step(blurred, kernel, z, rho, boundary="taper")
        used.append(min(5, max(math.ceil(sigma / 10), 1)) - 1)
        z = x - offsets[used[-1]]
        xs.append(x)
    assert used == [4, 3, 2, 1, 1, 0, 0, 0]  # 49 → 4 visits every band of width 10
    torch.testing.assert_close(first, xs[0], rtol=0, atol=1e-12)
    torch.testing.assert_close(final, z, rtol=0, atol=1e-12)  # the output is the last z, not the last x


def test_hqs_forward_noise_std_argument_changes_the_schedule():
    torch.manual_seed(0)
    net = IRCNNDeblur(num_denoisers=2, width=4, num_iters=3).eval()
    batch = _tiny_batch(1, 24, 5)
    with torch.no_grad():
        default = net(batch["blurred"], batch["kernel"])[0]
        same = net(batch["blurred"], batch["kernel"], noise_std=0.01)[0]
        other = net(batch["blurred"], batch["kernel"], noise_std=0.05)[0]
    torch.testing.assert_close(default, same)
    assert (default - other).abs().max().item() > 1e-4


def test_presets_and_parameter_counts():
    with torch.device("meta"):
        paper, small = IRCNNDeblur.from_preset("paper"), IRCNNDeblur.from_preset("small")
    assert len(paper.denoisers) == 25 and paper.denoisers.band_width == 2.0 and paper.num_iters == 30
    assert _count(paper) == 25 * 185_857 == 4_646_425
    assert len(small.denoisers) == 5 and small.denoisers.band_width == 10.0 and small.num_iters == 30
    assert _count(small) == 5 * ((9 * 24 + 24) + 5 * (9 * 24 * 24 + 24) + (9 * 24 + 1)) == 132_485
    assert paper.boundary == small.boundary == "taper" and paper.noise_std == 0.01 and paper.final_sigma is None


def test_device_and_dtype(device, dtype):
    torch.manual_seed(0)
    net = IRCNNDeblur(num_denoisers=2, width=4, num_iters=2).to(device=device, dtype=dtype)
    blurred = torch.rand(1, 1, 16, 20, device=device, dtype=dtype)
    kernel = torch.full((1, 1, 5, 5), 1 / 25, device=device, dtype=dtype)
    estimates = net(blurred, kernel)
    assert len(estimates) == 2 and all(e.shape == blurred.shape and e.dtype == dtype for e in estimates)


# --- bad input -------------------------------------------------------------------------------


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="^noise_std must be a finite number > 0"):
        hqs_schedule(0.0)
    with pytest.raises(ValueError, match="^noise_std must be a finite number > 0"):
        IRCNNDeblur(noise_std=-0.01, width=2)
    with pytest.raises(ValueError, match="^final_sigma must be a finite number > 0"):
        hqs_schedule(0.01, final_sigma=0.0)
    with pytest.raises(ValueError, match="^num_iters must be >= 1"):
        hqs_schedule(0.01, num_iters=0)
    with pytest.raises(ValueError, match=r"^preset must be one of \['paper', 'small'\], got 'huge'"):
        IRCNNDeblur.from_preset("huge")
    with pytest.raises(ValueError, match=r"^preset must be one of \['paper', 'small'\]"):
        IRCNNModule(preset="huge")
    with pytest.raises(ValueError, match="^boundary must be one of"):
        IRCNNDeblur(width=2, boundary="mirror")
    with pytest.raises(ValueError, match="^dilations must hold at least 2"):
        IRCNNDenoiser(dilations=(1,))
    with pytest.raises(ValueError, match="^dilations must be >= 1"):
        IRCNNDenoiser(dilations=(1, 0, 1))
    with pytest.raises(ValueError, match="^sigma_255 must be a finite number > 0"):
        IRCNNDenoiserBank(2, width=2).index(0.0)
    with pytest.raises(ValueError, match="^index must be < 2"):
        IRCNNDenoiserBank(2, width=2).band(2)
    with pytest.raises(ValueError, match="^overrides must not set 'noise_std'"):
        IRCNNModule(overrides={"noise_std": 0.02})
    net = IRCNNDeblur(num_denoisers=2, width=2, num_iters=1)
    blurred = torch.rand(2, 1, 16, 16)
    with pytest.raises(ValueError, match="^noise_std must be a finite number > 0"):
        net(blurred, _random_kernel(2, 5), noise_std=0.0)
    with pytest.raises(ValueError, match="^kernel must have odd sizes"):
        net(blurred, _random_kernel(2, 4))
    with pytest.raises(ValueError, match=r"^kernel must have shape \(B, 1, k, k\)"):
        net(blurred, torch.rand(2, 1, 5, 3))
    with pytest.raises(ValueError, match="^kernel must have batch size 1 or 2"):
        net(blurred, _random_kernel(3, 5))
    with pytest.raises(ValueError, match=r"^blurred must have shape \(B, 1, H, W\)"):
        net(torch.rand(2, 3, 16, 16), _random_kernel(2, 5))
    with pytest.raises(TypeError, match="^kernel has dtype"):
        net(blurred, _random_kernel(2, 5, dtype=torch.float64))


# --- training --------------------------------------------------------------------------------


def test_noisy_training_pair_draws_a_band_and_levels_inside_it():
    module = IRCNNModule(overrides={"width": 2})
    bank = module.net.denoisers
    sharp = torch.rand(3, 1, 64, 64)
    torch.manual_seed(11)
    seen = set()
    for _ in range(40):
        index, sigmas, noisy = module.noisy_training_pair(sharp)
        low, high = bank.band(index)
        assert sigmas.shape == (3,) and bool(((sigmas > low) & (sigmas <= high)).all())
        assert all(bank.index(s) == index for s in sigmas.tolist())  # each level is served by the drawn denoiser
        measured = (noisy - sharp).flatten(1).std(dim=1) * 255
        torch.testing.assert_close(measured, sigmas, rtol=0.05, atol=0.0)
        seen.add(index)
    assert seen == set(range(5))
    torch.manual_seed(11)
    first = module.noisy_training_pair(sharp)
    torch.manual_seed(11)
    again = module.noisy_training_pair(sharp)
    assert first[0] == again[0] and torch.equal(first[2], again[2])  # reproducible under torch seeding


@pytest.mark.filterwarnings("ignore:You are trying to `self.log\\(\\)`")
def test_training_step_is_the_denoising_mse_of_one_denoiser_only():
    torch.manual_seed(0)
    module = IRCNNModule(overrides={"width": 4})
    batch = _tiny_batch(2, 32, 9)
    torch.manual_seed(5)
    loss = module.training_step(batch, 0)
    loss.backward()
    torch.manual_seed(5)
    index, _, noisy = module.noisy_training_pair(batch["sharp"])
    with torch.no_grad():
        expected = (module.net.denoisers[index](noisy) - batch["sharp"]).square().mean()
    torch.testing.assert_close(loss.detach(), expected)
    for i, denoiser in enumerate(module.net.denoisers):
        grads = [p.grad for p in denoiser.parameters()]
        if i == index:
            assert all(g is not None and bool((g != 0).any()) for g in grads)
        else:
            assert all(g is None for g in grads)
    optimizer = module.configure_optimizers()
    before = {n: p.detach().clone() for n, p in module.named_parameters()}
    optimizer.step()
    changed = {n.split(".")[3] for n, p in module.named_parameters() if not torch.equal(p, before[n])}
    assert changed == {str(index)}  # net.denoisers.denoisers.<index>.…: Adam moves only that denoiser


def test_evaluation_loss_is_the_mse_of_the_final_deblurred_image():
    module = IRCNNModule(overrides={"width": 2, "num_iters": 2})
    batch = _tiny_batch(2, 24, 5)
    estimates = [torch.zeros_like(batch["sharp"]), batch["sharp"] + 0.1]
    torch.testing.assert_close(module.evaluation_loss(estimates, batch), torch.tensor(0.01))


def test_lightning_fit_checkpoint_and_reload(tmp_path):
    assert MODULE_FAMILIES["ircnn"] == "imuedge.competitors.training:IRCNNModule"
    torch.manual_seed(0)
    module = IRCNNModule(overrides={"num_denoisers": 2, "width": 4, "num_iters": 3}, noise_std=0.02, final_sigma=5.0)
    data = [{k: v[0] for k, v in _tiny_batch(1, 48, 33, seed=s).items()} for s in range(4)]
    loader = torch.utils.data.DataLoader(data, batch_size=2)
    trainer = quiet_trainer(tmp_path, fast_dev_run=True)
    trainer.fit(module, train_dataloaders=loader, val_dataloaders=loader)
    assert torch.isfinite(trainer.callback_metrics["train/loss"])
    assert torch.isfinite(trainer.callback_metrics["val/loss"])
    assert (tmp_path / "panels" / "val_epoch000.png").is_file()
    trainer.save_checkpoint(tmp_path / "m.ckpt")
    reloaded = load_module(tmp_path / "m.ckpt")
    assert type(reloaded) is IRCNNModule and not reloaded.training
    assert reloaded.hparams.noise_std == 0.02 and reloaded.net.final_sigma == 5.0
    batch = _tiny_batch(2, 40, 9, seed=9)
    with torch.no_grad():
        expected = module.eval()(batch["blurred"], batch["kernel"])
        got = reloaded(batch["blurred"], batch["kernel"])
    assert len(got) == 2
    for a, b in zip(expected, got, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
