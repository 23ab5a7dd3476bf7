"""Reading BSDS500: images and per-annotator boundary maps, from a configurable root.

The root holds the official layout ``data/{images,groundTruth}/{train,val,test}``; by default it
is ``../shared/BSDS500`` next to the project, or ``$IMUEDGE_BSDS500`` (see :mod:`imuedge.paths`).
The data set is licensed for research use: it is read in place and never copied into the project.

Training target rule (one for the whole project): the **mean of the annotators' boundary maps**,
a soft edge probability in [0, 1] (``rule="mean"``); ``"any"`` (union) and ``"majority"``
(at least half of the annotators) are available for comparison.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
from scipy.io import loadmat

from imuedge._checks import check_choice
from imuedge.io import decode_image
from imuedge.paths import resolve_bsds500_root

SPLITS = ("train", "val", "test")
EDGE_RULES = ("mean", "any", "majority")


def resolve_root(root: str | Path | None) -> Path:
    """The BSDS500 root to read: ``root`` if given, else the default; raises if it is not there."""
    return resolve_bsds500_root(root)


def list_ids(root: str | Path | None, split: str) -> list[str]:
    """Sorted image ids of a split that have both an image and a ground-truth file."""
    check_choice("split", split, SPLITS)
    base = resolve_root(root) / "data"
    images = {p.stem for p in (base / "images" / split).glob("*.jpg")}
    truths = {p.stem for p in (base / "groundTruth" / split).glob("*.mat")}
    if not images:
        raise FileNotFoundError(f"no BSDS500 images in {base / 'images' / split}")
    missing = sorted(images - truths)
    if missing:
        raise FileNotFoundError(
            f"ground truth missing for {len(missing)} image(s), e.g. "
            f"{base / 'groundTruth' / split / (missing[0] + '.mat')}"
        )
    return sorted(images, key=int)


def image_path(root: str | Path | None, split: str, image_id: str) -> Path:
    return resolve_root(root) / "data" / "images" / split / f"{image_id}.jpg"


def truth_path(root: str | Path | None, split: str, image_id: str) -> Path:
    return resolve_root(root) / "data" / "groundTruth" / split / f"{image_id}.mat"


@lru_cache(maxsize=256)
def read_image(path: str | Path) -> np.ndarray:
    """RGB image ``(H, W, 3)`` uint8; raises ``FileNotFoundError``/``ValueError`` naming the file."""
    rgb = cv2.cvtColor(decode_image(path, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    rgb.setflags(write=False)  # shared through the cache
    return rgb


@lru_cache(maxsize=256)
def read_boundaries(path: str | Path) -> np.ndarray:
    """Per-annotator boundary maps ``(N, H, W)`` bool from a BSDS ``groundTruth`` ``.mat`` file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"ground-truth file {path} does not exist")
    try:
        cells = loadmat(str(path), variable_names=["groundTruth"])["groundTruth"]
        maps = [np.asarray(cells[0, i]["Boundaries"][0, 0], dtype=bool) for i in range(cells.shape[1])]
    except Exception as error:  # scipy raises several types for a damaged file
        raise ValueError(f"ground-truth file {path} is not a readable BSDS groundTruth .mat: {error}") from error
    if not maps or len({m.shape for m in maps}) != 1:
        raise ValueError(f"ground-truth file {path} holds no annotators or annotators of different sizes")
    stacked = np.stack(maps)
    stacked.setflags(write=False)
    return stacked


def edge_target(boundaries: np.ndarray, rule: str = "mean") -> np.ndarray:
    """Training target ``(H, W)`` float32 in [0, 1] from annotator maps ``(N, H, W)`` (module docstring)."""
    check_choice("rule", rule, EDGE_RULES)
    mean = boundaries.mean(axis=0, dtype=np.float32)
    if rule == "mean":
        return mean
    if rule == "any":
        return (mean > 0).astype(np.float32)
    return (mean >= 0.5).astype(np.float32)
