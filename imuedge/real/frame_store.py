"""Where a run's frames come from, and the frames at the working scale read on demand with a bounded cache.

A capture folder's frames are image files (:class:`FolderFrames`); a clip's are decoded once into
a temporary folder (:class:`ClipFrames`, :class:`imuedge.real.video.DecodedFrames`). Either gives
frame ``i`` at any scale as the photo readers do (8-bit, area-resampled, RGB in [0, 1]).

:class:`LazyFrames` is a read-only mapping ``index -> tensor`` that computes a frame on first
access and keeps at most ``cache`` of them (the least recently used go first; ``None``: all, as a
folder's few frames always were). :class:`SpilledFrames` holds a run's results per frame (each
deblurred frame and its source) in files when memory is to stay bounded, a few in memory.
"""

from __future__ import annotations

import tempfile
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, MutableMapping
from pathlib import Path

import cv2
import numpy as np
import torch

from imuedge.real.calibration import read_frame
from imuedge.real.video import DecodedFrames


def _at_scale(rgb: np.ndarray, scale: float) -> torch.Tensor:
    # What imuedge.real.calibration.read_frame does after decoding: area resampling of the 8-bit frame.
    if scale != 1:
        rgb = cv2.resize(rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return torch.from_numpy(rgb.astype(np.float32) / 255.0).permute(2, 0, 1)[None].contiguous()


class FolderFrames:
    """A capture folder's frames: ``read(i, scale)`` is :func:`read_frame` of its ``i``-th image file."""

    bounded = False  # a burst of photos: its frames stay in memory, as they always did

    def __init__(self, paths: Iterable[Path]) -> None:
        self.paths = tuple(paths)

    def read(self, index: int, scale: float) -> torch.Tensor:
        return read_frame(self.paths[index], scale)

    def close(self) -> None:
        pass


class ClipFrames:
    """A clip's frames ``indices``, decoded once (:class:`DecodedFrames`); ``read(i, scale)`` as for a folder."""

    bounded = True  # a clip may hold thousands of frames: none is kept for being decoded

    def __init__(self, decoded: DecodedFrames) -> None:
        self.decoded = decoded

    def read(self, index: int, scale: float) -> torch.Tensor:
        return _at_scale(self.decoded.read(index), scale)

    def close(self) -> None:
        self.decoded.close()


class LazyFrames(Mapping):
    """``index -> make(index)`` for ``indices``, made on first access, at most ``cache`` kept (module docstring).

    ``peak`` is the most frames it has held at once.

    Examples:
        >>> squares = LazyFrames(lambda i: i * i, range(10), cache=2)
        >>> squares[3], squares[4], squares[5], len(squares), squares.held, squares.peak
        (9, 16, 25, 10, 2, 2)
    """

    def __init__(self, make: Callable[[int], object], indices: Iterable[int], cache: int | None = None) -> None:
        self.make, self.indices, self.cache = make, list(indices), cache
        self._known = set(self.indices)
        self._held: OrderedDict[int, object] = OrderedDict()
        self.peak = 0

    def __getitem__(self, index: int):
        if index not in self._known:
            raise KeyError(index)
        if index in self._held:
            self._held.move_to_end(index)
            return self._held[index]
        value = self.make(index)
        self._held[index] = value
        if self.cache is not None and len(self._held) > self.cache:
            self._held.popitem(last=False)
        self.peak = max(self.peak, len(self._held))
        return value

    def __iter__(self):
        return iter(self.indices)

    def __len__(self) -> int:
        return len(self.indices)

    @property
    def held(self) -> int:
        """How many frames it holds now."""
        return len(self._held)


class SpilledFrames(MutableMapping):
    """Tensors by frame index, kept as ``.npy`` files in a temporary folder, the last ``cache`` also in memory.

    Values come back with the dtype they were stored with. The folder goes with :meth:`close`.
    """

    def __init__(self, cache: int = 2) -> None:
        self._folder = tempfile.TemporaryDirectory(prefix="imuedge-results-")
        self.folder, self.cache = Path(self._folder.name), cache
        self._held: OrderedDict[int, torch.Tensor] = OrderedDict()
        self._indices: dict[int, None] = {}

    def _file(self, index: int) -> Path:
        return self.folder / f"{index:07d}.npy"

    def __setitem__(self, index: int, value: torch.Tensor) -> None:
        np.save(self._file(index), value.detach().cpu().numpy())
        self._indices[index] = None
        self._remember(index, value)

    def _remember(self, index: int, value: torch.Tensor) -> None:
        self._held[index] = value
        self._held.move_to_end(index)
        while len(self._held) > self.cache:
            self._held.popitem(last=False)

    def __getitem__(self, index: int) -> torch.Tensor:
        if index not in self._indices:
            raise KeyError(index)
        if index not in self._held:
            self._remember(index, torch.from_numpy(np.load(self._file(index))))
        return self._held[index]

    def __delitem__(self, index: int) -> None:
        del self._indices[index]
        self._held.pop(index, None)
        self._file(index).unlink(missing_ok=True)

    def __iter__(self):
        return iter(self._indices)

    def __len__(self) -> int:
        return len(self._indices)

    def close(self) -> None:
        self._held.clear()
        self._folder.cleanup()
