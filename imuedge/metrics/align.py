"""Alignment of a deblurred image to the sharp one before scoring, as deblurring benchmarks do.

A deconvolution result can come out shifted against the sharp image (the kernel's centre is a
convention). Köhler et al. (2012) register with the integer cross-correlation peak; Levin et al.
(2009) search shifts of -5 … 5 px in 0.25 px steps. :func:`align_images` does both: an integer
search maximising the normalised cross-correlation (NCC) of the grey images, then an optional
sub-pixel refinement (a 3 × 3 search whose step halves down to ``precision``, cubic-spline shifts).
The same shift is then applied to the edge map (:func:`apply_alignment`) and a border is cut from
both (:func:`crop_border`), so shifted-in pixels never reach the benchmark. The shift, the crop and
the correlation are recorded in the returned :class:`Alignment`.

Shift convention: ``shift = (dy, dx)`` is applied to the estimate, ``aligned(y, x) = estimate(y - dy,
x - dx)`` (:func:`scipy.ndimage.shift`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class Alignment:
    """The recorded alignment of one estimate to its reference.

    Attributes:
        shift: ``(dy, dx)`` in pixels applied to the estimate.
        integer_shift: the best integer shift before refinement.
        correlation: NCC of the aligned estimate and the reference on the compared region.
        crop: pixels cut from every side by :func:`crop_border` / :func:`apply_alignment`.
        scale: intensity factor applied to the estimate (1.0 unless ``scale_intensity``).
        max_shift: the search radius used.
        subpixel: whether the shift was refined below one pixel.
    """

    shift: tuple[float, float]
    integer_shift: tuple[int, int]
    correlation: float
    crop: int
    scale: float = 1.0
    max_shift: int = 0
    subpixel: bool = True

    def as_dict(self) -> dict:
        """Plain-Python form, for a results file."""
        return asdict(self)


def _grey(image: np.ndarray, name: str) -> np.ndarray:
    image = np.asarray(image, dtype=np.float64)
    if image.ndim == 3:
        image = image.mean(axis=2)  # Köhler registers mean(x, 3)
    if image.ndim != 2:
        raise ValueError(f"{name} must be (H, W) or (H, W, C), got shape {image.shape}")
    if not np.isfinite(image).all():
        raise ValueError(f"{name} must be finite")
    return image


def ncc(a: np.ndarray, b: np.ndarray) -> float:
    """Normalised cross-correlation of two arrays of the same shape, in [-1, 1]; 0 when one is constant."""
    a = a - a.mean()
    b = b - b.mean()
    denom = math.sqrt(float((a * a).sum()) * float((b * b).sum()))
    return float((a * b).sum() / denom) if denom > 0 else 0.0


def _ncc_all_shifts(image: np.ndarray, target: np.ndarray, margin: int, max_shift: int) -> np.ndarray:
    """NCC of ``target`` with every window ``image[margin - dy :, margin - dx :]`` of its size.

    Returns ``(2 max_shift + 1, 2 max_shift + 1)`` scores indexed by ``(dy + max_shift, dx + max_shift)``:
    the same values as :func:`ncc` per shift, from one FFT correlation and box sums, instead of
    ``(2 max_shift + 1)²`` full passes.
    """
    # Imported here: scipy.signal takes 0.7 s to import, and most importers of this module only need ncc.
    from scipy.signal import fftconvolve

    h, w = target.shape
    n = h * w
    t = target - target.mean()
    cross = fftconvolve(image, t[::-1, ::-1], mode="valid")  # Σ window · (t - mean t)

    def box(values: np.ndarray) -> np.ndarray:
        c = np.pad(values.cumsum(0).cumsum(1), ((1, 0), (1, 0)))
        return c[h:, w:] - c[:-h, w:] - c[h:, :-w] + c[:-h, :-w]

    window_sum, window_sq = box(image), box(image * image)
    variance = np.maximum(window_sq - window_sum**2 / n, 0.0) * float((t * t).sum())
    scores = np.where(variance > 0, cross / np.sqrt(np.where(variance > 0, variance, 1.0)), 0.0)
    # scores[a, b] is the window at offset (a, b) = (margin - dy, margin - dx).
    offsets = margin - np.arange(-max_shift, max_shift + 1)
    return scores[np.ix_(offsets, offsets)]


def crop_border(image: np.ndarray, crop: int) -> np.ndarray:
    """Cut ``crop`` pixels from every side of the first two axes of ``(H, W[, C])``."""
    if isinstance(crop, bool) or not isinstance(crop, int | np.integer) or crop < 0:
        raise ValueError(f"crop must be a non-negative int, got {crop!r}")
    image = np.asarray(image)
    if crop == 0:
        return image
    if 2 * crop >= min(image.shape[:2]):
        raise ValueError(f"crop {crop} leaves nothing of an image of shape {image.shape}")
    return image[crop:-crop, crop:-crop]


def shift_image(image: np.ndarray, shift: tuple[float, float], order: int = 3) -> np.ndarray:
    """Shift the first two axes of ``(H, W[, C])`` by ``(dy, dx)``; integer shifts move pixels exactly.

    Pixels shifted in from outside repeat the nearest edge pixel; cut them with :func:`crop_border`.
    """
    image = np.asarray(image)
    dy, dx = float(shift[0]), float(shift[1])
    full = (dy, dx) + (0.0,) * (image.ndim - 2)
    if dy.is_integer() and dx.is_integer():
        order = 0  # no interpolation needed: the values move unchanged
    if image.dtype == np.bool_:
        if order == 0:
            return ndimage.shift(image.astype(np.uint8), full, order=0, mode="nearest") > 0
        image = image.astype(np.float64)
    out_dtype = image.dtype if order == 0 else np.result_type(image.dtype, np.float32)
    return ndimage.shift(image.astype(out_dtype, copy=False), full, order=order, mode="nearest")


def align_images(
    estimate: np.ndarray,
    reference: np.ndarray,
    max_shift: int = 10,
    subpixel: bool = True,
    precision: float = 1 / 16,
    border: int = 15,
    scale_intensity: bool = False,
) -> tuple[np.ndarray, np.ndarray, Alignment]:
    """Align ``estimate`` to ``reference`` by the shift of largest NCC and cut a border from both.

    Args:
        estimate: ``(H, W)`` or ``(H, W, C)`` deblurred image.
        reference: the sharp image, same shape.
        max_shift: integer search radius in pixels (shifts ``-max_shift … max_shift`` per axis).
        subpixel: refine the integer peak down to ``precision`` pixels.
        precision: final step of the sub-pixel search.
        border: pixels to cut from every side; raised to ``ceil(max |shift|)`` when smaller, so
            no shifted-in pixel survives.
        scale_intensity: also scale the aligned estimate ``z`` by ``Σ x·z / Σ z²`` over the kept
            region (Köhler's least-squares gain; he fits it before the shift).

    Returns:
        ``(aligned estimate, reference, alignment)``: both images cropped to
        ``(H - 2·crop, W - 2·crop[, C])``, and the :class:`Alignment` that produced them.
    """
    est = np.asarray(estimate, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    if est.shape != ref.shape:
        raise ValueError(f"estimate has shape {est.shape} but reference has {ref.shape}")
    if isinstance(max_shift, bool) or not isinstance(max_shift, int | np.integer) or max_shift < 0:
        raise ValueError(f"max_shift must be a non-negative int, got {max_shift!r}")
    if not precision > 0:
        raise ValueError(f"precision must be > 0, got {precision!r}")
    if isinstance(border, bool) or not isinstance(border, int | np.integer) or border < 0:
        raise ValueError(f"border must be a non-negative int, got {border!r}")
    grey_est, grey_ref = _grey(est, "estimate"), _grey(ref, "reference")
    height, width = grey_ref.shape
    margin = max_shift + (2 if subpixel else 0)  # the compared region never sees shifted-in pixels
    if 2 * margin >= min(height, width) - 4:
        raise ValueError(f"max_shift {max_shift} is too large for an image of shape {grey_ref.shape}")
    window = (slice(margin, height - margin), slice(margin, width - margin))
    target = grey_ref[window]

    scores = _ncc_all_shifts(grey_est, target, margin, max_shift)
    flat = int(np.argmax(scores))  # first maximum in (dy, dx) order, as a nested loop would pick
    best = (flat // scores.shape[1] - max_shift, flat % scores.shape[1] - max_shift)
    moved = grey_est[margin - best[0] : height - margin - best[0], margin - best[1] : width - margin - best[1]]
    shift = (float(best[0]), float(best[1]))
    score = ncc(moved, target)  # exact value at the chosen shift
    if subpixel:
        coefficients = ndimage.spline_filter(grey_est, order=3, mode="nearest")

        def ncc_at(s: tuple[float, float]) -> float:
            moved = ndimage.shift(coefficients, s, order=3, mode="nearest", prefilter=False)
            return ncc(moved[window], target)

        step = 0.5
        while step >= precision - 1e-12:
            centre = shift
            for ody in (-step, 0.0, step):
                for odx in (-step, 0.0, step):
                    trial = (centre[0] + ody, centre[1] + odx)
                    if (ody or odx) and max(abs(trial[0]), abs(trial[1])) <= max_shift + 0.5:
                        trial_score = ncc_at(trial)
                        if trial_score > score:
                            shift, score = trial, trial_score
            step /= 2
    crop = max(int(border), int(math.ceil(max(abs(shift[0]), abs(shift[1])))))
    alignment = Alignment(
        shift=shift,
        integer_shift=best,
        correlation=float(score),
        crop=crop,
        max_shift=int(max_shift),
        subpixel=bool(subpixel),
    )
    aligned = apply_alignment(est, alignment)
    ref_crop = crop_border(ref, crop)
    if scale_intensity:
        # Köhler's gain, fitted here on the aligned overlap rather than before the shift.
        denom = float((aligned * aligned).sum())
        scale = float((ref_crop * aligned).sum() / denom) if denom > 0 else 1.0
        alignment = replace(alignment, scale=scale)
        aligned = aligned * scale
    return aligned, ref_crop, alignment


def apply_alignment(image: np.ndarray, alignment: Alignment, order: int = 3) -> np.ndarray:
    """Shift ``image`` (the estimate or its edge map) by ``alignment.shift`` and cut ``alignment.crop``.

    Args:
        image: ``(H, W)`` or ``(H, W, C)``.
        alignment: from :func:`align_images`.
        order: spline order of the interpolation for a fractional shift (3 for images; 1 keeps an
            edge map within its value range; 0 rounds the shift).

    Returns:
        The shifted, cropped array, ``(H - 2·crop, W - 2·crop[, C])``.
    """
    if order not in (0, 1, 2, 3, 4, 5):
        raise ValueError(f"order must be an int in 0..5, got {order!r}")
    return crop_border(shift_image(image, alignment.shift, order=order), alignment.crop)
