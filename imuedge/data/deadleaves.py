"""The embedded default data: procedural dead-leaves scenes with exact boundary ground truth.

Textured shapes (discs and rotated rectangles, sizes from the dead-leaves power law) are dropped
back to front, each occluding what lies below. Each shape is a grey level plus a faint sinusoidal
texture (gradients that are *not* boundaries, as in natural images). The image is rendered at
twice the resolution and area-downsampled, so edges are anti-aliased; the boundary map marks
every pixel whose right or lower neighbour belongs to another shape (a one-pixel-wide contour,
like BSDS500's), computed from the label map at the output resolution.
"""

from __future__ import annotations

import cv2
import numpy as np

_SUPERSAMPLE = 2


def dead_leaves(size: int, rng: np.random.Generator, num_shapes: int = 80) -> tuple[np.ndarray, np.ndarray]:
    """One scene: ``(image (size, size) float32 in [0, 1], boundaries (size, size) bool)``."""
    if size < 8:
        raise ValueError(f"size must be >= 8, got {size}")
    big = size * _SUPERSAMPLE
    labels = np.zeros((big, big), dtype=np.int32)  # label 0: the background
    r_min, r_max = 0.02 * big, 0.25 * big
    for label in range(1, num_shapes + 1):
        # Radii with density ∝ r^-3 between r_min and r_max (inverse-CDF sampling).
        u = rng.uniform()
        radius = 1 / np.sqrt(u / r_max**2 + (1 - u) / r_min**2)
        cx, cy = rng.uniform(-0.1 * big, 1.1 * big, 2)
        if rng.uniform() < 0.5:
            cv2.circle(labels, (int(cx), int(cy)), int(radius), label, thickness=-1)
        else:
            box = ((float(cx), float(cy)), (2 * radius, 2 * radius * rng.uniform(0.3, 1.0)), rng.uniform(0, 180))
            cv2.fillPoly(labels, [cv2.boxPoints(box).astype(np.int32)], label)
    count = num_shapes + 1
    base = rng.uniform(0.1, 0.9, count)
    amplitude = rng.uniform(0.0, 0.06, count)
    frequency = rng.uniform(0.05, 0.4, count) / _SUPERSAMPLE  # radians per output pixel, per big pixel
    angle = rng.uniform(0, np.pi, count)
    phase = rng.uniform(0, 2 * np.pi, count)
    yy, xx = np.mgrid[0:big, 0:big].astype(np.float32)
    coordinate = xx * np.cos(angle)[labels] + yy * np.sin(angle)[labels]
    image = base[labels] + amplitude[labels] * np.sin(frequency[labels] * coordinate + phase[labels])
    image = cv2.resize(image.astype(np.float32), (size, size), interpolation=cv2.INTER_AREA)
    # Label of the output pixel: the label at the centre of its 2 × 2 block (top-left sample).
    small = labels[::_SUPERSAMPLE, ::_SUPERSAMPLE]
    boundaries = np.zeros((size, size), dtype=bool)
    boundaries[:, :-1] |= small[:, :-1] != small[:, 1:]
    boundaries[:-1, :] |= small[:-1, :] != small[1:, :]
    return np.clip(image, 0.0, 1.0), boundaries
