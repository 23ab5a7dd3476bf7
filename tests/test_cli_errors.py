"""Console errors: corrupted checkpoints, error messages, and usage errors that come back fast.

The full bad-input matrix of every command is tests/test_bad_input.py.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from imuedge.evaluation import _cell
from imuedge.geometry import imu_to_poses
from imuedge.imu import constant_motion_trace
from imuedge.lit import read_checkpoint

BIN = Path(sys.executable).parent


def _run(command: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / command), *args], capture_output=True, text=True, timeout=120)


def _assert_usage_error(result: subprocess.CompletedProcess, *names: str) -> None:
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert "Traceback" not in result.stderr
    assert len(lines) == 1 and lines[0].startswith("imuedge-"), result.stderr
    for name in names:
        assert name in lines[0]


@pytest.fixture
def predict_inputs(tmp_path):
    images, kernels, out = tmp_path / "images", tmp_path / "kernels", tmp_path / "out"
    images.mkdir()
    kernels.mkdir()
    cv2.imwrite(str(images / "a.png"), np.full((32, 32), 128, np.uint8))
    return images, kernels, out


def test_corrupted_checkpoint_is_named_in_one_line(tmp_path, predict_inputs):
    images, kernels, out = predict_inputs
    np.save(kernels / "a.npy", np.ones((3, 3)))
    bad = tmp_path / "bad.ckpt"
    bad.write_text("not a checkpoint")
    with pytest.raises(ValueError, match="bad.ckpt' is not a readable PyTorch checkpoint"):
        read_checkpoint(bad)
    result = _run(
        "imuedge-predict", "--ckpt", str(bad), "--images", str(images), "--kernels", str(kernels), "--out", str(out)
    )
    _assert_usage_error(result, "bad.ckpt", "not a readable PyTorch checkpoint")
    result = _run("imuedge-eval", "method=checkpoint", f"checkpoint={bad}", "limit=1", f"results_dir={tmp_path / 'r'}")
    _assert_usage_error(result, "bad.ckpt")
    assert not (tmp_path / "r").exists()


def test_eval_and_deblur_missing_paths(tmp_path):
    result = _run("imuedge-eval", "method=checkpoint", f"checkpoint={tmp_path / 'none.ckpt'}", "limit=1")
    _assert_usage_error(result, "none.ckpt")
    result = _run(
        "imuedge-deblur",
        f"input={tmp_path / 'nothing'}",
        f"calibration={tmp_path / 'c.yaml'}",
        f"out={tmp_path / 'out'}",
    )
    _assert_usage_error(result, "input=", "nothing", "no such capture folder")
    (tmp_path / "capture").mkdir()
    result = _run(
        "imuedge-deblur",
        f"input={tmp_path / 'capture'}",
        f"calibration={tmp_path / 'c.yaml'}",
        f"out={tmp_path / 'out'}",
    )
    _assert_usage_error(result, "calibration file", "c.yaml")
    assert not (tmp_path / "out").exists()


def test_timestamp_error_names_batch_item_and_sample():
    trace = constant_motion_trace(0.05, batch_size=2)
    trace["timestamps"][1, 4] = trace["timestamps"][1, 3]
    with pytest.raises(ValueError, match=r"batch item 1: sample 4 \(.* s\) is not after sample 3"):
        imu_to_poses(**trace)


def test_sharp_row_psnr_shows_a_dash():
    assert _cell("PSNR", 100.0) == "–" and _cell("PSNR", 20.5) == 20.5 and _cell("ODS", 100) == 100
    assert torch.isfinite(torch.tensor(1.0))


def _best_wall_time(argv: list[str], repeats: int = 2) -> float:
    import time

    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(argv, capture_output=True, timeout=120)
        best = min(best, time.perf_counter() - start)
    return best


@pytest.fixture(scope="module")
def torch_import_time() -> float:
    return _best_wall_time([sys.executable, "-c", "import torch"])


@pytest.mark.parametrize(
    "argv",
    [
        ["imuedge-predict", "--ckpt", "/nonexistent.ckpt", "--images", "/x", "--kernels", "/y", "--out", "/z"],
        ["imuedge-eval", "method=checkpoint", "checkpoint=/nonexistent.ckpt"],
        ["imuedge-deblur", "input=/nonexistent", "calibration=/nonexistent.yaml", "out=/tmp/never"],
        ["imuedge-bsds", "--pred", "/nonexistent", "--gt", "/nonexistent"],
        ["imuedge-train", "ckpt_path=/nonexistent.ckpt"],
        ["imuedge-train", "trainer.max_epoch=3"],
        ["imuedge-demo", "kernel_size=64"],
        ["imuedge-data-stats", "imu=nonexistent"],
    ],
)
def test_usage_errors_come_back_fast(argv, torch_import_time):
    # The command checks its arguments before it imports torch: its time over `python -c pass`
    # under 60 % of torch's import over it, both timed in this run (the machines are noisy: an
    # absolute 1.5 s failed at 1.58 under load). Measured with two jobs on the 2 cores: 0.6 s against 2.5 s.
    baseline = _best_wall_time([sys.executable, "-c", "pass"])
    elapsed = _best_wall_time([str(BIN / argv[0]), *argv[1:]])
    torch_time = torch_import_time - baseline
    assert elapsed - baseline < 0.6 * torch_time, (
        f"{argv[0]} took {elapsed:.2f} s (python -c pass: {baseline:.2f} s, import torch: {torch_import_time:.2f} s)"
    )


def test_ctrl_c_is_one_line_that_says_what_was_left(capsys):
    # Issue 38 item 8: Ctrl-C during imuedge-eval printed a KeyboardInterrupt traceback.
    from imuedge.cli.errors import exit_on_usage_error

    def interrupted_task():
        raise KeyboardInterrupt

    with pytest.raises(SystemExit) as stopped:
        exit_on_usage_error("imuedge-eval", "nothing was written")(interrupted_task)()
    assert stopped.value.code == 130
    assert capsys.readouterr().err == "imuedge-eval: stopped (Ctrl-C); nothing was written\n"
    with pytest.raises(KeyboardInterrupt):  # a command that says nothing about it keeps Python's behaviour
        exit_on_usage_error("imuedge-train")(interrupted_task)()


def test_a_wrong_kind_of_value_is_echoed_and_a_misspelt_checkpoint_names_the_shipped_ones():
    from imuedge._checks import check_int
    from imuedge.paths import existing_checkpoint

    with pytest.raises(TypeError, match=r"^limit must be an int, got '5' \(str\)$"):
        check_int("limit", "5", 1)
    with pytest.raises(FileNotFoundError, match=r"or a shipped model \(small\), got 'smal'"):
        existing_checkpoint("smal")


def test_a_single_frame_run_is_told_where_its_gyro_scale_came_from():
    from imuedge.cli.deblur_job import single_frame_scale_hint

    fell_back = {
        "gyro_scale_source": "calibration (the frames' estimate is not observable)",
        "gyro_scale_registration": None,
        "frames": [{"frame": 5}],
    }
    assert "give gyro_scale= from a run on the whole burst" in single_frame_scale_hint(fell_back)
    assert single_frame_scale_hint({**fell_back, "frames": [{}, {}]}) == ""  # a burst had its pairs
    assert single_frame_scale_hint({**fell_back, "gyro_scale_source": "given"}) == ""
    assert single_frame_scale_hint({**fell_back, "gyro_scale_registration": 1.2}) == ""
