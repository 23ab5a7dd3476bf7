"""TLSStage / TLSDeblur: the unrolled graph, N + 1 estimates, gradients, presets, drop-in training, compile."""

from __future__ import annotations

import kornia
import pytest
import torch
from helpers import textured_image
from torch import nn

from imuedge import kernel_blur
from imuedge.deconv import TLS_PRESETS, TLSDeblur, TLSStage, fft_deconv
from imuedge.edges import CannyEdgeHead
from imuedge.losses import DeblurLoss, ImageLoss
from imuedge.nets import DnCNN, DualPathUNet

pytestmark = pytest.mark.usefixtures("one_thread")


def _box(size: int = 5, batch: int = 1, dtype=torch.float32) -> torch.Tensor:
    return torch.full((batch, 1, size, size), 1.0 / size**2, dtype=dtype)


def _line_kernel(length: int = 7, batch: int = 1) -> torch.Tensor:
    kernel = torch.zeros(batch, 1, length, length)
    kernel[:, 0, length // 2, : length // 2 + 1] = 1.0  # a horizontal smear ending at the centre
    return kernel / kernel.sum(dim=(-2, -1), keepdim=True)


def _tiny(num_iters: int = 4, **overrides) -> TLSDeblur:
    sizes = {"denoiser_depth": 3, "denoiser_width": 4, "unet_widths": (2, 4, 4, 4)}
    return TLSDeblur(num_iters=num_iters, **{**sizes, **overrides})


def test_returns_n_plus_one_estimates_of_the_input_shape():
    torch.manual_seed(0)
    net = TLSDeblur.from_preset("small")
    blurred = torch.rand(2, 1, 24, 28)
    estimates = net(blurred, _line_kernel(7, batch=2))
    assert isinstance(estimates, list) and len(estimates) == net.num_iters + 1 == 5
    assert all(e.shape == blurred.shape and e.dtype == blurred.dtype for e in estimates)
    assert len(_tiny(num_iters=2)(blurred, _box())) == 3


def test_the_unrolled_graph_is_algorithm_1():
    torch.manual_seed(0)
    net = _tiny(num_iters=2).eval()
    blurred, kernel = textured_image(24, seed=5), _line_kernel()
    estimates = net(blurred, kernel)
    # f⁰: the f-step with z = u = 0 and λ⁽⁰⁾.
    torch.testing.assert_close(estimates[0], fft_deconv(blurred, kernel, lam=0.005))
    with torch.no_grad():
        for index, stage in enumerate(net.stages):
            previous = estimates[index]
            z = stage.denoiser(previous)
            # The residual by direct convolution (kernel_blur), not by the stage's FFT route.
            u = stage.corrector(blurred - kernel_blur(previous, kernel, border_type="replicate"), previous)
            expected = fft_deconv(blurred, kernel, u, z, lam=0.5)
            torch.testing.assert_close(estimates[index + 1], expected, atol=1e-5, rtol=0)


def test_the_shared_plan_and_channels_last_weights_compute_the_reference_network_in_float64():
    # The optimised forward (spectra shared by every f-step, channels-last convolution weights)
    # against the plain route: every f-step solving its own spectra, contiguous weights.
    torch.manual_seed(0)
    net = TLSDeblur.from_preset("small", num_iters=2, zero_init=False, learn_lambdas=True, padding=8).double()
    reference = TLSDeblur.from_preset("small", num_iters=2, zero_init=False, learn_lambdas=True, padding=8).double()
    reference.load_state_dict(net.state_dict())
    reference.to(memory_format=torch.contiguous_format)
    assert next(net.stages[0].denoiser.parameters()).is_contiguous(memory_format=torch.channels_last)
    blurred, kernel = textured_image(24, seed=2).double().expand(2, 1, 24, 24), _line_kernel(batch=2).double()
    estimates = net(blurred, kernel)
    expected = [fft_deconv(blurred, kernel, lam=reference.initial_lambda(), padding=8)]
    for stage in reference.stages:
        expected.append(stage(blurred, kernel, expected[-1]))
    for a, b in zip(estimates, expected, strict=True):
        torch.testing.assert_close(a, b, atol=1e-10, rtol=0)
    sum(e.square().sum() for e in estimates).backward()
    sum(e.square().sum() for e in expected).backward()
    for (name, a), b in zip(net.named_parameters(), reference.parameters(), strict=True):
        torch.testing.assert_close(a.grad, b.grad, atol=1e-9, rtol=1e-9, msg=name)


def _params_without_gradient(net: nn.Module) -> list[str]:
    return [n for n, p in net.named_parameters() if p.grad is None or not bool((p.grad != 0).any())]


def test_gradients_reach_every_parameter():
    torch.manual_seed(0)
    net = TLSDeblur.from_preset("small", zero_init=False, learn_lambdas=True).double()
    blurred = torch.rand(2, 1, 16, 16, dtype=torch.float64)
    ImageLoss()(net(blurred, _line_kernel().double()), torch.rand(2, 1, 16, 16, dtype=torch.float64)).backward()
    names = [n for n, _ in net.named_parameters()]
    assert len(names) > 0 and any(n.startswith("stages.3.") for n in names)
    assert "initial_lambda.log_value" in names and "stages.3.lam_weight.log_value" in names
    # Each DnCNN's last bias shifts z by a constant, which the f-step cannot see (its prior acts through
    # high-pass filters only): that gradient is zero but for rounding (in float32 it is 1e-9-1e-7 and
    # may come out exactly 0). Every other parameter gets a real gradient.
    blind = {f"stages.{i}.denoiser.body.{len(stage.denoiser.body) - 1}.bias" for i, stage in enumerate(net.stages)}
    assert blind <= set(names)
    assert all(float(p.grad.abs().max()) < 1e-12 for n, p in net.named_parameters() if n in blind)
    assert sorted(set(_params_without_gradient(net)) - blind) == []


def test_zero_init_stages_start_as_plain_f_steps_and_learn_after_one_step():
    torch.manual_seed(0)
    net = TLSDeblur.from_preset("small")  # zero_init=True by default
    blurred, kernel, sharp = torch.rand(2, 1, 16, 16), _line_kernel(), torch.rand(2, 1, 16, 16)
    estimates = net(blurred, kernel)
    for index in range(1, len(estimates)):
        # z = f (identity denoiser) and u = 0: exactly the f-step regularised towards the previous estimate.
        expected = fft_deconv(blurred, kernel, None, estimates[index - 1], lam=0.5)
        torch.testing.assert_close(estimates[index], expected, atol=1e-5, rtol=0)
    ImageLoss()(estimates, sharp).backward()
    # At first only the zeroed last layers get a gradient (the rest sits behind a zero weight);
    # after one Adam step every parameter does.
    last = [s.denoiser.body[-1].weight for s in net.stages] + [s.corrector.out.weight for s in net.stages]
    assert all(bool((p.grad != 0).any()) for p in last)
    assert _params_without_gradient(net)
    torch.optim.Adam(net.parameters(), lr=1e-3).step()
    net.zero_grad()
    ImageLoss()(net(blurred, kernel), sharp).backward()
    assert not _params_without_gradient(net)


def test_untrained_network_does_not_make_the_estimate_worse():
    # Issue 11: with zero-initialised last layers no stage of an untrained network is more than
    # 0.5 dB below the initial f-step on blurred dead-leaves items, in training mode (batch
    # statistics) and in evaluation mode; Nan & Ji's orthogonal init everywhere loses ~10 dB in
    # training mode, where batch norm scales the random output up to unit variance.
    from imuedge.data import SyntheticBlurDataset
    from imuedge.quality import psnr

    items = [SyntheticBlurDataset("deadleaves", "val", length=4)[i] for i in range(4)]
    blurred, kernel, sharp = (torch.stack([item[key] for item in items]) for key in ("blurred", "kernel", "sharp"))

    def stage_psnrs(zero_init: bool, train: bool) -> list[float]:
        torch.manual_seed(0)
        net = TLSDeblur.from_preset("small", zero_init=zero_init).train(train)
        with torch.no_grad():
            return [psnr(e, sharp).item() for e in net(blurred, kernel)]

    for train in (True, False):
        harmless = stage_psnrs(True, train)
        assert min(harmless[1:]) > harmless[0] - 0.5, (train, harmless)
    noisy = stage_psnrs(False, True)
    assert min(noisy[1:]) < noisy[0] - 3.0, noisy  # the failure the option fixes, kept visible


def test_learned_lambdas_start_at_the_given_values_and_stay_positive():
    net = _tiny(num_iters=2, lambdas=(0.005, 0.5), learn_lambdas=True)
    torch.testing.assert_close(torch.tensor(net.current_lambdas()), torch.tensor([0.005, 0.5, 0.5]))
    with torch.no_grad():
        for parameter in net.parameters():
            if parameter.ndim == 0:
                parameter.fill_(-30.0)  # far below zero: exp keeps λ > 0
    assert min(net.current_lambdas()) > 0
    fixed = _tiny(num_iters=2)
    assert fixed.current_lambdas() == [0.005, 0.5, 0.5] and not any(p.ndim == 0 for p in fixed.parameters())


def test_every_stage_has_its_own_weights():
    net = _tiny(num_iters=3)
    pointers = [{p.data_ptr() for p in stage.parameters()} for stage in net.stages]
    assert all(a.isdisjoint(b) for i, a in enumerate(pointers) for b in pointers[i + 1 :])
    first = [s.denoiser.body[0].weight for s in net.stages]
    assert not torch.equal(first[0], first[1])  # independently initialised


def test_presets_and_the_paper_architecture():
    with torch.device("meta"):  # sizes only: skips the (slow on CPU) orthogonal initialisation
        paper, default = TLSDeblur.from_preset("paper"), TLSDeblur()
    stage = paper.stages[0]
    assert isinstance(stage.denoiser, DnCNN) and stage.denoiser.depth == 17 and stage.denoiser.width == 64
    assert isinstance(stage.corrector, DualPathUNet) and stage.corrector.widths == (64, 128, 256, 256)
    assert paper.num_iters == 4 and paper.lambdas == (0.005, 0.5, 0.5, 0.5, 0.5)
    # 4 stages × (DnCNN 556,097 + DP-UNet 5,983,169), see test_nets for the per-net counts.
    assert sum(p.numel() for p in paper.parameters()) == 4 * (556_097 + 5_979_841) == 26_143_752
    assert sum(p.numel() for p in default.parameters()) == 26_143_752  # the defaults are the paper's
    small = TLSDeblur.from_preset("small", num_iters=2, lambdas=(0.01, 0.2))
    assert small.num_iters == 2 and small.lambdas == (0.01, 0.2, 0.2)
    assert small.stages[0].denoiser.width == TLS_PRESETS["small"]["denoiser_width"]
    assert sum(p.numel() for p in TLSDeblur.from_preset("small").parameters()) == 406_440


def test_lambdas_per_stage():
    net = _tiny(num_iters=2, lambdas=(0.01, 0.2, 0.4))
    assert [s.lam for s in net.stages] == [0.2, 0.4]
    blurred = torch.rand(1, 1, 16, 16)
    torch.testing.assert_close(net(blurred, _box())[0], fft_deconv(blurred, _box(), lam=0.01))


def test_batched_kernels_match_single_items():
    torch.manual_seed(0)
    net = _tiny(num_iters=2).eval()  # eval: batch norm must not mix the items
    blurred = torch.rand(2, 1, 20, 20)
    kernels = torch.cat((_line_kernel(), _box(7)))
    both = net(blurred, kernels)
    for i in range(2):
        single = net(blurred[i : i + 1], kernels[i : i + 1])
        torch.testing.assert_close(both[-1][i : i + 1], single[-1], atol=1e-5, rtol=0)


def test_stage_accepts_any_networks_with_the_same_signature():
    class ZeroCorrector(nn.Module):
        def forward(self, residual, image):
            return torch.zeros_like(image)

    stage = TLSStage(nn.Identity(), ZeroCorrector(), lam=0.3, boundary="circular")
    blurred, estimate = torch.rand(1, 1, 16, 16), torch.rand(1, 1, 16, 16)
    torch.testing.assert_close(
        stage(blurred, _box(), estimate), fft_deconv(blurred, _box(), None, estimate, 0.3, None, "circular")
    )
    assert "boundary='circular'" in repr(stage)


def test_device_and_dtype(device, dtype):
    net = _tiny(num_iters=1).to(device=device, dtype=dtype)
    out = net(torch.rand(1, 1, 16, 16, device=device, dtype=dtype), _box(dtype=dtype).to(device))
    assert out[-1].dtype == dtype and out[-1].device.type == device.type


class _DeblurThenEdges(nn.Module):
    """A user pipeline: RGB → gray (Kornia) → TLSDeblur → soft edges of every estimate."""

    def __init__(self):
        super().__init__()
        self.gray = kornia.color.RgbToGrayscale()
        self.deblur = TLSDeblur.from_preset("small", num_iters=2)
        self.edges = nn.Sequential(kornia.filters.GaussianBlur2d((3, 3), (0.5, 0.5)), CannyEdgeHead(temperature=0.2))

    def forward(self, rgb: torch.Tensor, kernel: torch.Tensor) -> list[torch.Tensor]:
        return self.deblur(self.gray(rgb), kernel)


def test_drop_in_pipeline_with_kornia_ops_trains():
    torch.manual_seed(0)
    model = _DeblurThenEdges()
    sharp_gray = torch.cat([textured_image(32, seed=s) for s in range(2)])
    sharp = sharp_gray.expand(2, 3, 32, 32) * torch.tensor([1.0, 0.9, 0.8]).view(1, 3, 1, 1)
    kernel = _line_kernel(7, batch=2)
    blurred = kornia.augmentation.ColorJitter(0.05, p=1.0)(kernel_blur(sharp, kernel)).clamp(0, 1)
    edges = CannyEdgeHead().binary(sharp_gray)  # ground truth from the sharp image
    loss_fn = DeblurLoss("all", head=model.edges, image_weight=1.0)  # a Sequential: scored as probabilities
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(6):
        estimates = model(blurred, kernel)
        loss = loss_fn(estimates, kornia.color.rgb_to_grayscale(sharp), edges)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert all(torch.isfinite(torch.tensor(losses)))
    assert losses[-1] < losses[0]
    probability = model.edges(model(blurred, kernel)[-1])
    assert probability.shape == (2, 1, 32, 32) and 0 < probability.min() and probability.max() < 1


def test_dynamo_captures_tls_deblur_in_one_graph():
    net = _tiny(num_iters=1)
    explanation = torch._dynamo.explain(net)(torch.rand(1, 1, 16, 16), _box())
    assert explanation.graph_break_count == 0 and explanation.graph_count == 1


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:Torchinductor does not support code generation for complex")
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_torch_compile_inductor_matches_eager_forward_and_backward():
    torch.manual_seed(0)
    net = _tiny(num_iters=2)
    blurred, kernel = torch.rand(2, 1, 24, 24), _line_kernel()
    compiled = torch.compile(net, fullgraph=True)
    eager_out = net(blurred, kernel)
    sum(o.square().sum() for o in eager_out).backward()
    eager_grads = torch.cat([p.grad.flatten() for p in net.parameters()])
    net.zero_grad()
    compiled_out = compiled(blurred, kernel)
    sum(o.square().sum() for o in compiled_out).backward()
    compiled_grads = torch.cat([p.grad.flatten() for p in net.parameters()])
    for a, b in zip(compiled_out, eager_out, strict=True):
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)
    scale = eager_grads.abs().max().item()
    torch.testing.assert_close(compiled_grads, eager_grads, atol=1e-3 * scale, rtol=1e-3)


