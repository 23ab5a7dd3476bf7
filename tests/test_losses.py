"""Losses of eqs. (12)–(14): hand-computed values for every mode, μ weighting, balancing, selection, bad input."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from imuedge.edges import CannyEdgeHead
from imuedge.losses import LOSS_MODES, DeblurLoss, EdgeLoss, ImageLoss, edge_bce, stage_weights, tolerant_edge_bce


class _ImageIsProbability(nn.Module):
    """A stub head: the estimate's pixel values are the predicted edge probabilities."""

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return image


def _t(values, dtype=torch.float64) -> torch.Tensor:
    return torch.tensor(values, dtype=dtype).view(1, 1, 1, -1)


def _bce(p: float, e: float) -> float:
    return -(e * math.log(p) + (1 - e) * math.log(1 - p))


GT = [1.0, 0.0, 0.5, 0.0]  # soft value 0.5 allowed
STAGES = [[0.6, 0.3, 0.5, 0.2], [0.7, 0.2, 0.4, 0.1], [0.9, 0.1, 0.6, 0.3]]  # f⁰, f¹, f²


def _stage_bce(index: int) -> float:
    return sum(_bce(p, e) for p, e in zip(STAGES[index], GT, strict=True)) / 4


def test_stage_weights_follow_eqs_12_and_14():
    assert stage_weights(5) == [0.0, 0.8, 0.8, 0.8, 1.0]
    assert stage_weights(5, mu=0.5, include_initial=True) == [0.5, 0.5, 0.5, 0.5, 1.0]
    assert stage_weights(3, mode="output") == [0.0, 0.0, 1.0]
    assert stage_weights(1) == [1.0]


def test_edge_bce_equals_hand_computed_values():
    p, e = _t(STAGES[0]), _t(GT)
    expected = _stage_bce(0)
    assert edge_bce(p, e).item() == pytest.approx(expected, rel=1e-12)
    assert edge_bce(p, e, reduction="sum").item() == pytest.approx(4 * expected, rel=1e-12)
    logits = torch.log(p / (1 - p))
    assert edge_bce(logits, e, from_logits=True).item() == pytest.approx(expected, rel=1e-12)


def test_balanced_edge_bce_weights_positives_by_the_negative_fraction():
    p, e = _t(STAGES[0]), _t(GT)
    beta = 1 - sum(GT) / 4  # 0.625
    hand = 0.0
    for pi, ei in zip(STAGES[0], GT, strict=True):
        hand += -(beta * ei * math.log(pi) + (1 - beta) * (1 - ei) * math.log(1 - pi))
    assert edge_bce(p, e, balance=True).item() == pytest.approx(hand / 4, rel=1e-12)
    # Per image: a second image with other ground truth gets its own β.
    p2, e2 = torch.cat((p, p)), torch.cat((e, _t([1.0, 1.0, 1.0, 0.0])))
    beta2 = 0.25
    hand2 = sum(
        -(beta2 * ei * math.log(pi) + (1 - beta2) * (1 - ei) * math.log(1 - pi))
        for pi, ei in zip(STAGES[0], [1.0, 1.0, 1.0, 0.0], strict=True)
    )
    assert edge_bce(p2, e2, balance=True).item() == pytest.approx((hand + hand2) / 8, rel=1e-12)


def test_image_loss_equals_hand_computed_values():
    sharp = torch.zeros(2, 1, 2, 3, dtype=torch.float64)
    estimates = [sharp + 3.0, sharp + 1.0, sharp + 0.5, sharp + 2.0]  # squared errors 9, 1, 0.25, 4
    assert ImageLoss()(estimates, sharp).item() == pytest.approx(0.8 * 1 + 0.8 * 0.25 + 4.0)
    assert ImageLoss(reduction="sum")(estimates, sharp).item() == pytest.approx(6 * (0.8 * 1.25 + 4.0))
    assert ImageLoss(include_initial=True)(estimates, sharp).item() == pytest.approx(0.8 * 10.25 + 4.0)
    assert ImageLoss(mu=0.0)(estimates, sharp).item() == pytest.approx(4.0)


