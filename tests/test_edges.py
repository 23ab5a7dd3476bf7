"""CannyEdgeHead: soft probability on Kornia's NMS magnitude, binary edges equal to Kornia's, units, bad input."""

from __future__ import annotations

import pytest
import torch
from helpers import textured_image
from kornia.filters import canny
from omegaconf import OmegaConf

from imuedge.edges import CannyEdgeHead, canny_edge_logits, canny_edge_probability

pytestmark = pytest.mark.usefixtures("one_thread")


def _step(contrast: float, size: int = 24, dtype=torch.float64) -> torch.Tensor:
    image = torch.full((1, 1, size, size), 0.2, dtype=dtype)
    image[..., size // 2 :] += contrast
    return image


def test_soft_output_gradcheck_float64():
    gen = torch.Generator().manual_seed(0)
    for channels in (1, 3):
        image = torch.rand(1, channels, 10, 11, generator=gen, dtype=torch.float64, requires_grad=True)
        head = CannyEdgeHead(temperature=0.5)
        assert torch.autograd.gradcheck(head, (image,))


@pytest.mark.parametrize(
    ("low", "high", "kernel_size", "sigma", "hysteresis"),
    [(0.2, 0.5, (5, 5), (1.0, 1.0), True), (0.05, 0.1, 3, (0.8, 1.5), True), (0.3, 0.9, (7, 7), (2.0, 2.0), False)],
)
@pytest.mark.parametrize("channels", [1, 3])
def test_binary_edges_equal_kornia_canny_at_the_same_settings(low, high, kernel_size, sigma, hysteresis, channels):
    image = textured_image(48, seed=4).expand(2, channels, 48, 48).clone()
    image[1] = image[1].flip(-1)
    head = CannyEdgeHead(low, high, kernel_size=kernel_size, sigma=sigma, hysteresis=hysteresis)
    magnitude, expected = canny(image, low, high, kernel_size, sigma, hysteresis)
    edges = head.binary(image)
    assert torch.equal(edges, expected)
    assert 0 < edges.sum() < edges.numel()  # a non-trivial map
    # The soft output is the sigmoid of the same NMS magnitude.
    soft = head(image)
    torch.testing.assert_close(soft, torch.sigmoid((magnitude - head.threshold) / head.temperature))
    probability, binary = head.detect(image)
    torch.testing.assert_close(probability, soft)
    assert torch.equal(binary, expected)


def test_unit_step_reads_2_59_and_soft_values_are_analytic():
    head = CannyEdgeHead()
    logits = head.logits(_step(1.0))
    magnitude = logits * head.temperature + head.threshold
    ridge = magnitude[0, 0, 12]
    assert ridge.max().item() == pytest.approx(2.587, abs=0.01)  # Kornia 0.9 units
    assert int((ridge > 0).sum()) == 1  # NMS keeps one column
    probability = head(_step(1.0))
    off_ridge = torch.sigmoid(torch.tensor(-head.threshold / head.temperature, dtype=torch.float64))
    torch.testing.assert_close(probability[0, 0, :, 3], off_ridge.expand(24))  # flat region: m = 0
    assert probability[0, 0, 12].max().item() > 0.999


def test_soft_probability_crosses_one_half_at_the_documented_contrast():
    # Default threshold 0.35 ≈ 2.59 × 0.135: weaker steps stay below ½, stronger ones go above.
    head = CannyEdgeHead()
    assert head.threshold == pytest.approx(0.35)
    assert head(_step(0.11)).max().item() < 0.5
    assert head(_step(0.16)).max().item() > 0.5
    assert head.binary(_step(0.07)).sum().item() == 0  # below the low threshold (≈ 0.08 contrast)
    assert head.binary(_step(0.25)).sum().item() > 0  # above the high threshold (≈ 0.19 contrast)


def test_functional_equals_module_and_rgb_is_converted_to_gray():
    image = torch.rand(2, 3, 20, 20)
    head = CannyEdgeHead(threshold=0.4, temperature=0.2)
    torch.testing.assert_close(head(image), canny_edge_probability(image, 0.4, 0.2))
    torch.testing.assert_close(head.logits(image), canny_edge_logits(image, 0.4, 0.2))
    gray = 0.299 * image[:, :1] + 0.587 * image[:, 1:2] + 0.114 * image[:, 2:]
    torch.testing.assert_close(head(image), head(gray), atol=1e-5, rtol=0)


def test_sigma_given_as_list_or_listconfig_works():
    image = torch.rand(1, 1, 16, 16)
    reference = CannyEdgeHead(sigma=(1.2, 0.7))
    for sigma in ([1.2, 0.7], OmegaConf.create([1.2, 0.7])):
        head = CannyEdgeHead(sigma=sigma)
        assert head.sigma == (1.2, 0.7)
        torch.testing.assert_close(head(image), reference(image))
        assert torch.equal(head.binary(image), reference.binary(image))
    assert CannyEdgeHead(sigma=1.5).sigma == (1.5, 1.5)


def test_binary_map_carries_no_gradient_and_soft_does():
    image = torch.rand(1, 1, 16, 16, requires_grad=True)
    head = CannyEdgeHead()
    assert not head.binary(image).requires_grad
    probability, edges = head.detect(image)
    assert probability.requires_grad and not edges.requires_grad


def test_device_and_dtype(device, dtype):
    image = torch.rand(2, 1, 16, 16, device=device, dtype=dtype)
    head = CannyEdgeHead()
    assert head(image).dtype == dtype and head(image).device.type == device.type
    assert head.binary(image).dtype == dtype


def test_repr_lists_the_settings():
    text = repr(CannyEdgeHead(0.1, 0.3))
    assert "low_threshold=0.1" in text and "threshold=0.2" in text and "sigma=(1.0, 1.0)" in text


def test_bad_input_names_the_argument():
    head = CannyEdgeHead()
    with pytest.raises(ValueError, match="^image must have 1 or 3 channels"):
        head(torch.rand(1, 2, 8, 8))
    with pytest.raises(ValueError, match="^image must have shape"):
        head(torch.rand(8, 8))
    with pytest.raises(TypeError, match="^image must be a torch.Tensor"):
        head.binary([[0.0]])
    with pytest.raises(ValueError, match="^low_threshold must satisfy"):
        CannyEdgeHead(0.5, 0.2)
    with pytest.raises(ValueError, match="^low_threshold must satisfy"):
        CannyEdgeHead(0.0, 0.2)
    with pytest.raises(ValueError, match="^temperature must be > 0"):
        CannyEdgeHead(temperature=0.0)
    with pytest.raises(ValueError, match="^threshold must be >= 0"):
        canny_edge_probability(torch.rand(1, 1, 8, 8), threshold=-1.0)
    with pytest.raises(ValueError, match="^kernel_size must be an odd int"):
        CannyEdgeHead(kernel_size=4)
    with pytest.raises(ValueError, match="^sigma must be two values > 0"):
        CannyEdgeHead(sigma=(1.0, 1.0, 1.0))
    with pytest.raises(TypeError, match="^sigma must be a number"):
        CannyEdgeHead(sigma=None)
    with pytest.raises(TypeError, match="^sigma must be a number"):
        CannyEdgeHead(sigma="12")


def test_gradient_logits_equal_the_canny_magnitude_on_its_ridges_and_exist_everywhere():
    # Two routes to the same magnitude: Kornia's canny keeps the unsuppressed magnitude on the
    # ridges and zeroes it elsewhere; gradient_edge_logits must equal it there and be smooth off them.
    from imuedge.edges import gradient_edge_logits

    image = textured_image(48, seed=3)
    nms = canny_edge_logits(image, threshold=0.0, temperature=1.0)
    full = gradient_edge_logits(image, threshold=0.0, temperature=1.0)
    ridge = nms > 1e-3
    assert ridge.float().mean() > 0.05
    torch.testing.assert_close(full[ridge], nms[ridge], atol=1e-5, rtol=1e-5)
    assert (full[~ridge] > 1e-3).float().mean() > 0.5  # NMS zeroed these; the magnitude is there
    rgb = image.expand(1, 3, 48, 48)
    torch.testing.assert_close(gradient_edge_logits(rgb), gradient_edge_logits(image))
    head = CannyEdgeHead(soft="gradient")
    torch.testing.assert_close(head.logits(image), gradient_edge_logits(image, head.threshold, head.temperature))
    assert "soft='gradient'" in repr(head)
    with pytest.raises(ValueError, match="soft"):
        CannyEdgeHead(soft="sobel")


def test_gradient_logits_gradcheck_float64():
    from imuedge.edges import gradient_edge_logits

    image = torch.rand(1, 1, 10, 10, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: gradient_edge_logits(x), (image,))


@pytest.mark.parametrize(("kernel_size", "sigma"), [((5, 5), (1.0, 1.0)), ((3, 7), (0.8, 2.0)), ((1, 5), (1.0, 1.5))])
def test_blurred_sobel_equals_kornias_filters_with_the_gradient_in_float64(kernel_size, sigma):
    # Two routes to the same gradient: shifted slices (the fast one) and Kornia's blur and Sobel convolutions.
    from kornia.filters import gaussian_blur2d, spatial_gradient

    from imuedge.edges import _blurred_sobel

    torch.manual_seed(0)
    image = torch.rand(2, 1, 17, 12, dtype=torch.float64, requires_grad=True)
    weights = torch.randn(2, 2, 1, 17, 12, dtype=torch.float64)
    fast = torch.stack(_blurred_sobel(image, kernel_size, sigma))
    kornia = spatial_gradient(gaussian_blur2d(image, kernel_size, sigma), normalized=False)[:, :, :].movedim(2, 0)
    torch.testing.assert_close(fast, kornia, rtol=0, atol=1e-13)
    (fast_gradient,) = torch.autograd.grad((fast * weights).sum(), image)
    (kornia_gradient,) = torch.autograd.grad((kornia * weights).sum(), image)
    torch.testing.assert_close(fast_gradient, kornia_gradient, rtol=0, atol=1e-13)
    # A per-image sigma tensor goes through Kornia itself, with the same values.
    per_image = torch.tensor([sigma, sigma], dtype=torch.float64)
    torch.testing.assert_close(torch.stack(_blurred_sobel(image, kernel_size, per_image)), fast, rtol=0, atol=1e-13)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_suppressed_logits_equal_kornias_canny_pixel_for_pixel_with_the_gradient(dtype):
    # Two routes to the NMS magnitude: the soft head's (shifted-slice gradient, its own suppression) and
    # kornia.filters.canny. Piecewise-constant dead leaves have exact ties across their edges; the kept
    # pixels must be the same ones, in float32 too, and in float64 the gradients equal.
    import numpy as np

    from imuedge.data.deadleaves import dead_leaves

    rng = np.random.default_rng(0)
    leaves = torch.stack([torch.from_numpy(dead_leaves(64, rng)[0]).float()[None] for _ in range(3)])
    images = torch.cat((leaves, textured_image(64, seed=2), torch.rand(1, 1, 64, 64))).to(dtype).requires_grad_()
    ours = canny_edge_logits(images, threshold=0.0, temperature=1.0)
    kornias, _ = canny(images, 1.0, 1.0, hysteresis=False)
    assert torch.equal(ours > 0, kornias > 0) and (kornias > 0).float().mean() > 0.02
    torch.testing.assert_close(ours, kornias, rtol=0, atol=1e-5 if dtype == torch.float32 else 1e-12)
    if dtype == torch.float64:
        weights = torch.randn_like(ours)
        (ours_gradient,) = torch.autograd.grad((ours * weights).sum(), images)
        (kornias_gradient,) = torch.autograd.grad((kornias * weights).sum(), images)
        torch.testing.assert_close(ours_gradient, kornias_gradient, rtol=0, atol=1e-12)
    # A vertical step: the two columns across it tie exactly, and float rounding decides which one is kept,
    # in Kornia's convolutions and in our slices alike (they can decide differently). One of the two, once.
    for low, contrast in ((0.2, 0.6), (0.0, 1.0), (0.25, 0.5)):
        image = torch.full((1, 1, 32, 32), low, dtype=dtype)
        image[..., 16:] += contrast
        ridge = canny_edge_logits(image, threshold=0.0, temperature=1.0)[0, 0]
        kornias_ridge = canny(image, 1.0, 1.0, hysteresis=False)[0][0, 0]
        kept = (ridge > 0).sum(dim=1)
        assert torch.equal(kept, torch.ones(32, dtype=kept.dtype)) and (ridge[:, 14:18] > 0).any(dim=1).all()
        torch.testing.assert_close(ridge.amax(dim=1), kornias_ridge.amax(dim=1), rtol=0, atol=1e-5)


def test_labelled_hysteresis_is_kornias():
    # track_edges (one labelling) against Kornia's loop of dilations, on a textured batch and on a
    # long weak spiral fed by one strong pixel; the batch's images never connect to each other.
    from kornia.filters import canny

    from imuedge.edges import track_edges

    images = torch.stack([textured_image(96, seed=seed)[0] for seed in range(3)])
    head = CannyEdgeHead()
    settings = (head.low_threshold, head.high_threshold, head.kernel_size, head.sigma)
    reference = canny(images, *settings, hysteresis=True, eps=head.eps)[1]
    assert torch.equal(head.binary(images), reference) and 0 < float(reference.mean()) < 0.5
    marked = torch.zeros(2, 1, 41, 41)
    for turn in range(0, 20, 4):  # concentric square rings of weak pixels, each joined to the next
        marked[0, 0, turn, turn : 41 - turn] = marked[0, 0, 40 - turn, turn : 41 - turn] = 0.5
        marked[0, 0, turn : 41 - turn, turn] = marked[0, 0, turn : 41 - turn, 40 - turn] = 0.5
        if turn < 16:
            marked[0, 0, 20, turn : turn + 5] = 0.5
    marked[0, 0, 30, 2] = 0.5  # a weak pixel alone, between two rings: dropped
    marked[1] = marked[0]
    marked[0, 0, 20, 20] = 1.0  # strong in the centre of image 0 only, joined to the innermost ring
    marked[0, 0, 17:20, 20] = 0.5
    tracked = track_edges(marked)
    low, high = marked > 0, marked >= 1
    strong = high.to(torch.uint8)
    previous = strong ^ 1
    while (previous != strong).any():  # Kornia's rule, step by step
        previous = strong
        padded = torch.nn.functional.pad(strong, (1, 1, 1, 1))
        rows = padded[..., 1:-1] | padded[..., :-2] | padded[..., 2:]
        strong = (rows[..., 1:-1, :] | rows[..., :-2, :] | rows[..., 2:, :]) & low
    assert torch.equal(tracked, strong.float()) and tracked[0].sum() > 300 and tracked[1].sum() == 0
    assert tracked[0, 0, 30, 2] == 0 and tracked[0, 0, 0, 0] == 1
