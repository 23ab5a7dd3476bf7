"""Echoes of edges in a frame (imuedge.real.echoes): blur, ghost copies and ringing score above the sharp image."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from imuedge import kernel_blur
from imuedge.data.deadleaves import dead_leaves
from imuedge.methods import make_restorer
from imuedge.real.echoes import echo_score, tile_echoes


def _scene(size: int = 128, seed: int = 0) -> torch.Tensor:
    return torch.from_numpy(dead_leaves(size, np.random.default_rng(seed))[0]).double()[None, None]


def _line_kernel(length: int, size: int = 31) -> torch.Tensor:
    kernel = torch.zeros(1, 1, size, size, dtype=torch.float64)
    kernel[..., size // 2, size // 2 - length // 2 : size // 2 - length // 2 + length] = 1.0 / length
    return kernel


def test_the_sharp_scene_scores_below_its_blur_and_its_ghost():
    sharp = _scene()
    blurred = kernel_blur(sharp, _line_kernel(15), border_type="reflect")
    ghost = 0.6 * sharp + 0.4 * torch.roll(sharp, 9, dims=-1)  # a second contour 9 px away
    scores = [float(echo_score(image, 16)) for image in (sharp, blurred, ghost)]
    assert scores[0] < min(scores[1:]), scores


def test_the_default_method_echoes_least_with_the_kernel_of_the_blur():
    # A 15-px blur deconvolved (hyper-Laplacian) with kernels of 9, 15 and 23 px: too short leaves
    # the blur's copies, too long adds reversed ones; the true length scores lowest.
    sharp = _scene(160, seed=5)
    blurred = kernel_blur(sharp, _line_kernel(15), border_type="reflect")
    blurred = blurred + 0.002 * torch.randn(
        blurred.shape, generator=torch.Generator().manual_seed(0), dtype=torch.float64
    )
    restore = make_restorer("hl", {})
    scores = {n: float(echo_score(restore(blurred.float(), _line_kernel(n).float()).double(), 16)) for n in (9, 15, 23)}
    assert scores[15] < min(scores[9], scores[23]), scores


def test_a_longer_blur_echoes_more_and_the_score_ignores_brightness_and_contrast():
    sharp = _scene(seed=1)
    lengths = [
        float(echo_score(kernel_blur(sharp, _line_kernel(n), border_type="reflect"), 16)) for n in (1, 5, 11, 21)
    ]
    assert lengths == sorted(lengths) and lengths[0] < lengths[-1]
    torch.testing.assert_close(echo_score(3.0 * sharp + 0.2, 16), echo_score(sharp, 16))


def test_a_ghost_is_seen_at_the_distance_it_sits_only_within_reach():
    # A copy 6 px away counts once the reach passes 6 px; below it, ghost and sharp look alike.
    sharp = _scene(seed=2)
    ghost = 0.6 * sharp + 0.4 * torch.roll(sharp, 6, dims=-2)
    near = echo_score(ghost, 5) - echo_score(sharp, 5)
    far = echo_score(ghost, 10) - echo_score(sharp, 10)
    assert float(far) > 3 * abs(float(near))


def test_tiles_are_scored_apart_and_paired():
    frame = torch.cat((_scene(96, 3), kernel_blur(_scene(96, 4), _line_kernel(15), border_type="reflect")), dim=-1)
    left, right = tile_echoes(frame, 12, grid=(1, 2), tile_size=96).tolist()
    assert right > left  # the blurred half echoes more


@pytest.mark.parametrize(
    ("images", "reach", "message"),
    [
        (torch.rand(1, 3, 32, 32), 8, "grey"),
        (torch.rand(1, 1, 32, 32), 3, "reach"),
        (torch.full((1, 1, 32, 32), float("nan")), 8, "images"),
    ],
)
def test_bad_input_is_named(images, reach, message):
    with pytest.raises((ValueError, TypeError), match=message):
        echo_score(images, reach)