def test_edge_loss_modes_equal_hand_computed_values():
    estimates, gt = [_t(s) for s in STAGES], _t(GT)
    head = _ImageIsProbability()
    assert EdgeLoss("output", head)(estimates, gt).item() == pytest.approx(_stage_bce(2), rel=1e-12)
    all_stages = 0.8 * _stage_bce(1) + _stage_bce(2)  # f⁰ has weight 0
    assert EdgeLoss("all", head)(estimates, gt).item() == pytest.approx(all_stages, rel=1e-12)
    with_initial = 0.8 * (_stage_bce(0) + _stage_bce(1)) + _stage_bce(2)
    assert EdgeLoss("all", head, include_initial=True)(estimates, gt).item() == pytest.approx(with_initial, rel=1e-12)
    assert EdgeLoss("all", head, mu=0.5)(estimates, gt).item() == pytest.approx(
        0.5 * _stage_bce(1) + _stage_bce(2), rel=1e-12
    )


def test_deblur_loss_selects_the_mode_by_name():
    sharp = torch.zeros(1, 1, 1, 4, dtype=torch.float64)
    estimates, gt = [_t(s) for s in STAGES], _t(GT)
    head = _ImageIsProbability()
    image_term = 0.8 * sum(v * v for v in STAGES[1]) / 4 + sum(v * v for v in STAGES[2]) / 4
    assert DeblurLoss("none")(estimates, sharp).item() == pytest.approx(image_term, rel=1e-12)
    assert DeblurLoss("output", head)(estimates, sharp, gt).item() == pytest.approx(_stage_bce(2), rel=1e-12)
    edge_all = 0.8 * _stage_bce(1) + _stage_bce(2)
    assert DeblurLoss("all", head)(estimates, sharp, gt).item() == pytest.approx(edge_all, rel=1e-12)
    combined = DeblurLoss("all", head, image_weight=2.0)(estimates, sharp, gt).item()
    assert combined == pytest.approx(edge_all + 2.0 * image_term, rel=1e-12)
    assert LOSS_MODES == ("none", "output", "all")


def test_edge_loss_with_the_canny_head_scores_its_logits():
    image = torch.rand(2, 1, 16, 16, dtype=torch.float64)
    gt = (torch.rand(2, 1, 16, 16, dtype=torch.float64) > 0.9).to(torch.float64)
    head = CannyEdgeHead()
    expected = edge_bce(head.logits(image), gt, from_logits=True)
    torch.testing.assert_close(EdgeLoss("output", head)([image], gt), expected)
    # Away from saturation the probability route agrees.
    torch.testing.assert_close(expected, edge_bce(head(image), gt), rtol=1e-6, atol=0)


def test_saturated_false_edge_still_gets_a_gradient_through_the_logits():
    # A strong step where the ground truth has no edge: p rounds to 1 in float32.
    image = torch.zeros(1, 1, 16, 16)
    image[..., 8:] = 1.0
    image.requires_grad_(True)
    head = CannyEdgeHead(temperature=0.02)
    assert head(image).max().item() == 1.0
    EdgeLoss("output", head)([image], torch.zeros(1, 1, 16, 16)).backward()
    assert image.grad.abs().max().item() > 1e-3


def test_balance_and_reduction_reach_the_edge_loss():
    estimates, gt = [_t(s) for s in STAGES], _t(GT)
    head = _ImageIsProbability()
    balanced = EdgeLoss("output", head, balance=True, reduction="sum")(estimates, gt)
    torch.testing.assert_close(balanced, edge_bce(estimates[-1], gt, balance=True, reduction="sum"))


def test_bad_input_names_the_argument():
    sharp = torch.zeros(1, 1, 4, 4)
    with pytest.raises(ValueError, match=r"^mode must be one of \['none', 'output', 'all'\], got 'edges'"):
        DeblurLoss("edges")
    with pytest.raises(ValueError, match=r"^mode must be one of \['output', 'all'\]"):
        EdgeLoss("none")
    with pytest.raises(ValueError, match="^edges must be given"):
        DeblurLoss("all")([sharp], sharp)
    with pytest.raises(TypeError, match="^estimates must be a non-empty list"):
        ImageLoss()(sharp, sharp)
    with pytest.raises(TypeError, match="^estimates must be a non-empty list"):
        ImageLoss()([], sharp)
    with pytest.raises(ValueError, match=r"^estimates\[1\] must have the batch and image size"):
        ImageLoss()([sharp, torch.zeros(1, 1, 4, 5)], sharp)
    with pytest.raises(TypeError, match=r"^estimates\[0\] has dtype"):
        ImageLoss()([sharp.double()], sharp)
    with pytest.raises(ValueError, match="^sharp must have shape"):
        ImageLoss()([sharp], torch.zeros(1, 3, 4, 4))
    with pytest.raises(ValueError, match="^mu must be a finite number >= 0"):
        ImageLoss(mu=-0.1)
    with pytest.raises(ValueError, match="^reduction must be one of"):
        EdgeLoss(reduction="none")
    with pytest.raises(ValueError, match="^target must have shape"):
        edge_bce(sharp, torch.zeros(1, 1, 4, 3))
    with pytest.raises(ValueError, match="^image_weight must be a number >= 0"):
        DeblurLoss("all", image_weight=-1.0)


