"""B-spline framelets: tight frame, zero-mean high-pass, the 1/Σ|γ| weights and their use in the f-step."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from imuedge.deconv import fft_deconv, framelet_filters, framelet_weights, kernel_to_otf

H0 = torch.tensor([1.0, 2.0, 1.0], dtype=torch.float64) / 4
H1 = torch.tensor([1.0, 0.0, -1.0], dtype=torch.float64) * math.sqrt(2) / 4
H2 = torch.tensor([-1.0, 2.0, -1.0], dtype=torch.float64) / 4


def test_filters_are_the_tensor_products_of_the_three_1d_filters():
    filters = framelet_filters(dtype=torch.float64)
    assert filters.shape == (9, 3, 3)
    one_d = (H0, H1, H2)
    for i in range(3):
        for j in range(3):
            torch.testing.assert_close(filters[3 * i + j], torch.outer(one_d[i], one_d[j]))
    torch.testing.assert_close(framelet_filters(include_lowpass=False, dtype=torch.float64), filters[1:])


@pytest.mark.parametrize("size", [(16, 16), (17, 24), (5, 7)])
def test_nine_filters_form_a_tight_frame_at_every_frequency(size):
    otf = kernel_to_otf(framelet_filters(dtype=torch.float64), size)
    power = otf.abs().square().sum(0)
    torch.testing.assert_close(power, torch.ones_like(power), atol=1e-12, rtol=0)


def test_tight_frame_on_a_continuous_frequency_grid():
    # The DTFT of each 3-tap filter at arbitrary frequencies, not only on a DFT grid.
    omega = torch.linspace(-math.pi, math.pi, 101, dtype=torch.float64)
    taps = torch.arange(-1, 2, dtype=torch.float64)
    phase = torch.exp(-1j * omega[:, None] * taps[None, :])  # (Ω, 3)
    responses = [phase @ h.to(torch.complex128) for h in (H0, H1, H2)]
    total = sum(ri.abs().square()[:, None] * rj.abs().square()[None, :] for ri in responses for rj in responses)
    torch.testing.assert_close(total, torch.ones_like(total), atol=1e-12, rtol=0)


def test_high_pass_filters_have_zero_mean_and_the_low_pass_sums_to_one():
    filters = framelet_filters(dtype=torch.float64)
    assert filters[0].sum().item() == pytest.approx(1.0, abs=1e-15)
    assert filters[1:].sum(dim=(-2, -1)).abs().max().item() < 1e-15
    # Zero response at DC: a constant image is annihilated by every high-pass filter.
    constant = torch.full((1, 1, 9, 9), 0.7, dtype=torch.float64)
    out = F.conv2d(F.pad(constant, (1,) * 4, mode="circular"), filters[1:, None])
    assert out.abs().max().item() < 1e-15


def test_analysis_then_synthesis_reconstructs_the_image():
    # Tight frame in the pixel domain: Σ_j γ_j^T (γ_j f) = f on a periodic grid, by direct convolution.
    image = torch.rand(1, 1, 12, 11, dtype=torch.float64)
    filters = framelet_filters(dtype=torch.float64)[:, None]
    coefficients = F.conv2d(F.pad(image, (1,) * 4, mode="circular"), filters)  # correlation
    synthesis = F.conv_transpose2d(coefficients, filters)  # adjoint, on the (H + 2) × (W + 2) canvas
    folded = synthesis[..., 1:-1, 1:-1].clone()  # fold the periodic overhang back onto the grid
    folded[..., 0, :] += synthesis[..., -1, 1:-1]
    folded[..., -1, :] += synthesis[..., 0, 1:-1]
    folded[..., :, 0] += synthesis[..., 1:-1, -1]
    folded[..., :, -1] += synthesis[..., 1:-1, 0]
    folded[..., 0, 0] += synthesis[..., -1, -1]
    folded[..., 0, -1] += synthesis[..., -1, 0]
    folded[..., -1, 0] += synthesis[..., 0, -1]
    folded[..., -1, -1] += synthesis[..., 0, 0]
    torch.testing.assert_close(folded, image, atol=1e-12, rtol=0)


def test_weights_are_the_inverse_l1_norms():
    norms = torch.tensor([1.0, math.sqrt(2) / 2, 1.0], dtype=torch.float64)  # Σ|h0|, Σ|h1|, Σ|h2|
    expected = 1.0 / torch.outer(norms, norms).flatten()
    torch.testing.assert_close(framelet_weights(framelet_filters(dtype=torch.float64)), expected)
    assert framelet_weights(framelet_filters(include_lowpass=False))[0].item() == pytest.approx(math.sqrt(2))


def test_f_step_weights_each_filter_by_lambda_over_its_l1_norm():
    # Scaling the filters by 2 scales |Γ̂|² by 4 and the weight by 1/2: the same as doubling λ.
    g, z = torch.rand(1, 1, 20, 20, dtype=torch.float64), torch.rand(1, 1, 20, 20, dtype=torch.float64)
    kernel = torch.full((1, 1, 3, 3), 1 / 9, dtype=torch.float64)
    filters = framelet_filters(include_lowpass=False, dtype=torch.float64)
    scaled = fft_deconv(g, kernel, z=z, lam=0.1, filters=2 * filters, boundary="circular")
    doubled = fft_deconv(g, kernel, z=z, lam=0.2, filters=filters, boundary="circular")
    torch.testing.assert_close(scaled, doubled)
    different = fft_deconv(g, kernel, z=z, lam=0.1, filters=filters, boundary="circular")
    assert (different - doubled).abs().max().item() > 1e-3


def test_dtype_and_device(device, dtype):
    filters = framelet_filters(dtype=dtype, device=device)
    assert filters.dtype == dtype and filters.device.type == device.type