def test_bad_input_names_the_argument():
    net = _tiny(num_iters=1)
    with pytest.raises(ValueError, match="^blurred must have shape"):
        net(torch.rand(1, 3, 16, 16), _box())
    with pytest.raises(ValueError, match="^kernel must have odd"):
        net(torch.rand(1, 1, 16, 16), torch.full((1, 1, 4, 4), 1 / 16))
    with pytest.raises(ValueError, match="^kernel must have batch size"):
        net(torch.rand(2, 1, 16, 16), _box(batch=3))
    with pytest.raises(ValueError, match="^lambdas must hold 2 or num_iters"):
        TLSDeblur(num_iters=3, lambdas=(0.1, 0.2, 0.3))
    with pytest.raises(ValueError, match="^lambdas must be a finite number > 0"):
        _tiny(lambdas=(0.005, -0.5))
    with pytest.raises(ValueError, match=r"^name must be one of \['paper', 'small'\], got 'huge'"):
        TLSDeblur.from_preset("huge")
    with pytest.raises(ValueError, match="^boundary must be one of"):
        _tiny(boundary="periodic")
    with pytest.raises(ValueError, match="^estimate must have shape"):
        net.stages[0](torch.rand(1, 1, 16, 16), _box(), torch.rand(1, 1, 16, 8))
    with pytest.raises(ValueError, match="^lam must be a finite number > 0"):
        TLSStage(nn.Identity(), nn.Identity(), lam=0)