def test_gradient_edge_loss_reaches_a_missing_edge_and_the_nms_loss_cannot():
    # Issue 11: the ground truth has a vertical edge at column 10 where the estimate, a smooth
    # quadratic ramp whose gradient grows to the right, has none: non-maximum suppression removes
    # every pixel but the last columns. The unsuppressed-magnitude loss has a gradient at the
    # missing edge; the NMS one is exactly zero there (Kornia's hard ridge mask): it cannot create it.
    columns = torch.arange(32, dtype=torch.float32)
    estimate = (0.3 * (columns / 31) ** 2).repeat(1, 1, 32, 1)
    truth = torch.zeros(1, 1, 32, 32)
    truth[..., 10] = 1.0
    gradients = {}
    for soft in ("gradient", "nms"):
        image = estimate.clone().requires_grad_(True)
        loss = EdgeLoss("output", CannyEdgeHead(soft=soft), balance=True, tolerance=1)
        loss([image], truth).backward()
        gradients[soft] = image.grad[0, 0]
    rows = slice(8, 24)  # away from the top and bottom borders
    assert gradients["gradient"][rows, 9:12].abs().min() > 0
    assert gradients["nms"][rows, 9:12].abs().max() == 0


def test_tolerant_bce_matches_hand_computed_terms():
    # One edge pixel (target 0.5) at the centre of a 9 × 9 image, tolerance 2: its positive term
    # takes the largest logit of the 5 × 5 window, the rest of the window is ignored, and every
    # pixel outside is a negative of weight 1 − 0.5 ... (band = 0.5 inside, 0 outside).
    truth = torch.zeros(1, 1, 9, 9)
    truth[0, 0, 4, 4] = 0.5
    logits = torch.randn(1, 1, 9, 9, generator=torch.Generator().manual_seed(0))
    band = torch.zeros(9, 9, dtype=torch.bool)
    band[2:7, 2:7] = True
    positive = -0.5 * F.logsigmoid(logits[0, 0, 2:7, 2:7].max())
    negative_inside = -(0.5 * F.logsigmoid(-logits[0, 0][band])).sum()  # weight 1 − 0.5 in the band
    negative_outside = -F.logsigmoid(-logits[0, 0][~band]).sum()
    expected = (positive + negative_inside + negative_outside) / 81
    got = tolerant_edge_bce(logits, truth, tolerance=2, balance=False)
    torch.testing.assert_close(got, expected)
    head = CannyEdgeHead(soft="gradient")
    image = torch.rand(1, 1, 9, 9)
    torch.testing.assert_close(
        EdgeLoss("output", head, tolerance=2)([image], truth),
        tolerant_edge_bce(head.logits(image), truth, 2, balance=False),
    )
    with pytest.raises(ValueError, match="tolerance"):
        EdgeLoss("output", head, tolerance=-1)
    with pytest.raises(TypeError, match="logits"):
        EdgeLoss("output", nn.Sigmoid(), tolerance=1)([image], truth)


def test_balanced_gradient_loss_prefers_the_sharp_edge_to_the_blurred_one_and_to_no_edge():
    # What the edge loss is for: with the target widened by the benchmark's tolerance and classes
    # balanced, a sharp step scores better than its blurred version, which beats a flat image.
    from kornia.filters import gaussian_blur2d

    sharp = torch.zeros(1, 1, 32, 32)
    sharp[..., 16:] = 0.6
    truth = torch.zeros(1, 1, 32, 32)
    truth[..., 15] = 1.0
    loss = EdgeLoss("output", CannyEdgeHead(soft="gradient"), balance=True, tolerance=2)
    values = [
        loss([image], truth).item()
        for image in (sharp, gaussian_blur2d(sharp, (15, 15), (3.0, 3.0)), torch.full_like(sharp, 0.3))
    ]
    assert values[0] < values[1] < values[2]
