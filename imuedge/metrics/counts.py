"""One image's benchmark counts per threshold: what the matcher produces and the reports are made of."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ImageCounts:
    """One image's counts per threshold (the original's ``<name>_ev1.txt``); arrays of shape ``(n,)``."""

    name: str
    thresholds: np.ndarray
    cnt_r: np.ndarray
    sum_r: np.ndarray
    cnt_p: np.ndarray
    sum_p: np.ndarray
    seconds: float = 0.0
