"""Reading a score curve over a grid of candidates: the best one, an interval, and whether it means anything.

Shared by every search over a grid of candidate values scored tile by tile: the clock delay of
one image (:mod:`imuedge.delay`) and the camera–IMU time offset of a burst of real frames
(:mod:`imuedge.real.time_offset`).

Paired reading. Each tile scores every candidate it can (``valid``); a candidate ``d`` is as good as
the best ``b`` when the mean over the tiles scored at both of ``score(b) − score(d)`` is within
``z`` standard errors of that paired difference. The interval is the span of those candidates. The
optimum is **not observable** when they reach the first or last candidate (a flat curve or a
peak at the edge of the search) or span more than ``max_interval`` of the grid.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class CurveReading:
    """What a score curve over a grid of candidates says (see :func:`read_score_curve`).

    ``best``, ``first`` and ``last`` are candidate indices: the best one and the outermost ones
    as good as it; ``reason`` is "" when the optimum is observable.
    """

    best: int
    first: int
    last: int
    reason: str

    @property
    def observable(self) -> bool:
        return not self.reason


def read_score_curve(
    tile_scores: np.ndarray, valid: np.ndarray, z: float = 2.0, max_interval: float = 0.5, resolution: float = 0.0
) -> CurveReading:
    """The best candidate of per-tile scores ``(tiles, D)`` and whether it is observable (module docstring).

    Args:
        tile_scores: ``(tiles, D)`` scores, higher is better (values where not ``valid`` are ignored).
        valid: ``(D,)`` candidates scored by every tile, or ``(tiles, D)`` which tile scored which
            candidate (tiles of frames that leave the IMU log at some candidates). The mean curve
            averages the tiles scored at each candidate; with a per-tile mask, centre each tile's
            scores first (the paired differences do not depend on it).
        z: standard errors of the paired difference within which a candidate is as good as the best.
        max_interval: largest share of the grid an observable interval may span.
        resolution: mean score differences up to this count as ties whatever their standard error
            (kernels computed on a time grid differ by rounding even when the motion makes every
            candidate alike).
    """
    tile_scores = np.asarray(tile_scores, dtype=np.float64)
    scored = np.broadcast_to(np.asarray(valid, dtype=bool), tile_scores.shape)
    candidates = scored.any(0)
    if not candidates.any():
        raise ValueError("read_score_curve needs at least one valid candidate")
    scores = np.where(scored, tile_scores, 0.0)
    counts = scored.sum(0)
    mean = np.where(candidates, scores.sum(0) / np.maximum(counts, 1), -np.inf)
    best = int(np.argmax(mean))
    paired = scored & scored[:, best : best + 1]  # tiles scored at both d and the best
    pairs = paired.sum(0)
    difference = np.where(paired, scores[:, best : best + 1] - scores, 0.0)  # (tiles, D)
    mean_difference = difference.sum(0) / np.maximum(pairs, 1)
    squares = np.where(paired, (difference - mean_difference) ** 2, 0.0).sum(0)
    standard_error = np.sqrt(squares / np.maximum(pairs - 1, 1) / np.maximum(pairs, 1))
    scale = max(float(np.abs(scores[scored]).max()), 1e-12)
    tie = max(1e-9 * scale, resolution)
    members = np.flatnonzero(candidates & (pairs > 0) & (mean_difference <= z * standard_error + tie))
    first, last = int(members.min()), int(members.max())
    valid_index = np.flatnonzero(candidates)
    reason = ""
    if first <= valid_index[0] or last >= valid_index[-1]:
        reason = "the candidates as good as the best reach an end of the search (flat curve or edge peak)"
    elif last - first > max_interval * (candidates.size - 1):
        reason = f"the candidates as good as the best span more than {max_interval:.0%} of the search"
    return CurveReading(best, first, last, reason)


def parabola_peak(offsets: np.ndarray, scores: np.ndarray) -> float:
    """The vertex of the parabola through the best score and its two neighbours (evenly spaced ``offsets``).

    The best grid point itself when it lies on the edge of the grid, a neighbour's score is not
    finite, or the three points do not bend down.
    """
    best = int(np.argmax(scores))
    if best == 0 or best == len(scores) - 1:
        return float(offsets[best])
    x, y = offsets[best - 1 : best + 2], scores[best - 1 : best + 2]
    denominator = y[0] - 2 * y[1] + y[2]
    if not np.isfinite(y).all() or denominator >= 0:  # a neighbour that was not scored (-inf) bends nothing
        return float(x[1])
    step = x[1] - x[0]
    return float(x[1] + 0.5 * step * (y[0] - y[2]) / denominator)
