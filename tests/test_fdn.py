"""FDN (Kruse et al. 2017): the Fourier update against two independent solvers, its parts, training."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.fft
import torch
import torch.nn.functional as F
from helpers import quiet_trainer
from torch.utils.data import DataLoader

import imuedge.competitors.fdn as fdn_module
from imuedge.competitors.fdn import (
    FDN,
    FDNStage,
    adjusted_observation,
    dct_filter_basis,
    fdn_update,
    negative_psnr,
)
from imuedge.competitors.training import FDNModule
from imuedge.deconv import edgetaper, fft_deconv
from imuedge.lit import load_module

TINY = {"num_stages": 3, "cnn_width": 4, "cnn_depth": 1, "cnn_padding": 2, "mlp_width": 4, "mlp_depth": 1}


def _kernel(size: int, batch: int = 1, seed: int = 0, dtype=torch.float64) -> torch.Tensor:
    kernel = torch.rand(batch, 1, size, size, generator=torch.Generator().manual_seed(seed), dtype=dtype)
    return kernel / kernel.sum(dim=(-2, -1), keepdim=True)


def _random_filters(seed: int = 1, dtype=torch.float64) -> torch.Tensor:
    # DCT filters mixed by a random matrix, as a trained stage would have them.
    mixing = torch.eye(24, dtype=dtype) + 0.3 * torch.randn(24, 24, generator=torch.Generator().manual_seed(seed))
    return (dct_filter_basis(5, dtype=dtype).flatten(1).T @ mixing.to(dtype)).T.reshape(24, 5, 5)


def _circulant(kernel: np.ndarray, height: int, width: int) -> np.ndarray:
    """Matrix of the circular convolution ``(k ⊛ x)(p) = Σ_q k(q) x(p − q)``, q offsets from the centre."""
    matrix = np.zeros((height * width, height * width))
    ch, cw = kernel.shape[0] // 2, kernel.shape[1] // 2
    for row in range(height):
        for col in range(width):
            for a in range(kernel.shape[0]):
                for b in range(kernel.shape[1]):
                    source = ((row - (a - ch)) % height) * width + (col - (b - cw)) % width
                    matrix[row * width + col, source] += kernel[a, b]
    return matrix


def _batch(batch: int = 2, size: int = 24, kernel_size: int = 5, seed: int = 0) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    sharp = torch.rand(batch, 1, size, size, generator=gen)
    kernel = _kernel(kernel_size, batch, seed, dtype=torch.float32)
    blurred = (sharp + 0.01 * torch.randn(sharp.shape, generator=gen)).clamp(0, 1)
    return {"blurred": blurred, "kernel": kernel, "sharp": sharp, "edges": (sharp > 0.5).float()}


# --- the closed-form update ---------------------------------------------------------------------


def test_fdn_update_matches_the_normal_equations(one_thread):
    """A direct solve of (λ KᵀK + Σ FᵢᵀFᵢ) x = λ Kᵀ ỹ + c with dense circulant matrices, 12 × 12."""
    size, lam = 12, 3.7
    gen = torch.Generator().manual_seed(3)
    y = torch.rand(1, 1, size, size, generator=gen, dtype=torch.float64)
    cnn = torch.randn(1, 1, size, size, generator=gen, dtype=torch.float64)
    kernel, filters = _kernel(5, seed=4), _random_filters()
    blur = _circulant(kernel[0, 0].numpy(), size, size)
    system = lam * blur.T @ blur
    for f in filters.numpy():
        matrix = _circulant(f, size, size)
        system += matrix.T @ matrix
    rhs = lam * blur.T @ y.flatten().numpy() + cnn.flatten().numpy()
    expected = np.linalg.solve(system, rhs).reshape(size, size)
    got = fdn_update(y, kernel, cnn, lam, filters)[0, 0].numpy()
    np.testing.assert_allclose(got, expected, atol=1e-10)


def test_fdn_update_without_cnn_term_is_fft_deconv_with_scaled_filters(one_thread):
    """fft_deconv's regulariser λ Σ_j |Γ_j|² / Σ|γ_j| equals Σ_i |F f_i|² / λ_t for γ_j = (Σ|f_j| / λ_t) f_j."""
    gen = torch.Generator().manual_seed(5)
    y = torch.rand(2, 1, 20, 18, generator=gen, dtype=torch.float64)
    kernel, filters, lam = _kernel(7, batch=2, seed=6), _random_filters(seed=7), 0.45
    scaled = filters * (filters.abs().sum(dim=(-2, -1), keepdim=True) / lam)
    expected = fft_deconv(y, kernel, z=None, lam=1.0, filters=scaled, boundary="circular")
    got = fdn_update(y, kernel, torch.zeros_like(y), lam, filters)
    torch.testing.assert_close(got, expected, atol=1e-12, rtol=0)


