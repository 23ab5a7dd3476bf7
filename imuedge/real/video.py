"""Video files through PyAV (FFmpeg's libraries): frames with their presentation timestamps, in and out.

* :func:`probe_clip`: the first video stream's time base, size, and every frame's presentation
  timestamp (``pts``, in presentation order) from the container's packets, without decoding.
* :class:`DecodedFrames`: the frames a run asks for, decoded once in one pass and kept as raw
  8-bit RGB files in a temporary folder (``TMPDIR``; ``H · W · 3`` bytes a frame, checked against
  the free space before decoding: 1.2 MB for 848 × 480, 6.2 MB for 1080p); each read gives a
  fresh array, so no frame stays in memory because it was decoded, and the steps that read a
  frame several times (the searches, the deblurring at the photo's size, the scores) read a file
  instead of decoding the clip again (a seek decodes from the previous key frame). The folder is
  removed by :meth:`DecodedFrames.close` (or when the object is collected).
* :class:`ClipWriter`: frames appended in order with the input's ``pts`` on the input's time
  base, encoded losslessly (H.264 in RGB at ``crf=0``, ``libx264rgb``): what is measured in the
  output is the deblurring, not the codec.

Anything FFmpeg opens is read; a file it cannot open, without a video stream, or with a frame it
cannot decode is a ``ValueError`` naming the file (and the frame).
"""

from __future__ import annotations

import dataclasses
import fractions
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

import av
import numpy as np

#: The encoder of :class:`ClipWriter` and its options: lossless H.264 on RGB (no chroma subsampling).
LOSSLESS_ENCODER = ("libx264rgb", {"crf": "0", "preset": "veryfast"})
#: Output suffixes written as a video (``out=<name><suffix>``): the MP4 / QuickTime muxer, which
#: keeps the input's time base (Matroska's would round every timestamp to milliseconds).
VIDEO_SUFFIXES = (".mp4", ".mov")
#: Suffixes of still images, read as a photo (which takes .jpg/.jpeg/.png, and refuses the others
#: by name, where FFmpeg would open them as a one-frame video); any other input file is a video.
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp", ".heic", ".dng")


def is_clip(path: str | os.PathLike) -> bool:
    """Whether ``input=path`` is read as a video clip: a file that is not a photo (:data:`PHOTO_SUFFIXES`)."""
    path = Path(path)
    return path.is_file() and path.suffix.lower() not in PHOTO_SUFFIXES


@dataclasses.dataclass(frozen=True)
class ClipInfo:
    """The video stream of a file: ``pts`` of every frame in presentation order, on ``time_base`` seconds.

    ``size`` is ``(H, W)``; ``rate`` the stream's average frame rate (``None`` where unknown).
    """

    path: Path
    time_base: fractions.Fraction
    pts: np.ndarray
    size: tuple[int, int]
    rate: fractions.Fraction | None
    codec: str

    @property
    def times(self) -> np.ndarray:
        """Each frame's presentation time in seconds (``pts · time_base``, float64, rounded once)."""
        return self.pts.astype(np.float64) * self.time_base.numerator / self.time_base.denominator

    def __len__(self) -> int:
        return int(self.pts.size)


def _error_text(error: Exception) -> str:
    return str(getattr(error, "strerror", None) or error).strip()


def _open(path: Path, what: str):
    # `what` names the file in every error: "video clip.mp4", "input=clip.mp4".
    if not path.is_file():
        raise FileNotFoundError(f"{what} does not exist or is not a file")
    try:
        container = av.open(str(path))
    except (av.FFmpegError, UnicodeDecodeError) as error:
        raise ValueError(f"{what}: FFmpeg cannot read it as a video ({_error_text(error)})") from None
    if not container.streams.video:
        container.close()
        raise ValueError(f"{what}: the file holds no video stream")
    return container


