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


def test_the_one_image_decoder_names_a_missing_or_undecodable_file(tmp_path):
    import cv2
    import numpy as np

    from imuedge.data.bsds import read_image
    from imuedge.io import decode_image, read_gray
    from imuedge.real.calibration import read_frame

    with pytest.raises(FileNotFoundError, match=r"^image file .*missing.png does not exist"):
        decode_image(tmp_path / "missing.png")
    (tmp_path / "bad.png").write_text("not an image")
    for reader in (decode_image, read_gray, read_image, lambda path: read_frame(path, 1.0)):
        with pytest.raises(ValueError, match=r"^image file .*bad.png could not be decoded"):
            reader(tmp_path / "bad.png")
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[..., 2] = 200  # red in OpenCV's order
    cv2.imwrite(str(tmp_path / "red.png"), bgr)
    assert decode_image(tmp_path / "red.png").shape == (4, 5, 3)
    assert read_image(tmp_path / "red.png")[0, 0].tolist() == [200, 0, 0]  # RGB
    assert read_frame(tmp_path / "red.png", 1.0)[0, :, 0, 0].tolist() == pytest.approx([200 / 255, 0, 0])


@pytest.mark.parametrize("suffix", [".jpg", ".png"])
def test_an_image_file_cut_short_is_refused_by_name(tmp_path, suffix):
    # OpenCV decodes a truncated JPEG or PNG (grey, or nothing, past the cut) without an error.
    import cv2
    import numpy as np

    from imuedge.io import check_complete_image, decode_image

    image = (np.random.default_rng(0).random((48, 64, 3)) * 255).astype(np.uint8)
    variants = {
        "plain": [],
        "progressive": [cv2.IMWRITE_JPEG_PROGRESSIVE, 1],
        "restarts": [cv2.IMWRITE_JPEG_RST_INTERVAL, 1],
    }
    for name, parameters in variants.items() if suffix == ".jpg" else {"plain": []}.items():
        data = cv2.imencode(suffix, image, parameters)[1].tobytes()
        whole = tmp_path / f"{name}{suffix}"
        whole.write_bytes(data + b"a camera's trailer after the end marker")
        check_complete_image(whole)
        assert decode_image(whole).shape == (48, 64, 3)
        for cut in (len(data) // 2, len(data) - 1):
            cut_short = tmp_path / f"{name}_{cut}{suffix}"
            cut_short.write_bytes(data[:cut])
            with pytest.raises(ValueError, match=rf"^image file .*{cut_short.name} is truncated: its (JPEG|PNG)"):
                decode_image(cut_short)


def test_files_that_belong_together_appear_all_or_none(tmp_path, monkeypatch):
    import signal

    from imuedge.io import atomic_paths

    paths = [tmp_path / f"{name}.txt" for name in "abc"]
    # An interruption while they are written: none appears, no temporary stays.
    with pytest.raises(KeyboardInterrupt):
        with atomic_paths(paths) as temporaries:
            temporaries[0].write_text("a")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    # Ctrl-C between two of the moves: held until the last one, then raised.
    replace = os.replace
    moved = []

    def replace_and_interrupt(source, target):
        replace(source, target)
        moved.append(target)
        if len(moved) == 1:
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(os, "replace", replace_and_interrupt)
    with pytest.raises(KeyboardInterrupt):
        with atomic_paths(paths) as temporaries:
            for temporary, name in zip(temporaries, "abc", strict=True):
                temporary.write_text(name)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["a.txt", "b.txt", "c.txt"]
    assert [path.read_text() for path in paths] == ["a", "b", "c"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_damaged_image_is_refused_in_one_line_with_what_its_decoder_saw(tmp_path, capfd):
    # libjpeg and libpng write damage on stderr and OpenCV decodes on (or returns nothing): the
    # message is the error's, and nothing else reaches stderr.
    import cv2
    import numpy as np

    from imuedge.io import decode_image

    image = (np.random.default_rng(0).random((48, 64, 3)) * 255).astype(np.uint8)
    jpeg, png = (bytearray(cv2.imencode(suffix, image)[1].tobytes()) for suffix in (".jpg", ".png"))
    cases = {
        "marker.jpg": (jpeg, len(jpeg) // 2, b"\xff\x12" * 8, r"is damaged: no JPEG marker reads FF 12"),
        "zeros.jpg": (jpeg, len(jpeg) // 2, b"\x00" * 200, r"is damaged: Corrupt JPEG data"),
        "crc.png": (png, 100, b"\x00" * 10, r"could not be decoded \(libpng error: IDAT: CRC error\)"),
    }
    for name, (data, at, patch, message) in cases.items():
        damaged = bytearray(data)
        damaged[at : at + len(patch)] = patch
        (tmp_path / name).write_bytes(bytes(damaged))
        with pytest.raises(ValueError, match=rf"^image file .*{name} {message}"):
            decode_image(tmp_path / name)
    assert capfd.readouterr().err == ""