def test_f_step_with_the_oracle_correction_recovers_the_image():
    # Issue 11, analytic: g = k ⊛ f with the true kernel k, the network gets a wrong kernel k̂.
    # With u* = g − k̂ ⊛ f, eq. (9)'s data term ‖k̂ ⊛ f − (g − u*)‖² is zero at f itself, so the
    # f-step returns f exactly when z = f (any λ), and nearly with z = 0 and a tiny λ (k̂ is a
    # Gaussian: its transfer function has no zeros). Without u* it cannot.
    from kornia.filters import get_gaussian_kernel2d

    sharp = textured_image(48, seed=5, dtype=torch.float64)
    true_kernel = _line_kernel(9).double()
    wrong = get_gaussian_kernel2d((9, 9), (1.0, 1.0)).double()[None]
    blurred = kernel_blur(sharp, true_kernel, border_type="circular")
    oracle_u = blurred - kernel_blur(sharp, wrong, border_type="circular")
    exact = fft_deconv(blurred, wrong, oracle_u, sharp, lam=0.5, boundary="circular")
    torch.testing.assert_close(exact, sharp, atol=1e-10, rtol=0)
    near = fft_deconv(blurred, wrong, oracle_u, None, lam=1e-10, boundary="circular")
    assert (near - sharp).abs().max() < 1e-3
    without = fft_deconv(blurred, wrong, None, sharp, lam=0.5, boundary="circular")
    assert (without - sharp).abs().max() > 0.05