def check_clip(path: str | os.PathLike, what: str | None = None) -> None:
    """``ValueError`` naming the file unless FFmpeg opens ``path`` and finds a video stream (no decoding: fast)."""
    _open(Path(path), what or f"video {path}").close()


def probe_clip(path: str | os.PathLike, what: str | None = None) -> ClipInfo:
    """The first video stream of ``path`` (:class:`ClipInfo`); ``ValueError`` when FFmpeg cannot read it.

    ``what`` names the file in the errors (default ``video <path>``).
    """
    path = Path(path)
    what = what or f"video {path}"
    with _open(path, what) as container:
        stream = container.streams.video[0]
        try:
            # Packets flagged discard (an edit list's cut) are never shown: not frames of the clip.
            pts = sorted(p.pts for p in container.demux(stream) if p.pts is not None and not p.is_discard)
        except av.FFmpegError as error:
            raise ValueError(f"{what}: FFmpeg cannot read its packets ({_error_text(error)})") from None
        if not pts:
            raise ValueError(f"{what}: its video stream holds no frame")
        context = stream.codec_context
        return ClipInfo(
            path,
            fractions.Fraction(stream.time_base),
            np.asarray(pts, dtype=np.int64),
            (int(context.height), int(context.width)),
            stream.average_rate,
            str(context.name),
        )


