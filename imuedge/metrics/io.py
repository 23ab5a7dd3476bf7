"""Files of the BSDS boundary benchmark: ground truth and edge maps in, the original's reports out.

Inputs, as ``evaluation_bdry_image.m`` reads them:

* ground truth: a BSDS ``.mat`` with a ``groundTruth`` cell of structs holding ``Boundaries``;
* edge maps: PNG (8-bit ``/255`` as the original; 16-bit ``/65535``), ``.npy`` floats in [0, 1],
  or a BSDS ``.mat`` holding ``ucm2`` (double size), sampled as ``ucm2(3:2:end, 3:2:end)``.

Outputs: ``eval_bdry.txt``, ``eval_bdry_img.txt`` and ``eval_bdry_thr.txt`` with the original's
``%10g`` columns, per-image ``<name>_ev1.txt`` counts on request, and a JSON summary; every file is
written atomically.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import cv2
import numpy as np
import scipy.io

from imuedge.io import atomic_path
from imuedge.metrics.counts import ImageCounts

#: Edge-map suffixes the benchmark reads, in the order they are looked for.
PREDICTION_SUFFIXES = (".png", ".npy", ".mat")


def read_ground_truth(path: str | os.PathLike) -> list[np.ndarray]:
    """Read the annotators' boundary maps of one BSDS ground-truth file.

    Args:
        path: ``<id>.mat`` with a ``groundTruth`` cell (``scipy.io.loadmat``).

    Returns:
        One ``(H, W)`` bool map per annotator (``Boundaries`` ≠ 0), all of one shape.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: the file cannot be read or holds no usable ``groundTruth``; the message names it.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"ground-truth file {path} does not exist")
    try:
        content = scipy.io.loadmat(str(path), simplify_cells=True)
    except Exception as error:  # scipy raises several types for damaged files
        raise ValueError(f"ground-truth file {path} is not a readable .mat file: {error}") from error
    if "groundTruth" not in content:
        raise ValueError(f"ground-truth file {path} has no 'groundTruth' variable")
    entries = content["groundTruth"]
    if isinstance(entries, dict):  # a single annotator is not wrapped in a list
        entries = [entries]
    if isinstance(entries, np.ndarray):
        entries = list(entries.ravel())
    maps = []
    for k, entry in enumerate(entries):
        if not isinstance(entry, dict) or "Boundaries" not in entry:
            raise ValueError(f"ground-truth file {path}: annotator {k + 1} has no 'Boundaries'")
        bmap = np.asarray(entry["Boundaries"])
        if bmap.ndim != 2 or (maps and bmap.shape != maps[0].shape):
            raise ValueError(f"ground-truth file {path}: annotator {k + 1} has a bad Boundaries shape {bmap.shape}")
        maps.append(bmap != 0)
    if not maps:
        raise ValueError(f"ground-truth file {path} holds no annotator")
    return maps