def test_keep_estimate_makes_every_untrained_stage_return_its_input():
    generator = torch.Generator().manual_seed(0)
    blurred = torch.rand(2, 1, 48, 56, generator=generator, dtype=torch.float64)
    kernel = torch.rand(2, 1, 9, 9, generator=generator, dtype=torch.float64)
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    for lam in (0.05, 0.5, 8.0):
        kept = TLSDeblur.from_preset(
            "small", num_iters=3, lambdas=(0.5, lam), keep_estimate=True, boundary="circular"
        ).double()
        plain = TLSDeblur.from_preset("small", num_iters=3, lambdas=(0.5, lam), boundary="circular").double()
        with torch.no_grad():
            estimates, moved = kept(blurred, kernel), plain(blurred, kernel)
        for estimate in estimates[1:]:
            torch.testing.assert_close(estimate, estimates[0], rtol=0, atol=1e-10)
        # Without it an untrained stage is a further, less regularised f-step.
        assert (moved[1] - moved[0]).abs().max() > 1e-3
    # Its networks still get gradients: training can move the estimate.
    kept = TLSDeblur.from_preset("small", num_iters=1, lambdas=(0.5, 0.5), keep_estimate=True).double()
    kept(blurred, kernel)[-1].square().mean().backward()
    last = [p for name, p in kept.named_parameters() if "corrector" in name and p.grad is not None]
    assert last and any(float(p.grad.abs().max()) > 0 for p in last)
    assert "keep_estimate=True" in repr(kept)
