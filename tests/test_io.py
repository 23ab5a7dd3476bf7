"""atomic_path: a file appears whole or not at all, with the permissions a plain open() gives."""

from __future__ import annotations

import os

import pytest

from imuedge.io import atomic_path


def test_a_failed_write_leaves_the_earlier_file_and_no_temporary(tmp_path):
    target = tmp_path / "result.txt"
    target.write_text("earlier")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer crashed")
    assert target.read_text() == "earlier"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.txt"]


def test_the_written_file_has_the_umask_mode_not_mkstemps_private_one(tmp_path):
    previous = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "panel.png") as tmp:
            tmp.write_bytes(b"png")
    finally:
        os.umask(previous)
    assert (tmp_path / "panel.png").stat().st_mode & 0o777 == 0o644
