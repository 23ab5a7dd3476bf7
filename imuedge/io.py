"""Files: output that never leaves a half-written file looking complete, and the readers of the
command-line tools (torch-free; NumPy and OpenCV are imported when a reader is called)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` only if the block succeeds.

    The temporary file keeps the suffix of ``path`` so writers that pick a format from the
    extension (matplotlib, OpenCV) still do.

    Examples:
        >>> import tempfile, pathlib
        >>> target = pathlib.Path(tempfile.mkdtemp()) / "out.txt"
        >>> with atomic_path(target) as tmp:
        ...     _ = tmp.write_text("done")
        >>> target.read_text()
        'done'
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        # mkstemp creates the file private (0600); give it the mode a plain open() would have.
        os.chmod(temporary, 0o666 & ~_current_umask())
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)


def markdown_table(header: Sequence[object], rows: Iterable[Sequence[object]]) -> list[str]:
    """Lines of a Markdown table; ``None`` cells are left empty.

    Examples:
        >>> markdown_table(["a", "b"], [[1, None]])
        ['| a | b |', '|---|---|', '| 1 |  |']
    """
    cell = lambda value: "" if value is None else str(value)  # noqa: E731
    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]


def read_yaml_mapping(path: str | os.PathLike, what: str) -> dict:
    """The mapping of keys in a YAML file; a missing file, bad YAML or no mapping raise naming ``what`` and the file."""
    from omegaconf import OmegaConf
    from yaml import YAMLError

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist")
    try:
        values = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    except YAMLError as error:
        problem = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ValueError(f"{what} {path} is not valid YAML: {problem}") from error
    if not isinstance(values, dict):
        raise ValueError(f"{what} {path} must hold a mapping of keys, got {type(values).__name__}")
    return values


def decode_image(path: str | os.PathLike, flags: int | None = None) -> np.ndarray:
    """The pixels of an image file as OpenCV decodes them (``flags``: ``cv2.IMREAD_*``, default unchanged).

    The one reader of the package's image files (photos, BSDS500 images, images to deblur): a
    missing file is a ``FileNotFoundError`` and an undecodable one a ``ValueError``, both naming
    the file, where ``cv2.imread`` would return ``None``.
    """
    import cv2

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image file {path} does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED if flags is None else flags)
    if image is None:
        raise ValueError(f"image file {path} could not be decoded")
    return image


def read_gray(path: Path) -> np.ndarray:
    """A grey image in [0, 1] (colour → luminance; 8- or 16-bit)."""
    import cv2
    import numpy as np

    image = decode_image(path)
    scale = 65535.0 if image.dtype == np.uint16 else 255.0
    if image.ndim == 3:
        image = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2GRAY)
    return image.astype(np.float32) / scale


def read_kernel(path: Path) -> np.ndarray:
    """A kernel file: a square, odd-sized, finite, non-negative 2-D array, normalised to sum 1."""
    import numpy as np

    if not path.is_file():
        raise FileNotFoundError(f"kernel file {path} does not exist (one <name>.npy per image)")
    try:
        kernel = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise ValueError(f"kernel file {path} is not a readable .npy array ({type(error).__name__})") from error
    if not np.issubdtype(kernel.dtype, np.number):
        raise ValueError(f"kernel file {path} must hold numbers, got dtype {kernel.dtype}")
    kernel = kernel.astype(np.float32)
    if kernel.ndim != 2 or kernel.shape[0] != kernel.shape[1] or kernel.shape[0] % 2 == 0:
        raise ValueError(f"kernel file {path} must hold a square 2-D array of odd size, got {kernel.shape}")
    if not np.isfinite(kernel).all():
        raise ValueError(f"kernel file {path} holds {int((~np.isfinite(kernel)).sum())} NaN/Inf value(s)")
    if kernel.min() < 0 or kernel.sum() <= 0:
        raise ValueError(f"kernel file {path} must be non-negative with a positive sum")
    return kernel / kernel.sum()
