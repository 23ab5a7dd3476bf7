"""Reading a score curve over candidates (imuedge.score_curve): the paired interval and its masks."""

from __future__ import annotations

import numpy as np
import pytest

from imuedge.score_curve import parabola_peak, read_score_curve


def _peaked(tiles: int = 12, candidates: int = 21, peak: int = 8, noise: float = 0.02, seed: int = 0):
    # Every tile sees the same peaked curve plus its own offset and noise.
    rng = np.random.default_rng(seed)
    grid = np.arange(candidates)
    curve = -0.01 * (grid - peak) ** 2
    return curve + rng.normal(0, 1, (tiles, 1)) + noise * rng.standard_normal((tiles, candidates))


def test_a_sharp_peak_is_observable_and_its_interval_holds_it():
    reading = read_score_curve(_peaked(), np.ones(21, bool))
    assert reading.observable and reading.best == 8
    assert reading.first <= 8 <= reading.last and reading.last - reading.first <= 6


def test_a_flat_curve_and_an_edge_peak_are_not_observable():
    flat = np.random.default_rng(1).normal(0, 1, (12, 1)) + 1e-4 * np.random.default_rng(2).random((12, 21))
    reading = read_score_curve(flat, np.ones(21, bool), resolution=1e-3)
    assert not reading.observable and (reading.first, reading.last) == (0, 20)
    edge = read_score_curve(_peaked(peak=20), np.ones(21, bool))
    assert not edge.observable and edge.best == 20 and "end of the search" in edge.reason


def test_a_per_tile_mask_broadcast_from_the_candidates_reads_the_same():
    scores, valid = _peaked(), np.ones(21, bool)
    valid[:2] = False
    assert read_score_curve(scores, valid) == read_score_curve(scores, np.tile(valid, (12, 1)))


def test_tiles_missing_at_some_candidates_are_compared_only_where_scored():
    # Half the tiles are not scored above candidate 14 (a frame that leaves the log): with each
    # tile centred, the peak and its interval stay where the full curve puts them.
    scores = _peaked()
    mask = np.ones(scores.shape, bool)
    mask[6:, 15:] = False
    centred = np.where(mask, scores - np.where(mask, scores, 0).sum(1, keepdims=True) / mask.sum(1, keepdims=True), 0)
    full = read_score_curve(scores, np.ones(21, bool))
    partial = read_score_curve(centred, mask)
    assert partial.best == full.best and abs(partial.first - full.first) <= 1 and abs(partial.last - full.last) <= 1
    with pytest.raises(ValueError, match="at least one valid candidate"):
        read_score_curve(scores, np.zeros(21, bool))


def test_parabola_vertex_and_its_guards():
    offsets = np.arange(4.0)
    assert parabola_peak(offsets, np.array([0.0, 1.5, 2.0, 1.0])) == pytest.approx(2.0 + 0.5 * 0.5 / -1.5)
    assert parabola_peak(offsets, np.array([0.0, -np.inf, 2.0, 1.0])) == 2.0
    assert parabola_peak(offsets, np.array([3.0, 1.0, 2.0, 1.0])) == 0.0  # best on the edge