def test_fdn_update_per_image_lambda_equals_separate_calls(one_thread):
    gen = torch.Generator().manual_seed(8)
    y, cnn = torch.rand(2, 1, 16, 16, generator=gen), torch.randn(2, 1, 16, 16, generator=gen)
    kernel, filters = _kernel(5, dtype=torch.float32), dct_filter_basis(5)
    lam = torch.tensor([0.5, 20.0])
    both = fdn_update(y, kernel, cnn, lam, filters)
    for i in range(2):
        alone = fdn_update(y[i : i + 1], kernel, cnn[i : i + 1], float(lam[i]), filters)
        torch.testing.assert_close(both[i : i + 1], alone, atol=1e-5, rtol=0)


def test_fdn_update_recovers_an_image_from_its_circular_blur_at_large_lambda(one_thread):
    gen = torch.Generator().manual_seed(9)
    sharp = torch.rand(1, 1, 16, 16, generator=gen, dtype=torch.float64)
    kernel = torch.zeros(1, 1, 3, 3, dtype=torch.float64)
    kernel[..., 1, :] = torch.tensor([0.2, 0.6, 0.2], dtype=torch.float64)  # |K| ≥ 0.2: invertible
    blurred = torch.fft.irfft2(
        torch.fft.rfft2(sharp) * fdn_module.kernel_to_otf(kernel, (16, 16)), s=(16, 16)
    )  # circular blur
    got = fdn_update(blurred, kernel, torch.zeros_like(sharp), 1e9, dct_filter_basis(5, dtype=torch.float64))
    torch.testing.assert_close(got, sharp, atol=1e-6, rtol=0)


def test_fdn_update_gradcheck(one_thread):
    gen = torch.Generator().manual_seed(10)
    y = torch.rand(1, 1, 7, 8, generator=gen, dtype=torch.float64, requires_grad=True)
    cnn = torch.randn(1, 1, 7, 8, generator=gen, dtype=torch.float64, requires_grad=True)
    kernel = _kernel(3, seed=11).requires_grad_()
    lam = torch.tensor([2.0], dtype=torch.float64, requires_grad=True)
    filters = _random_filters(seed=12)[:5, 1:4, 1:4].contiguous().requires_grad_()
    assert torch.autograd.gradcheck(fdn_update, (y, kernel, cnn, lam, filters))


# --- the parts of a stage ---------------------------------------------------------------------


def test_dct_basis_matches_scipy_and_is_orthonormal_and_zero_mean():
    basis = dct_filter_basis(5, dtype=torch.float64)
    assert basis.shape == (24, 5, 5)
    for index in range(24):
        coefficients = np.zeros(25)
        coefficients[index + 1] = 1.0
        expected = scipy.fft.idctn(coefficients.reshape(5, 5), type=2, norm="ortho")
        np.testing.assert_allclose(basis[index].numpy(), expected, atol=1e-12)
    flat = basis.flatten(1)
    torch.testing.assert_close(flat @ flat.T, torch.eye(24, dtype=torch.float64), atol=1e-12, rtol=0)
    assert flat.sum(1).abs().max() < 1e-12
    # With the constant 1/5 (the dropped DC element) it is a complete basis: Σ|F_i|² = 25 − |F_DC|².
    otf = fdn_module.kernel_to_otf(basis, (9, 9))
    power = (otf.abs() ** 2).sum(0)
    dc = fdn_module.kernel_to_otf(torch.full((5, 5), 0.2, dtype=torch.float64), (9, 9)).abs() ** 2
    torch.testing.assert_close(power + dc, torch.full_like(power, 25.0), atol=1e-10, rtol=0)


