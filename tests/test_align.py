"""Alignment of a deblurred image to the sharp one: known shifts are recovered and applied."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import textured_image
from scipy import ndimage

from imuedge.metrics import Alignment, align_images, apply_alignment, crop_border


def _blobs(shape=(120, 160), offset=(0.0, 0.0), seed=0) -> np.ndarray:
    """A smooth analytic image sampled at ``(y - dy, x - dx)``: an exact sub-pixel shift of the scene."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    yy -= offset[0]
    xx -= offset[1]
    image = np.zeros(shape)
    for _ in range(40):
        cy, cx = rng.uniform(0, shape[0]), rng.uniform(0, shape[1])
        sigma, amplitude = rng.uniform(2.0, 6.0), rng.uniform(-1.0, 1.0)
        image += amplitude * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * sigma**2))
    return image


@pytest.mark.parametrize("true", [(3, -2), (0, 0), (-5, 4), (1, 7)])
def test_integer_shifts_are_recovered_exactly(true):
    reference = textured_image(128, seed=1).numpy()[0, 0].astype(np.float64)
    estimate = np.roll(reference, (-true[0], -true[1]), axis=(0, 1))  # content moved by -true
    aligned, ref_crop, alignment = align_images(estimate, reference, max_shift=8, subpixel=False, border=10)
    assert alignment.shift == (float(true[0]), float(true[1]))
    assert alignment.integer_shift == true
    assert alignment.crop == 10 and alignment.correlation == pytest.approx(1.0)
    np.testing.assert_array_equal(aligned, ref_crop)  # an integer shift moves pixels unchanged
    assert aligned.shape == (108, 108)


@pytest.mark.parametrize("true", [(1.3, -0.6), (-2.75, 3.25), (0.4, 0.1)])
def test_subpixel_shifts_are_recovered(true):
    reference = _blobs()
    estimate = _blobs(offset=(-true[0], -true[1]))  # the scene moved by -true: align by +true
    _, _, alignment = align_images(estimate, reference, max_shift=5, precision=1 / 32, border=6)
    assert alignment.shift == pytest.approx(true, abs=0.05)
    assert alignment.integer_shift == (round(true[0]), round(true[1]))
    assert alignment.correlation > 0.999
    # Without refinement the answer is the nearest integer shift.
    _, _, coarse = align_images(estimate, reference, max_shift=5, subpixel=False, border=6)
    assert coarse.shift == (round(true[0]), round(true[1]))


def test_the_shift_is_applied_to_the_edge_map_and_recorded():
    reference = textured_image(96, seed=2).numpy()[0, 0].astype(np.float64)
    edges = np.zeros_like(reference)
    edges[40, 20:70] = 1.0
    estimate = ndimage.shift(reference, (-2, 3), order=0, mode="nearest")
    moved_edges = ndimage.shift(edges, (-2, 3), order=0)
    _, ref_crop, alignment = align_images(estimate, reference, max_shift=4, subpixel=False, border=5)
    assert alignment.shift == (2.0, -3.0)
    back = apply_alignment(moved_edges, alignment, order=0)
    np.testing.assert_array_equal(back, crop_border(edges, 5))
    assert back.shape == ref_crop.shape
    record = alignment.as_dict()
    assert record["shift"] == (2.0, -3.0) and record["crop"] == 5 and record["max_shift"] == 4
    # A bool edge map keeps its type.
    assert apply_alignment(moved_edges > 0, alignment).dtype == np.bool_


def test_the_crop_always_covers_the_shift():
    reference = _blobs()
    estimate = _blobs(offset=(-4.5, 0.0))
    _, _, alignment = align_images(estimate, reference, max_shift=6, border=2)
    assert alignment.crop >= 5 and alignment.crop >= np.ceil(abs(alignment.shift[0]))


def test_colour_images_and_intensity_scale():
    reference = np.stack([_blobs(seed=3), _blobs(seed=4), _blobs(seed=5)], axis=2)
    reference -= reference.min()
    estimate = 0.5 * np.roll(reference, (1, -2), axis=(0, 1))
    aligned, ref_crop, alignment = align_images(
        estimate, reference, max_shift=3, subpixel=False, border=4, scale_intensity=True
    )
    assert alignment.shift == (-1.0, 2.0)
    assert alignment.scale == pytest.approx(2.0, rel=1e-3)
    assert aligned.shape == ref_crop.shape == (112, 152, 3)
    np.testing.assert_allclose(aligned, ref_crop, rtol=1e-3, atol=1e-6)


def test_bad_arguments_are_named():
    image = _blobs()
    with pytest.raises(ValueError, match="estimate"):
        align_images(image[:-1], image)
    with pytest.raises(ValueError, match="max_shift"):
        align_images(image, image, max_shift=-1)
    with pytest.raises(ValueError, match="max_shift"):
        align_images(image, image, max_shift=70)
    with pytest.raises(ValueError, match="border"):
        align_images(image, image, border=-2)
    with pytest.raises(ValueError, match="crop"):
        crop_border(image, 80)
    with pytest.raises(ValueError, match="order"):
        apply_alignment(image, Alignment((0.0, 0.0), (0, 0), 1.0, 0), order=7)


def test_fft_shift_search_equals_the_direct_ncc_at_every_shift():
    from imuedge.metrics.align import _ncc_all_shifts, ncc

    rng = np.random.default_rng(3)
    image, target = rng.random((60, 80)), rng.random((60 - 14, 80 - 14))
    scores = _ncc_all_shifts(image, target, margin=7, max_shift=5)
    for dy in range(-5, 6):
        for dx in range(-5, 6):
            window = image[7 - dy : 60 - 7 - dy, 7 - dx : 80 - 7 - dx]
            assert scores[dy + 5, dx + 5] == pytest.approx(ncc(window, target), abs=1e-12)
