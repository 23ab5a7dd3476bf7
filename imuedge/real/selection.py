"""Which frames a run uses: ``frames=`` as indices, ranges and steps (checked without torch: cheap to import).

``frames=`` is ``null`` (every frame), an index, a range ``start:stop[:step]`` (Python's slice:
``stop`` excluded, an empty ``start`` is the first frame, an empty ``stop`` the end, negative
values count from the end), or a list of these; on the command line ``frames=0:300:10``,
``frames=[0,5,10:20]`` or ``frames=::30`` (Hydra reads ``a:b`` as a string).

Examples:
    >>> parse_frames("0:300:10")[:1], parse_frames([3, "10:12"])
    ((slice(0, 300, 10),), (3, slice(10, 12, None)))
    >>> select_frames(parse_frames([3, "10:12", 3]), 20)
    [3, 10, 11]
    >>> select_frames(parse_frames("-2:"), 20)
    [18, 19]
"""

from __future__ import annotations

from collections.abc import Sequence

#: One entry of a parsed ``frames=``: an index or a range.
FrameEntry = int | slice


def _entry(item: object) -> FrameEntry:
    if isinstance(item, bool):
        raise ValueError(f"frames: {item!r} is not a frame index or a range start:stop[:step]")
    if isinstance(item, int):
        return item
    text = str(item).strip()
    if ":" not in text:
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"frames: {item!r} is not a frame index or a range start:stop[:step]") from None
    parts = text.split(":")
    if len(parts) > 3:
        raise ValueError(f"frames: {item!r} has more than start:stop:step")
    try:
        start, stop, *step = (int(part) if part.strip() else None for part in parts)
    except ValueError:
        raise ValueError(f"frames: {item!r} is not a range start:stop[:step] of integers") from None
    step = step[0] if step else None
    if step is not None and step < 1:
        raise ValueError(f"frames: the step of {item!r} must be >= 1, got {step}")
    return slice(start, stop, step)


def parse_frames(spec: object) -> tuple[FrameEntry, ...] | None:
    """``frames=`` as a tuple of indices and ranges (``None``: every frame); ``ValueError`` when malformed.

    A comma-separated string (``"0:10,20"``) is a list too.
    """
    if spec is None:
        return None
    if isinstance(spec, str):
        items: Sequence[object] = [part for part in spec.split(",") if part.strip()]
    elif isinstance(spec, Sequence):
        items = list(spec)
    else:
        items = [spec]
    if not items:
        raise ValueError("frames: the list is empty; give indices or ranges, or null for every frame")
    return tuple(_entry(item) for item in items)


def select_frames(entries: Sequence[FrameEntry] | None, count: int, source: str = "the capture") -> list[int]:
    """The frame indices ``entries`` (:func:`parse_frames`) pick of ``count`` frames, in order, each once.

    ``ValueError`` for an index outside ``[-count, count)`` or a selection of no frame.
    """
    if entries is None:
        return list(range(count))
    chosen: dict[int, None] = {}
    for entry in entries:
        if isinstance(entry, slice):
            chosen.update(dict.fromkeys(range(count)[entry]))
        elif -count <= entry < count:
            chosen[entry % count] = None
        else:
            raise ValueError(f"frames: index {entry} is outside {source}'s {count} frame(s) (0 to {count - 1})")
    if not chosen:
        raise ValueError(f"frames: the selection picks none of {source}'s {count} frame(s)")
    return list(chosen)


def describe_frames(entries: Sequence[FrameEntry] | None) -> str | list | None:
    """``entries`` as ``frames=`` would take them again (for a report): indices and ``start:stop:step`` strings."""
    if entries is None:
        return None

    def text(entry: FrameEntry) -> str | int:
        if isinstance(entry, int):
            return entry
        parts = ["" if value is None else str(value) for value in (entry.start, entry.stop)]
        return ":".join(parts + ([str(entry.step)] if entry.step is not None else []))

    return [text(entry) for entry in entries]