def test_stage_filters_start_as_the_dct_basis_and_follow_the_matrix():
    stage = FDNStage(cnn_width=4, cnn_depth=1, filter_size=5)
    torch.testing.assert_close(stage.filters(), dct_filter_basis(5), atol=1e-7, rtol=0)
    assert stage.filter_weights.shape == (24, 24) and stage.filter_weights.requires_grad
    with torch.no_grad():
        stage.filter_weights.zero_()
        stage.filter_weights[3, 0] = 2.0  # f_0 = 2 · basis_3 − basis_5
        stage.filter_weights[5, 0] = -1.0
    expected = 2 * dct_filter_basis(5)[3] - dct_filter_basis(5)[5]
    torch.testing.assert_close(stage.filters()[0], expected, atol=1e-7, rtol=0)
    assert not any(name == "basis" for name in stage.state_dict())  # rebuilt, not stored


def test_omega_is_positive_and_reads_one_over_sigma_squared():
    torch.manual_seed(0)
    stage = FDNStage(cnn_width=4, cnn_depth=1)
    # From σ = 0.5 to 255 in 8-bit units: the inputs 1/σ² span the trained range [1/9, 1] and beyond.
    noise = torch.tensor([[0.5 / 255], [1 / 255], [0.01], [0.05], [1.0]])
    lam = stage.regularisation_weight(noise)
    assert lam.shape == (5, 1) and bool((lam > 0).all())
    sigma = 255 * noise
    torch.testing.assert_close(lam, stage.omega(1 / sigma**2))
    with torch.no_grad():  # a very negative pre-activation still gives λ > 0 (softplus)
        stage.omega[-2].bias.fill_(-30.0)
    assert bool((stage.regularisation_weight(noise) > 0).all())


def test_cnn_term_pads_by_replication_and_keeps_the_size():
    stage = FDNStage(cnn_width=4, cnn_depth=2, cnn_padding=5)
    x = torch.rand(2, 1, 13, 11)
    term = stage.regularisation_term(x)
    assert term.shape == x.shape
    manual = stage.cnn(F.pad(x, (5,) * 4, mode="replicate"))[..., 5:-5, 5:-5]
    torch.testing.assert_close(term, manual)


# --- the network ------------------------------------------------------------------------------


def test_stage_with_zero_cnn_term_is_the_regularised_deconvolution_of_the_tapered_input(one_thread):
    """Stage 1 with φ = 0 = fft_deconv on edgetaper(pad(y)), with the stage's λ and filters, cropped."""
    torch.manual_seed(1)
    net = FDN(**TINY).double()
    with torch.no_grad():
        net.stages[0].cnn[-1].weight.zero_()
        net.stages[0].cnn[-1].bias.zero_()
        net.stages[0].filter_weights.add_(0.2 * torch.randn(24, 24, dtype=torch.float64))
    blurred = torch.rand(2, 1, 14, 17, dtype=torch.float64)
    kernel, noise = _kernel(5, batch=2, seed=2), torch.tensor([0.01, 0.03], dtype=torch.float64)
    out = net(blurred, kernel, noise_std=noise, num_stages=1)
    assert len(out) == 1 and out[0].shape == blurred.shape
    stage = net.stages[0]
    lam = stage.regularisation_weight(noise[:, None])
    filters = stage.filters().detach()
    tapered = edgetaper(F.pad(blurred, (2,) * 4, mode="replicate"), kernel, num_tapers=3)
    for i in range(2):
        scaled = filters * (filters.abs().sum(dim=(-2, -1), keepdim=True) / lam[i].item())
        expected = fft_deconv(tapered[i : i + 1], kernel[i : i + 1], lam=1.0, filters=scaled, boundary="circular")[
            ..., 2:-2, 2:-2
        ]
        torch.testing.assert_close(out[0][i : i + 1], expected, atol=1e-10, rtol=0)


