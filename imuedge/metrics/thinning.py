"""Boundary maps: MATLAB ``bwmorph(bw, 'thin', inf)`` and the benchmark's ``seg2bdry``.

The benchmark thins every thresholded machine map before matching. MATLAB's ``thin`` is the
two-subiteration parallel algorithm of Guo & Hall (1989) as stated by Lam, Lee & Suen (1992): a
pixel ``p`` with neighbours ``x1 … x8`` (``x1`` east, then counter-clockwise) is deleted when

* G1: ``X_H(p) = 1``, the number of 4-runs ``x_{2i-1} = 0 and (x_{2i} or x_{2i+1})``, i = 1…4;
* G2: ``2 ≤ min(n1, n2) ≤ 3`` with ``n1 = Σ x_{2k-1} ∨ x_{2k}``, ``n2 = Σ x_{2k} ∨ x_{2k+1}``;
* G3 (first subiteration) ``(x2 ∨ x3 ∨ ¬x8) ∧ x1 = 0``, or G3' (second) ``(x6 ∨ x7 ∨ ¬x4) ∧ x5 = 0``;

repeated until nothing changes. This equals ``skimage.morphology.thin`` (checked by the tests,
which also rebuild the BSDS ground truth ``Boundaries = thin(seg2bdry(Segmentation))``). The fast
path here re-examines only the neighbours of pixels deleted in the last two subiterations, which
gives the same result because a pixel's verdict depends on its 3 × 3 neighbourhood alone.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - exercised only on installs without numba
    numba = None

# Neighbour k (x1 … x8) of the code's bit k-1, as (dy, dx): east, then counter-clockwise.
_NEIGHBOURS = ((0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1))


@lru_cache(maxsize=2)
def thinning_lut(subiteration: int) -> np.ndarray:
    """Deletion table of one subiteration (1 or 2), indexed by the 8-neighbour code.

    Returns:
        ``(256,)`` bool array; bit ``k-1`` of the index is neighbour ``x_k``.
    """
    if subiteration not in (1, 2):
        raise ValueError(f"subiteration must be 1 or 2, got {subiteration}")
    table = np.zeros(256, dtype=bool)
    for code in range(256):
        x = [None] + [(code >> k) & 1 for k in range(8)] + [code & 1]  # x[1..8], x[9] = x[1]
        runs = sum(1 for i in range(1, 5) if x[2 * i - 1] == 0 and (x[2 * i] or x[2 * i + 1]))
        n1 = sum(x[2 * k - 1] | x[2 * k] for k in range(1, 5))
        n2 = sum(x[2 * k] | x[2 * k + 1] for k in range(1, 5))
        if subiteration == 1:
            g3 = ((x[2] | x[3] | (1 - x[8])) & x[1]) == 0
        else:
            g3 = ((x[6] | x[7] | (1 - x[4])) & x[5]) == 0
        table[code] = runs == 1 and 2 <= min(n1, n2) <= 3 and g3
    table.setflags(write=False)
    return table


def _thin_flat(padded, width, lut1, lut2):
    """Thin a zero-padded flat uint8 image in place (row stride ``width``); see the module docstring."""
    n = padded.shape[0]
    offsets = np.empty(8, dtype=np.int64)
    offsets[0] = 1
    offsets[1] = -width + 1
    offsets[2] = -width
    offsets[3] = -width - 1
    offsets[4] = -1
    offsets[5] = width - 1
    offsets[6] = width
    offsets[7] = width + 1
    candidates = np.flatnonzero(padded)
    n_cand = candidates.shape[0]
    deleted = np.empty(max(n_cand, 1), dtype=np.int64)
    previous = np.empty(max(n_cand, 1), dtype=np.int64)
    n_prev = 0
    mark = np.zeros(n, dtype=np.uint8)
    step = 0
    quiet = 0  # consecutive subiterations without a deletion
    full_passes = 2  # the first two subiterations look at every pixel
    while quiet < 2:
        lut = lut1 if step % 2 == 0 else lut2
        n_del = 0
        for a in range(n_cand):
            p = candidates[a]
            if padded[p] == 0:
                continue
            code = 0
            for k in range(8):
                if padded[p + offsets[k]] != 0:
                    code |= 1 << k
            if lut[code]:
                deleted[n_del] = p
                n_del += 1
        for a in range(n_del):  # parallel subiteration: delete after all verdicts
            padded[deleted[a]] = 0
        quiet = quiet + 1 if n_del == 0 else 0
        step += 1
        # Next candidates: foreground neighbours of the pixels deleted in this and the last step.
        if full_passes > 1:
            full_passes -= 1
        else:
            n_cand = 0
            for src in range(2):
                count = n_del if src == 0 else n_prev
                for a in range(count):
                    p = deleted[a] if src == 0 else previous[a]
                    for k in range(8):
                        q = p + offsets[k]
                        if padded[q] != 0 and mark[q] == 0:
                            mark[q] = 1
                            candidates[n_cand] = q
                            n_cand += 1
            for a in range(n_cand):
                mark[candidates[a]] = 0
        for a in range(n_del):
            previous[a] = deleted[a]
        n_prev = n_del


if numba is not None:
    _thin_flat = numba.njit(cache=True, nogil=True)(_thin_flat)


def bwmorph_thin(image: np.ndarray, backend: str = "auto") -> np.ndarray:
    """MATLAB ``bwmorph(image, 'thin', inf)``: thin the non-zero pixels to 8-connected lines.

    Args:
        image: ``(H, W)`` array; non-zero is foreground.
        backend: ``"auto"`` (numba when it imports), ``"numba"`` or ``"skimage"``
            (:func:`skimage.morphology.thin`, the same result, slower).

    Returns:
        ``(H, W)`` bool array.

    Examples:
        >>> import numpy as np
        >>> square = np.zeros((7, 7), bool); square[1:6, 1:6] = True
        >>> int(bwmorph_thin(square).sum())
        1
    """
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(f"image must be a 2-D map, got shape {image.shape}")
    if backend not in ("auto", "numba", "skimage"):
        raise ValueError(f"backend must be one of ['auto', 'numba', 'skimage'], got {backend!r}")
    if backend == "numba" and numba is None:
        raise ImportError("backend 'numba' needs the numba package; install it or use backend='skimage'")
    if backend == "skimage" or (backend == "auto" and numba is None):
        from skimage.morphology import thin

        return thin(image != 0)
    height, width = image.shape
    padded = np.zeros((height + 2, width + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = image != 0
    flat = padded.reshape(-1)
    _thin_flat(flat, width + 2, thinning_lut(1), thinning_lut(2))
    return padded[1:-1, 1:-1].astype(bool)


def seg_to_boundaries(seg: np.ndarray) -> np.ndarray:
    """The benchmark's ``seg2bdry(seg, 'imageSize')``: boundaries of a label image at image size.

    A pixel is on the boundary when its label differs from the one below or to the right, looking
    at the 2 × 2 block it starts; the last row only looks right, the last column only down, and
    the bottom-right pixel is never a boundary (as the original's border copies give).

    Args:
        seg: ``(H, W)`` integer label image.

    Returns:
        ``(H, W)`` bool array (not thinned; BSDS ``Boundaries`` are ``bwmorph_thin`` of it).
    """
    seg = np.asarray(seg)
    if seg.ndim != 2:
        raise ValueError(f"seg must be a 2-D label image, got shape {seg.shape}")
    down = np.zeros(seg.shape, dtype=bool)  # seg(i, j) ≠ seg(i+1, j)
    down[:-1, :] = seg[:-1, :] != seg[1:, :]
    right = np.zeros(seg.shape, dtype=bool)  # seg(i, j) ≠ seg(i, j+1)
    right[:, :-1] = seg[:, :-1] != seg[:, 1:]
    out = np.zeros(seg.shape, dtype=bool)
    out[:-1, :-1] = right[:-1, :-1] | right[1:, :-1] | down[:-1, :-1] | down[:-1, 1:]
    out[-1, :-1] = right[-1, :-1]
    out[:-1, -1] = down[:-1, -1]
    return out