def read_prediction(path: str | os.PathLike) -> np.ndarray:
    """Read one edge map as float64 values in [0, 1].

    Args:
        path: ``.png`` (8- or 16-bit, one channel), ``.npy`` (floats in [0, 1], or bool) or a BSDS
            ``.mat`` holding ``ucm2`` of shape ``(2H+1, 2W+1)``.

    Returns:
        ``(H, W)`` float64 array.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: unreadable or unsupported content; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"edge-map file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".png":
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise ValueError(f"edge-map file {path} is not a readable PNG")
        if image.ndim != 2:
            raise ValueError(f"edge-map file {path} must have one channel, got shape {image.shape}")
        if image.dtype == np.uint8:
            return image.astype(np.float64) / 255.0
        if image.dtype == np.uint16:
            return image.astype(np.float64) / 65535.0
        raise ValueError(f"edge-map file {path} must be 8- or 16-bit, got {image.dtype}")
    if suffix == ".npy":
        try:
            array = np.load(path, allow_pickle=False)
        except Exception as error:
            raise ValueError(f"edge-map file {path} is not a readable .npy file: {error}") from error
        if array.ndim != 2:
            raise ValueError(f"edge-map file {path} must hold a 2-D array, got shape {array.shape}")
        if array.dtype == np.bool_:
            return array.astype(np.float64)
        if not np.issubdtype(array.dtype, np.floating):
            raise ValueError(f"edge-map file {path} must hold floats in [0, 1], got dtype {array.dtype}")
        array = array.astype(np.float64)
        if not np.isfinite(array).all() or array.min(initial=0.0) < 0.0 or array.max(initial=0.0) > 1.0:
            raise ValueError(f"edge-map file {path} must hold finite floats in [0, 1]")
        return array
    if suffix == ".mat":
        try:
            content = scipy.io.loadmat(str(path))
        except Exception as error:
            raise ValueError(f"edge-map file {path} is not a readable .mat file: {error}") from error
        if "ucm2" not in content:
            raise ValueError(f"edge-map file {path} has no 'ucm2' variable")
        ucm2 = np.asarray(content["ucm2"], dtype=np.float64)
        if ucm2.ndim != 2 or ucm2.shape[0] % 2 == 0 or ucm2.shape[1] % 2 == 0 or min(ucm2.shape) < 3:
            raise ValueError(f"edge-map file {path}: ucm2 must be (2H+1) x (2W+1), got {ucm2.shape}")
        return np.ascontiguousarray(ucm2[2::2, 2::2])  # MATLAB ucm2(3:2:end, 3:2:end)
    raise ValueError(f"edge-map file {path} has an unsupported suffix; use one of {list(PREDICTION_SUFFIXES)}")


def find_pairs(
    pred_dir: str | os.PathLike, gt_dir: str | os.PathLike, allow_missing: bool = False
) -> list[tuple[str, Path, Path]]:
    """Pair every ground-truth file with the edge map of the same name.

    Args:
        pred_dir: folder of edge maps (``<id>.png``, ``<id>.npy`` or ``<id>.mat``).
        gt_dir: folder of ground-truth ``<id>.mat`` files.
        allow_missing: score only the names found in both folders instead of failing when a
            ground-truth file has no edge map (the original fails on the first missing file).

    Returns:
        ``(name, prediction path, ground-truth path)`` sorted by name.

    Raises:
        FileNotFoundError: a folder is missing (the message names the argument).
        ValueError: no pair found, an edge map missing, or a name with edge maps in several formats.
    """
    pred_dir, gt_dir = Path(pred_dir), Path(gt_dir)
    if not pred_dir.is_dir():
        raise FileNotFoundError(f"pred_dir: folder {pred_dir} does not exist")
    if not gt_dir.is_dir():
        raise FileNotFoundError(f"gt_dir: folder {gt_dir} does not exist")
    ground_truth = {p.stem: p for p in gt_dir.iterdir() if p.suffix.lower() == ".mat" and p.is_file()}
    if not ground_truth:
        raise ValueError(f"gt_dir: no ground-truth .mat file in {gt_dir}")
    predictions: dict[str, Path] = {}
    for p in pred_dir.iterdir():
        if p.suffix.lower() not in PREDICTION_SUFFIXES or not p.is_file() or p.stem not in ground_truth:
            continue
        if p.stem in predictions:
            raise ValueError(
                f"pred_dir: {p.stem} has edge maps in two formats: {predictions[p.stem].name} and {p.name}"
            )
        predictions[p.stem] = p
    if not predictions:
        raise ValueError(
            f"pred_dir: no edge map in {pred_dir} matches a ground-truth name in {gt_dir} "
            f"(looked for <name>{{{','.join(PREDICTION_SUFFIXES)}}})"
        )
    missing = sorted(set(ground_truth) - set(predictions))
    if missing and not allow_missing:
        shown = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
        raise ValueError(
            f"pred_dir: {len(missing)} of {len(ground_truth)} ground-truth names have no edge map in {pred_dir} "
            f"({shown}); pass allow_missing to score the others"
        )
    return [(name, predictions[name], ground_truth[name]) for name in sorted(predictions)]


def format_g(value: float) -> str:
    """MATLAB ``%10g``: C's ``%10g``, with MATLAB's spelling of NaN and infinities."""
    if math.isnan(value):
        return f"{'NaN':>10}"
    if math.isinf(value):
        return f"{('Inf' if value > 0 else '-Inf'):>10}"
    return f"{value:10g}"


def _rows_text(rows: Iterable[Sequence[float]], integer_first: bool = False) -> str:
    lines = []
    for row in rows:
        cells = [format_g(float(v)) for v in row]
        if integer_first:
            cells[0] = f"{int(row[0]):10d}"
        lines.append(" ".join(cells) + "\n")
    return "".join(lines)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_eval_files(summary, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write the original's three reports of a :class:`~imuedge.metrics.bsds.BenchmarkSummary`.

    * ``eval_bdry.txt``: ``ODS-T ODS-R ODS-P ODS-F OIS-R OIS-P OIS-F AP``;
    * ``eval_bdry_img.txt``: ``index T R P F`` per image (interpolated best F; images by name);
    * ``eval_bdry_thr.txt``: ``T R P F`` per threshold.

    Returns:
        The written paths by file name.
    """
    out_dir = Path(out_dir)
    best = [
        summary.ods_threshold,
        summary.ods_recall,
        summary.ods_precision,
        summary.ods_f,
        summary.ois_recall,
        summary.ois_precision,
        summary.ois_f,
        summary.ap,
    ]
    images = [(i + 1, *row) for i, row in enumerate(summary.image_best)]
    curve = np.stack([summary.thresholds, summary.recall, summary.precision, summary.f], axis=1)
    return {
        "eval_bdry.txt": write_text(out_dir / "eval_bdry.txt", _rows_text([best])),
        "eval_bdry_img.txt": write_text(out_dir / "eval_bdry_img.txt", _rows_text(images, integer_first=True)),
        "eval_bdry_thr.txt": write_text(out_dir / "eval_bdry_thr.txt", _rows_text(curve)),
    }