def test_adjusted_observation_keeps_y_inside_and_takes_the_blurred_estimate_outside():
    gen = torch.Generator().manual_seed(4)
    blurred = torch.rand(2, 1, 9, 11, generator=gen, dtype=torch.float64)
    estimate = torch.rand(2, 1, 13, 15, generator=gen, dtype=torch.float64)
    kernel = _kernel(5, batch=2, seed=5)
    y = adjusted_observation(blurred, estimate, kernel)
    assert torch.equal(y[..., 2:-2, 2:-2], blurred)
    # k ⊛ x by a direct, circularly padded sum (conv2d correlates, so flip the kernel).
    wrapped = F.pad(estimate, (2,) * 4, mode="circular")
    blurred_estimate = torch.cat(
        [F.conv2d(wrapped[i : i + 1], kernel[i : i + 1].flip(-2, -1)) for i in range(2)], dim=0
    )
    outside = torch.ones_like(y, dtype=torch.bool)
    outside[..., 2:-2, 2:-2] = False
    torch.testing.assert_close(y[outside], blurred_estimate[outside], atol=1e-12, rtol=0)


def test_network_composes_stages_with_the_boundary_rule(one_thread):
    """Stage 1 on the tapered padded y; stage 2 on adjusted_observation(y, x_1); outputs cropped."""
    torch.manual_seed(2)
    net = FDN(**{**TINY, "num_stages": 2}).double()
    blurred, kernel = torch.rand(1, 1, 12, 12, dtype=torch.float64), _kernel(5, seed=3)
    noise = torch.full((1, 1), 0.02, dtype=torch.float64)
    out = net(blurred, kernel, noise_std=0.02)
    tapered = edgetaper(F.pad(blurred, (2,) * 4, mode="replicate"), kernel, num_tapers=3)
    x1 = net.stages[0](tapered, tapered, kernel, noise)
    y2 = adjusted_observation(blurred, x1, kernel)
    assert not torch.allclose(y2[..., 2:-2, 2:-2], tapered[..., 2:-2, 2:-2])  # the taper reaches inside
    x2 = net.stages[1](x1, y2, kernel, noise)
    torch.testing.assert_close(out[0], x1[..., 2:-2, 2:-2], atol=1e-12, rtol=0)
    torch.testing.assert_close(out[1], x2[..., 2:-2, 2:-2], atol=1e-12, rtol=0)


def test_network_shapes_odd_sizes_and_noise_forms(one_thread):
    torch.manual_seed(0)
    net = FDN(**TINY)
    blurred, kernel = torch.rand(2, 1, 21, 30), _kernel(9, dtype=torch.float32)
    out = net(blurred, kernel)
    assert len(out) == 3 and all(o.shape == blurred.shape for o in out)
    torch.testing.assert_close(net(blurred, kernel, noise_std=0.01)[-1], out[-1])  # the default
    torch.testing.assert_close(net(blurred, kernel, noise_std=torch.tensor([0.01, 0.01]))[-1], out[-1])
    assert len(net(blurred, kernel, num_stages=2)) == 2


