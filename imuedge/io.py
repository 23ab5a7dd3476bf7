"""Files: output that never leaves a half-written file looking complete, and the readers of the
command-line tools (torch-free; NumPy and OpenCV are imported when a reader is called)."""

from __future__ import annotations

import contextlib
import math
import os
import sys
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


@contextlib.contextmanager
def _interrupt_deferred() -> Iterator[None]:
    # Ctrl-C inside the block is held until it ends (then raised): a few renames stay all or none.
    # Signal handlers can only be set from the main thread; elsewhere the block runs as it is.
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda number, frame: held.append(number))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        raise KeyboardInterrupt


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str | os.PathLike]) -> Iterator[list[Path]]:
    """:func:`atomic_path` for files that belong together: all of them appear, or none.

    Yields a temporary path beside each; once the block succeeds they are moved onto their paths
    together, with Ctrl-C held until the last move (an error or Ctrl-C in the block moves none).
    """
    targets = [Path(path) for path in paths]
    temporaries: list[Path] = []
    try:
        for target in targets:
            target.parent.mkdir(parents=True, exist_ok=True)
            handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
            os.close(handle)
            temporaries.append(Path(name))
        yield list(temporaries)
        mode = 0o666 & ~_current_umask()
        with _interrupt_deferred():
            for temporary, target in zip(temporaries, targets, strict=True):
                os.chmod(temporary, mode)
                os.replace(temporary, target)
    finally:
        for temporary in temporaries:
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


def significant(value: object, digits: int = 4, keep: Sequence[str] = ()) -> object:
    """``value`` with every float in it (nested dicts, lists, tuples) rounded to ``digits`` significant
    digits: what a report's reader can use (an NCC to 1e-4, an offset to 10 µs), not the float's noise.
    Entries under a key in ``keep`` stay as they are (timestamps: 4 digits of 12.345678 s lose the frame).

    Examples:
        >>> report = {"offset_s": 0.02059154816955225, "scores": [0.988368809, 801.0], "time_s": 12.3456789}
        >>> significant(report, keep=["time_s"])
        {'offset_s': 0.02059, 'scores': [0.9884, 801.0], 'time_s': 12.3456789}
    """
    if isinstance(value, float):
        return float(f"{value:.{digits}g}") if math.isfinite(value) else value
    if isinstance(value, dict):
        return {key: item if key in keep else significant(item, digits, keep) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [significant(item, digits, keep) for item in value]
    return value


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


def _jpeg_damage(data: bytes) -> str | None:
    # Walks the markers from SOI: segments by their length, entropy-coded data (where 0xFF is
    # stuffed as FF 00 and restart markers stand alone) to the next marker, until EOI. Returns
    # None for a whole file (data after EOI, a camera's trailer, is not read), else what is wrong.
    position = 2
    while True:
        position = data.find(b"\xff", position)
        if position < 0 or position + 1 >= len(data):
            return "truncated: its JPEG data end before the end-of-image marker"
        marker = data[position + 1]
        if marker == 0xD9:
            return None
        if marker in (0x00, 0x01, 0xFF) or 0xD0 <= marker <= 0xD7:
            position += 1 if marker == 0xFF else 2
            continue
        if marker < 0xC0:  # no JPEG marker has this code: the data are damaged here
            return f"damaged: no JPEG marker reads FF {marker:02X} (byte {position})"
        if position + 4 > len(data):
            return "truncated: its JPEG data end before the end-of-image marker"
        position += 2 + int.from_bytes(data[position + 2 : position + 4], "big")


def _png_is_complete(data: bytes) -> bool:
    # Chunks (length, type, data, CRC) from the signature to IEND.
    position = 8
    while position + 8 <= len(data):
        length, kind = int.from_bytes(data[position : position + 4], "big"), data[position + 4 : position + 8]
        position += 12 + length
        if kind == b"IEND":
            return position <= len(data)
    return False


def check_complete_image(path: str | os.PathLike) -> None:
    """``ValueError`` naming ``path`` when a JPEG or PNG file is cut short (it ends before its end
    marker), or a JPEG's markers are damaged.

    OpenCV decodes such a file without an error, the rows past the cut grey; other formats pass.
    """
    data = Path(path).read_bytes()
    damage = _jpeg_damage(data) if data[:2] == b"\xff\xd8" else None
    if damage:
        raise ValueError(f"image file {path} is {damage}")
    if data[:8] == b"\x89PNG\r\n\x1a\n" and not _png_is_complete(data):
        raise ValueError(f"image file {path} is truncated: its PNG chunks end before IEND")


#: What libjpeg and libpng write on stderr for a damaged file that OpenCV still decodes (or not).
DECODER_DAMAGE = ("Corrupt JPEG data", "Premature end of JPEG file", "libpng error", "libpng warning: IDAT")


@contextlib.contextmanager
def _decoder_messages() -> Iterator[list[str]]:
    # The C decoders report damage on the process's stderr (fd 2), not to Python: read it there.
    # Lines that are not damage go on to stderr as they would have.
    messages: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield messages
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines = [line for line in sink.read().decode(errors="replace").splitlines() if line.strip()]
            messages.extend(line for line in lines if line.startswith(DECODER_DAMAGE))
            for line in lines:
                if not line.startswith(DECODER_DAMAGE):
                    print(line, file=sys.stderr)


def decode_image(path: str | os.PathLike, flags: int | None = None) -> np.ndarray:
    """The pixels of an image file as OpenCV decodes them (``flags``: ``cv2.IMREAD_*``, default unchanged).

    The one reader of the package's image files (photos, BSDS500 images, images to deblur): a
    missing file is a ``FileNotFoundError`` and an undecodable one a ``ValueError``, both naming
    the file, where ``cv2.imread`` would return ``None``; so is a JPEG or PNG cut short
    (:func:`check_complete_image`), which OpenCV would decode grey past the cut, and one whose
    decoder reports damage (:data:`DECODER_DAMAGE`, on stderr, where OpenCV leaves it).
    """
    import cv2

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image file {path} does not exist")
    check_complete_image(path)
    with _decoder_messages() as damage:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED if flags is None else flags)
    if image is None:
        raise ValueError(f"image file {path} could not be decoded" + (f" ({damage[0]})" if damage else ""))
    if damage:
        raise ValueError(f"image file {path} is damaged: {damage[0]}")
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