def write_counts(counts, out_dir: str | os.PathLike) -> Path:
    """Write one image's ``<name>_ev1.txt``: ``thresh cntR sumR cntP sumP`` per threshold."""
    table = np.stack([counts.thresholds, counts.cnt_r, counts.sum_r, counts.cnt_p, counts.sum_p], axis=1)
    return write_text(Path(out_dir) / f"{counts.name}_ev1.txt", _rows_text(table))


def read_counts(path: str | os.PathLike):
    """Read a ``<name>_ev1.txt`` written by the original benchmark or by :func:`write_counts`."""
    path = Path(path)
    try:
        table = np.loadtxt(path, ndmin=2)
    except (OSError, ValueError) as error:
        raise ValueError(f"counts file {path} is not readable: {error}") from error
    if table.shape[1] != 5:
        raise ValueError(f"counts file {path} must have 5 columns, got {table.shape[1]}")
    name = path.name[: -len("_ev1.txt")] if path.name.endswith("_ev1.txt") else path.stem
    ints = table[:, 1:].astype(np.int64)
    return ImageCounts(name, table[:, 0].copy(), ints[:, 0], ints[:, 1], ints[:, 2], ints[:, 3])


def _json_number(value: float) -> float | None:
    value = float(value)
    return None if not math.isfinite(value) else value


def summary_dict(summary, **extra) -> dict:
    """The JSON form of a summary (NaN → null), with ``extra`` keys (run settings) merged in."""
    data = {
        "ods": {
            "threshold": _json_number(summary.ods_threshold),
            "recall": _json_number(summary.ods_recall),
            "precision": _json_number(summary.ods_precision),
            "f": _json_number(summary.ods_f),
        },
        "ois": {
            "recall": _json_number(summary.ois_recall),
            "precision": _json_number(summary.ois_precision),
            "f": _json_number(summary.ois_f),
        },
        "ap": _json_number(summary.ap),
        "r50": _json_number(summary.r50),
        "n_images": len(summary.names),
        "nthresh": len(summary.thresholds),
        "curve": {
            "threshold": [float(v) for v in summary.thresholds],
            "recall": [float(v) for v in summary.recall],
            "precision": [float(v) for v in summary.precision],
            "f": [float(v) for v in summary.f],
        },
        "images": [
            {"index": i + 1, "name": name, "threshold": t, "recall": r, "precision": p, "f": f}
            for i, (name, (t, r, p, f)) in enumerate(zip(summary.names, summary.image_best, strict=True))
        ],
    }
    data.update(extra)
    return data


def write_summary_json(path: str | os.PathLike, summary, **extra) -> Path:
    """Write :func:`summary_dict` of ``summary`` as indented JSON, atomically."""
    return write_text(path, json.dumps(summary_dict(summary, **extra), indent=2) + "\n")