def test_presets_and_their_sizes():
    paper, small = FDN.from_preset("paper"), FDN.from_preset("small")
    assert paper.num_stages == 10 and len(paper.stages[0].filters()) == 24
    per_stage = (9 * 32 + 32) + 4 * (9 * 32 * 32 + 32) + (9 * 32 + 1) + (16 + 16) + 2 * (16 * 16 + 16) + 17 + 24 * 24
    assert sum(p.numel() for p in paper.parameters()) == 10 * per_stage
    assert small.num_stages == 3
    assert FDN.from_preset("small", num_stages=2).num_stages == 2
    with pytest.raises(ValueError, match="preset must be one of"):
        FDN.from_preset("huge")


def test_bad_inputs():
    y, kernel, filters = torch.rand(1, 1, 16, 16), _kernel(5, dtype=torch.float32), dct_filter_basis(5)
    zero = torch.zeros_like(y)
    with pytest.raises(ValueError, match="lam must be"):
        fdn_update(y, kernel, zero, 0.0, filters)
    with pytest.raises(ValueError, match="lam must be > 0"):
        fdn_update(y, kernel, zero, torch.tensor([-1.0]), filters)
    with pytest.raises(ValueError, match="cnn_term must have shape"):
        fdn_update(y, kernel, torch.zeros(1, 1, 16, 15), 1.0, filters)
    with pytest.raises(ValueError, match="filters must have shape"):
        fdn_update(y, kernel, zero, 1.0, filters[0])
    with pytest.raises(ValueError, match="y_tilde must have shape"):
        fdn_update(torch.rand(1, 2, 16, 16), kernel, torch.zeros(1, 2, 16, 16), 1.0, filters)
    with pytest.raises(TypeError, match="filters has dtype"):
        fdn_update(y, kernel, zero, 1.0, filters.double())
    with pytest.raises(ValueError, match="kernel must have odd sizes"):
        fdn_update(y, torch.full((1, 1, 4, 4), 1 / 16), zero, 1.0, filters)
    with pytest.raises(ValueError, match="estimate must have shape"):
        adjusted_observation(y, y, kernel)
    with pytest.raises(ValueError, match="size must be odd"):
        dct_filter_basis(4)
    net = FDN(**TINY)
    with pytest.raises(ValueError, match="blurred must have shape"):
        net(torch.rand(1, 3, 16, 16), kernel)
    with pytest.raises(ValueError, match="num_stages must be <= 3"):
        net(y, kernel, num_stages=4)
    with pytest.raises(ValueError, match="num_stages must be >= 1"):
        net(y, kernel, num_stages=0)
    with pytest.raises(ValueError, match="frozen_stages must be <= num_stages"):
        net(y, kernel, num_stages=2, frozen_stages=3)
    with pytest.raises(ValueError, match="noise_std must be"):
        net(y, kernel, noise_std=-0.01)
    with pytest.raises(ValueError, match="noise_std must hold 1 or 1 values"):
        net(y, kernel, noise_std=torch.tensor([0.01, 0.02]))
    with pytest.raises(ValueError, match="kernel must have batch size"):
        net(y, _kernel(5, batch=2, dtype=torch.float32))
    with pytest.raises(ValueError, match="num_stages must be >= 1"):
        FDN(num_stages=0)
    with pytest.raises(ValueError, match="filter_size must be odd"):
        FDN(filter_size=4)
    with pytest.raises(ValueError, match="greedy_steps must be >= 0"):
        FDNModule(greedy_steps=-1)
    with pytest.raises(ValueError, match="noise_std must be finite and > 0"):
        FDNModule(noise_std=0.0)


# --- training ---------------------------------------------------------------------------------


def test_negative_psnr_by_hand():
    estimate, target = torch.zeros(2, 1, 2, 2), torch.zeros(2, 1, 2, 2)
    estimate[0] = 0.1  # MSE 0.01: 20 dB
    estimate[1, ..., 0, 0] = 2.0  # MSE 1 (unclamped): 0 dB
    torch.testing.assert_close(negative_psnr(estimate, target), torch.tensor(-10.0))


