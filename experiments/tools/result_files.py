"""Which result files a summary may read (the committed ones), and the commit a result is recorded with.

The summary scripts (``table1_summary.py``, ``table2_summary.py``, ``paper_suite.py``) rebuild
committed pages byte for byte from committed rows; a row that a run has just written but nobody
has committed yet must not leak into a page that is then committed without it (the test on a
clean clone would fail). Outside a git checkout (e.g. a test's temporary folder) every file counts.
"""

from __future__ import annotations

import subprocess
from pathlib import Path


def committed(paths: list[Path]) -> list[Path]:
    """``paths`` (all in one folder) that git tracks; all of them outside a git checkout."""
    if not paths:
        return []
    folder = paths[0].parent
    try:
        listing = subprocess.run(
            ["git", "ls-files", "-z", "--", "."], cwd=folder, capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return list(paths)
    tracked = {(folder / name).resolve() for name in listing.split("\0") if name}
    return [path for path in paths if path.resolve() in tracked]


def current_commit() -> str:
    """The short hash of the checked-out commit, for a result's record; ``"unknown"`` outside git."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