class DecodedFrames:
    """The frames ``indices`` of a clip as 8-bit RGB ``(H, W, 3)`` arrays, decoded once (module docstring).

    Decoding stops after the last frame asked for. Each decoded frame's ``pts`` is checked against
    :func:`probe_clip`'s, so a frame's index and its timestamp cannot drift apart.
    """

    def __init__(self, clip: ClipInfo, indices: Iterable[int], what: str | None = None) -> None:
        self.clip, self.indices = clip, sorted(set(indices))
        self._folder = tempfile.TemporaryDirectory(prefix="imuedge-frames-")
        self.folder = Path(self._folder.name)
        self.decoded = 0  # frames decoded (a count, for the tests of the single pass)
        try:
            self._decode(what or f"video {clip.path}")
        except BaseException:
            self.close()
            raise

    def _check_space(self, what: str) -> None:
        # Raw frames: H · W · 3 bytes each. Refused before decoding where the folder cannot hold them.
        needed = len(self.indices) * self.clip.size[0] * self.clip.size[1] * 3
        free = shutil.disk_usage(self.folder).free
        if needed > 0.9 * free:
            raise ValueError(
                f"{what}: its {len(self.indices)} frame(s) asked for need {needed / 1e9:.1f} GB decoded in "
                f"{self.folder.parent}, which has {free / 1e9:.1f} GB free; ask for fewer (frames=0:600, "
                "frames=::2) or point TMPDIR at a larger disk"
            )

    def _decode(self, what: str) -> None:
        self._check_space(what)
        wanted, last = set(self.indices), max(self.indices, default=-1)
        with _open(self.clip.path, what) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"  # frame threads: the single pass runs on the free cores
            index = -1
            try:
                for index, frame in enumerate(container.decode(stream)):
                    if index > last or index >= len(self.clip):  # past the frames asked for (or the index)
                        break
                    self.decoded += 1
                    if frame.pts is not None and frame.pts != self.clip.pts[index]:
                        raise ValueError(
                            f"{what}: frame {index} decodes with pts {frame.pts}, its packet "
                            f"says {self.clip.pts[index]}; remux it (ffmpeg -i in -c copy out.mp4)"
                        )
                    if index in wanted:
                        np.save(self._file(index), frame.to_ndarray(format="rgb24"))
            except av.FFmpegError as error:
                raise ValueError(f"{what}: frame {index + 1} cannot be decoded ({_error_text(error)})") from None
        missing = [i for i in self.indices if not self._file(i).is_file()]
        if missing:
            raise ValueError(f"{what}: frame(s) {missing[:5]} could not be decoded (file truncated?)")

    def _file(self, index: int) -> Path:
        return self.folder / f"{index:07d}.npy"

    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` as decoded: ``(H, W, 3)`` uint8 RGB (a fresh array)."""
        if index not in self.indices:
            raise KeyError(f"frame {index} of {self.clip.path} was not decoded (not among the frames asked for)")
        return np.load(self._file(index))

    def close(self) -> None:
        """Remove the temporary folder (idempotent)."""
        self._folder.cleanup()


class ClipWriter:
    """A video written frame by frame with given ``pts`` on ``time_base`` (:data:`LOSSLESS_ENCODER`),
    with the audio of ``audio_from`` (the source clip) over the frames' time span copied unchanged.

    Frames must come in increasing ``pts``; the file is written to a temporary name beside ``path``
    and moved onto it by :meth:`close` (``keep=False`` removes it: an interrupted run leaves no
    half-written video under the final name).
    """

    def __init__(
        self, path: str | os.PathLike, time_base: fractions.Fraction, rate=None, audio_from: Path | None = None
    ) -> None:
        self.path, self.audio_from, self.audio = Path(path), audio_from, []
        self.path.parent.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=self.path.suffix, dir=self.path.parent)
        os.close(handle)
        self.temporary, self.time_base, self.rate = Path(name), fractions.Fraction(time_base), rate
        # The movie's own timescale is the time base's too: the edit list that places a first pts
        # other than 0 is written in it (at the default 1/1000, pts 3000 of 1/90000 came back 2970).
        options = {"movie_timescale": str(self.time_base.denominator)}
        self.container = av.open(str(self.temporary), "w", options=options)
        self.stream = None
        self.pts: list[int] = []

    def _open_stream(self, height: int, width: int) -> None:
        encoder, options = LOSSLESS_ENCODER
        self.stream = self.container.add_stream(encoder, rate=self.rate, options=dict(options))
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, "rgb24"
        self.stream.time_base = self.stream.codec_context.time_base = self.time_base
        if self.audio_from is not None:  # the source's sound, copied as it is (its pts are the clip's)
            with av.open(str(self.audio_from)) as source:
                self.audio = [self.container.add_stream_from_template(s) for s in source.streams.audio]

    def _copy_audio(self) -> None:
        # The source's audio packets over the written frames' time span (first to last frame,
        # plus one frame), each on its own stream; the video keeps the source's pts, so they line up.
        if not self.audio or not self.pts:
            return
        start = float(self.pts[0] * self.time_base)
        end = float(self.pts[-1] * self.time_base) + (float(1 / self.rate) if self.rate else 0.0)
        with av.open(str(self.audio_from)) as source:
            streams = list(source.streams.audio)
            for packet in source.demux(streams):
                if packet.pts is None or packet.dts is None:
                    continue
                if start <= float(packet.pts * packet.time_base) < end:
                    packet.stream = self.audio[streams.index(packet.stream)]
                    self.container.mux(packet)

    def write(self, image: np.ndarray, pts: int) -> None:
        """Append ``image`` ``(H, W, 3)`` RGB (uint8, or float in [0, 1]) at ``pts``."""
        if image.dtype != np.uint8:
            image = (np.clip(image, 0, 1) * 255).round().astype(np.uint8)
        if self.stream is None:
            self._open_stream(*image.shape[:2])
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
        frame.pts, frame.time_base = int(pts), self.time_base
        for packet in self.stream.encode(frame):
            self.container.mux(packet)
        self.pts.append(int(pts))

    def close(self, keep: bool = True) -> None:
        """Flush the encoder and move the file onto ``path`` (``keep=False``: remove it instead)."""
        try:
            if self.stream is not None and keep:
                for packet in self.stream.encode():
                    self.container.mux(packet)
                self._copy_audio()
            self.container.close()
            if keep and self.pts:
                os.chmod(self.temporary, 0o644)
                os.replace(self.temporary, self.path)
        finally:
            self.temporary.unlink(missing_ok=True)