def test_schedule_is_greedy_then_joint():
    module = FDNModule(overrides=TINY, greedy_steps=2)
    assert [module.schedule(step) for step in range(8)] == [(1, 0), (1, 0), (2, 1), (2, 1), (3, 2), (3, 2)] + [
        (3, 0)
    ] * 2
    assert FDNModule(overrides=TINY, greedy_steps=0).schedule(0) == (3, 0)


def _stages_with_grad(module: FDNModule) -> list[int]:
    return [i for i, stage in enumerate(module.net.stages) if any(p.grad is not None for p in stage.parameters())]


@pytest.mark.parametrize(("step", "trained"), [(0, [0]), (1, [1]), (2, [2]), (3, [0, 1, 2])])
def test_greedy_phase_gives_gradients_only_to_the_current_stage(step, trained, one_thread):
    torch.manual_seed(0)
    module = FDNModule(overrides=TINY, greedy_steps=1)
    batch = _batch(size=16)
    loss = module.training_loss(batch, step)
    loss.backward()
    assert _stages_with_grad(module) == trained
    stages, _ = module.schedule(step)
    outputs = module.net(batch["blurred"], batch["kernel"], 0.01, num_stages=stages)
    torch.testing.assert_close(loss, negative_psnr(outputs[-1], batch["sharp"]))


def _snapshot(module: FDNModule) -> list[torch.Tensor]:
    return [torch.cat([p.detach().flatten().clone() for p in stage.parameters()]) for stage in module.net.stages]


def test_schedule_follows_global_step_across_a_resume(tmp_path, one_thread):
    """Greedy steps 1, 3 stages: steps 0, 1 train stages 1, 2; the resumed step 2 trains stage 3 only."""
    torch.manual_seed(0)
    module = FDNModule(overrides=TINY, greedy_steps=1, lr=1e-2)
    loader = DataLoader([_batch(batch=1, size=16, seed=s) for s in range(4)], batch_size=None)
    before = _snapshot(module)
    trainer = quiet_trainer(tmp_path, max_steps=2, num_sanity_val_steps=0, limit_val_batches=0)
    trainer.fit(module, loader)
    middle = _snapshot(module)
    assert [not torch.equal(a, b) for a, b in zip(before, middle, strict=True)] == [True, True, False]
    trainer.save_checkpoint(tmp_path / "greedy.ckpt")
    resumed = FDNModule(overrides=TINY, greedy_steps=1, lr=1e-2)
    quiet_trainer(tmp_path, max_steps=3, num_sanity_val_steps=0, limit_val_batches=0).fit(
        resumed, loader, ckpt_path=tmp_path / "greedy.ckpt"
    )
    assert resumed.global_step == 3
    after = _snapshot(resumed)
    assert [not torch.equal(a, b) for a, b in zip(middle, after, strict=True)] == [False, False, True]


def test_module_trains_saves_and_reloads(tmp_path, one_thread):
    torch.manual_seed(0)
    module = FDNModule(preset="small", overrides=TINY, greedy_steps=1, panel_every=0)
    loader = DataLoader([_batch(batch=2, size=24, seed=s) for s in range(2)], batch_size=None)
    trainer = quiet_trainer(tmp_path, fast_dev_run=True)
    trainer.fit(module, loader, loader)
    assert torch.isfinite(trainer.callback_metrics["train/loss"])
    assert torch.isfinite(trainer.callback_metrics["val/loss"])
    trainer.save_checkpoint(tmp_path / "m.ckpt")
    reloaded = load_module(tmp_path / "m.ckpt")
    assert type(reloaded) is FDNModule and reloaded.hparams.greedy_steps == 1
    module.eval()
    batch = _batch(batch=1, size=30, kernel_size=7, seed=9)
    with torch.no_grad():
        expected, got = module(batch["blurred"], batch["kernel"]), reloaded(batch["blurred"], batch["kernel"])
    assert len(got) == 3
    for a, b in zip(expected, got, strict=True):
        torch.testing.assert_close(a, b, atol=0, rtol=0)
