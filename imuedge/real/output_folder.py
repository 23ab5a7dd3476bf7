"""Where ``imuedge-deblur`` writes: its ``out`` folder, checked before any work (torch-free).

A run's outputs are never mixed with an earlier run's: a folder that holds an earlier run's files
(:func:`earlier_outputs`) is refused, unless ``overwrite=true``, which deletes them (the report
first, so a folder part-way through never looks like a finished run) just before the new run
writes its first frame.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

#: What a run writes per frame, after the frame file's stem, and the run's report.
FRAME_OUTPUTS = ("_deblurred.png", "_edges.png", "_edge_probability.png", "_panel.jpg")
REPORT = "report.json"
#: Where a capture folder's frames are read from (:data:`imuedge.imu.io.LAYOUTS`: DeepGyro, MARS):
#: outputs there, or in the capture folder itself, would be read as frames by the next run. A
#: folder of its own inside the capture (``<capture>/out``) is fine.
FRAME_FOLDERS = ("images", "video_frames")


def earlier_outputs(out: str | os.PathLike) -> list[Path]:
    """The files of an earlier run in ``out``: its ``report.json`` and every frame's outputs (report first)."""
    out = Path(out)
    if not out.is_dir():
        return []
    found = [
        path for path in out.iterdir() if path.is_file() and (path.name == REPORT or path.name.endswith(FRAME_OUTPUTS))
    ]
    return sorted(found, key=lambda path: (path.name != REPORT, path.name))


def writes_video(out: str | os.PathLike) -> bool:
    """Whether ``out=`` names a video file (:data:`imuedge.real.video.VIDEO_SUFFIXES`) rather than a folder."""
    from imuedge.real.video import VIDEO_SUFFIXES  # PyAV, no torch

    return Path(out).suffix.lower() in VIDEO_SUFFIXES


def output_folder(out: str | os.PathLike) -> Path:
    """Where a run writes its ``report.json`` and per-frame files: ``out``, or for ``out=<name>.mp4``
    (a video, :data:`imuedge.real.video.VIDEO_SUFFIXES`) the folder ``<name>`` beside the video.

    Examples:
        >>> output_folder("results/walk.mp4").as_posix(), output_folder("results/shield").as_posix()
        ('results/walk', 'results/shield')
    """
    out = Path(out)
    return out.with_suffix("") if writes_video(out) else out


def _check_video(video: Path, overwrite: bool) -> None:
    # out=<name>.mp4: the video may not be a folder, nor an earlier run's video unless overwrite.
    if video.is_dir():
        raise ValueError(
            f"out={video} is a folder, not a video file: name the video (out=<name>.mp4) or drop the suffix"
        )
    if video.exists() and not overwrite:
        raise ValueError(f"out={video} holds an earlier run's video: choose another name, or add overwrite=true")


def _input_folder(source: Path) -> tuple[Path, str]:
    # The folder outputs must stay out of: a capture folder and all below it, or a photo's own folder.
    return (source, "the input capture folder") if source.is_dir() else (source.parent, "the input photo's folder")


def check_output_folder(out: str | os.PathLike | None, source: str | os.PathLike, overwrite: bool = False) -> None:
    """``ValueError`` naming ``out=`` unless the run can write its outputs there without harm.

    Refused: an empty name (the current folder, by accident), a file (the input photo among them),
    a folder the run cannot write or create, the input capture folder or its frames folder (the
    next run would read the outputs as frames), the input photo's own folder, and a folder holding an
    earlier run's outputs (:func:`earlier_outputs`) unless ``overwrite``.
    """
    if out is None or not str(out).strip():
        raise ValueError("out= is empty: name the output folder (out=<folder>)")
    out, source = Path(out), Path(source)
    if writes_video(out):  # the video, then the folder beside it that holds the report and panels
        _check_video(out, overwrite)
        out = output_folder(out)
    target, input_path = out.resolve(), source.resolve()
    if out.exists() and not out.is_dir():
        what = "the input photo" if target == input_path else "a file"
        raise ValueError(f"out={out} is {what}, not a folder: name the output folder")
    folder, where = _input_folder(input_path)
    frames = [folder / name for name in FRAME_FOLDERS] if input_path.is_dir() else []
    inside = next((f for f in frames if target == f or f in target.parents), None)
    if target == folder or inside is not None:
        what = f"{where} {folder}" if inside is None else f"inside the input capture's frames folder {inside}"
        raise ValueError(f"out={out} is {what}: the outputs would be read as its frames; write them elsewhere")
    existing = target
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"out={out} cannot be made: {existing} is a file")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        raise ValueError(f"out={out} is not writable ({existing}: {error.strerror or error})") from None
    earlier = earlier_outputs(out)
    if earlier and not overwrite:
        more = f" and {len(earlier) - 1} more" if len(earlier) > 1 else ""
        raise ValueError(
            f"out={out} holds an earlier run's outputs ({earlier[0].name}{more}): choose another folder, "
            "or add overwrite=true to replace them"
        )


def clear_earlier_outputs(out: str | os.PathLike) -> None:
    """Delete the earlier run's outputs in ``out`` (:func:`earlier_outputs`), its report first."""
    for path in earlier_outputs(out):
        path.unlink(missing_ok=True)
