"""The bad-input matrix: every console command, run as a user runs it, on each kind of bad input.

Each case asserts a non-zero exit (2, a usage error), a single line ``imuedge-<command>: error: …``
on stderr naming the argument or file, no traceback, and that the command wrote nothing: the output
folder keeps only the file that was there before, unchanged. Inputs are made in ``tmp_path``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from imuedge.zoo import checkpoint_path

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
SENTINEL = "an earlier result"


@pytest.fixture
def inputs(tmp_path: Path) -> Path:
    """Bad and good input files; ``out/`` holds one earlier result that must survive."""
    (tmp_path / "empty").mkdir()
    (tmp_path / "images").mkdir()
    cv2.imwrite(str(tmp_path / "images" / "a.png"), np.full((32, 32), 128, np.uint8))
    (tmp_path / "notimage").mkdir()
    (tmp_path / "notimage" / "a.png").write_text("not an image")
    kernels = {
        "good": np.ones((3, 3)),
        "nan": np.full((5, 5), np.nan),
        "inf": np.full((5, 5), np.inf),
        "negative": -np.ones((3, 3)),
        "even": np.ones((4, 4)),
        "oversize": np.ones((41, 41)),
        "shape": np.ones((3, 3, 3)),
    }
    for name, kernel in kernels.items():
        (tmp_path / f"k_{name}").mkdir()
        np.save(tmp_path / f"k_{name}" / "a.npy", kernel)
    (tmp_path / "k_corrupted").mkdir()
    (tmp_path / "k_corrupted" / "a.npy").write_text("not an array")
    (tmp_path / "bad.ckpt").write_text("not a checkpoint")
    (tmp_path / "bad.yaml").write_text("fx: [1,\n")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    shutil.copy(ROOT / "experiments" / "real" / "mars_logger.yaml", tmp_path / "calibration.yaml")
    (tmp_path / "garbage.csv").write_text("hello world\nfoo\n")
    times = np.arange(100) * 0.005
    (tmp_path / "nan.csv").write_text("t,gx,gy,gz\n" + "".join(f"{t},nan,0,0\n" for t in times))
    (tmp_path / "backwards.csv").write_text("t,gx,gy,gz\n" + "".join(f"{t},0.1,0,0\n" for t in times[::-1]))
    shake = np.stack((0.3 * np.sin(2 * np.pi * 4 * times), 0.2 + 0 * times, 0.05 + 0 * times), 1)
    rows = lambda rates: "".join(f"{t},{x},{y},{z}\n" for t, (x, y, z) in zip(times, rates, strict=True))  # noqa: E731
    (tmp_path / "good.csv").write_text("t,gx,gy,gz\n" + rows(shake))
    (tmp_path / "degrees.csv").write_text("t,gx,gy,gz\n" + rows(np.degrees(shake)))
    (tmp_path / "header_only.csv").write_text("t,gx,gy,gz\n")
    jpeg = cv2.imencode(".jpg", np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8))[1].tobytes()
    (tmp_path / "truncated.jpg").write_bytes(jpeg[: len(jpeg) // 2])
    half = len(jpeg) // 2
    (tmp_path / "damaged.jpg").write_bytes(jpeg[:half] + b"\x00" * 200 + jpeg[half + 200 :])
    calibration = (tmp_path / "calibration.yaml").read_text()
    for name, old, new in (("inf", "fx: 3064.88728", "fx: .inf"), ("nan", "cx: 1527.35538", "cx: .nan")):
        (tmp_path / f"calibration_{name}.yaml").write_text(calibration.replace(old, new))
    (tmp_path / "calibration_size2x.yaml").write_text(
        calibration.replace("image_size: [4032, 3024]", "image_size: [8064, 6048]")
    )
    (tmp_path / "calibration_fx10.yaml").write_text(calibration.replace("fx: 3064.88728", "fx: 306.488728"))
    (tmp_path / "calibration_crop.yaml").write_text(
        calibration.replace("crop: [0, 378, 4032, 2268]", "crop: [0, 900, 4032, 2268]")
    )
    (tmp_path / "earlier_run").mkdir()
    for name in ("report.json", "0001_deblurred.png", "0001_panel.jpg"):
        (tmp_path / "earlier_run" / name).write_text(SENTINEL)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "earlier.txt").write_text(SENTINEL)
    return tmp_path


SMALL = str(checkpoint_path("small"))
RUN = "hydra.run.dir={t}/out/run"  # Hydra's run folder: inside out/, so a created one is seen
PREDICT = ["--ckpt", SMALL, "--images", "{t}/images", "--out", "{t}/out"]
BSDS = ["--out", "{t}/out"]
DEBLUR = ["input={t}/images/a.png", "calibration={t}/calibration.yaml", "out={t}/out", RUN]

# (command, case, arguments, words the message must contain)
CASES = [
    # imuedge-train
    ("imuedge-train", "missing path", ["ckpt_path={t}/missing.ckpt", RUN], ["ckpt_path", "missing.ckpt"]),
    ("imuedge-train", "empty folder", ["data=bsds500", "data.root={t}/empty", RUN], ["BSDS500 not found", "empty"]),
    ("imuedge-train", "corrupted file", ["ckpt_path={t}/bad.ckpt", RUN], ["bad.ckpt", "not a readable"]),
    ("imuedge-train", "wrong type", ["model.lr=abc", RUN], ["model.lr", "number"]),
    ("imuedge-train", "NaN", ["model.lr=nan", RUN], ["model.lr", "finite"]),
    ("imuedge-train", "negative", ["data.lengths.train=-3", RUN], ["data.lengths.train", ">= 1"]),
    ("imuedge-train", "wrong shape", ["imu.gyro_std=[1,2]", RUN], ["imu.gyro_std", "3"]),
    ("imuedge-train", "even size", ["data.kernel_size=64", RUN], ["data.kernel_size", "odd"]),
    ("imuedge-train", "unknown option", ["model=smal", RUN], ["model=smal", "small"]),
    ("imuedge-train", "misspelt key", ["trainer.max_epoch=3", RUN], ["trainer.max_epoch", "max_epochs"]),
    ("imuedge-train", "zero threads", ["threads=0", RUN], ["threads", "'auto' or a whole number"]),
    # imuedge-eval
    (
        "imuedge-eval",
        "missing path",
        ["method=checkpoint", "checkpoint={t}/missing.ckpt", "results_dir={t}/out/r", RUN],
        ["checkpoint", "missing.ckpt"],
    ),
    (
        "imuedge-eval",
        "empty folder",
        ["data=bsds500", "data.root={t}/empty", "results_dir={t}/out/r", RUN],
        ["BSDS500 not found", "empty"],
    ),
    (
        "imuedge-eval",
        "wrong file type",
        ["method=checkpoint", "checkpoint={t}/images/a.png", "results_dir={t}/out/r", RUN],
        ["a.png", "not a readable"],
    ),
    (
        "imuedge-eval",
        "corrupted file",
        ["method=checkpoint", "checkpoint={t}/bad.ckpt", "results_dir={t}/out/r", RUN],
        ["bad.ckpt", "not a readable"],
    ),
    ("imuedge-eval", "wrong type", ["limit=abc", "results_dir={t}/out/r", RUN], ["limit", "int"]),
    ("imuedge-eval", "NaN", ["data.noise_std=nan", "results_dir={t}/out/r", RUN], ["data.noise_std", "finite"]),
    ("imuedge-eval", "negative", ["limit=-1", "results_dir={t}/out/r", RUN], ["limit", ">= 1"]),
    ("imuedge-eval", "even size", ["data.kernel_size=64", "results_dir={t}/out/r", RUN], ["data.kernel_size", "odd"]),
    ("imuedge-eval", "unknown option", ["method=foo", "results_dir={t}/out/r", RUN], ["method", "wiener"]),
    ("imuedge-eval", "misspelt key", ["methd=wiener", "results_dir={t}/out/r", RUN], ["methd", "method"]),
    (
        "imuedge-eval",
        "threads word",
        ["threads=many", "results_dir={t}/out/r", RUN],
        ["threads", "'auto' or a whole number"],
    ),
    # imuedge-predict
    ("imuedge-predict", "missing path", [*PREDICT, "--kernels", "{t}/missing"], ["--kernels", "missing"]),
    (
        "imuedge-predict",
        "empty folder",
        ["--ckpt", SMALL, "--images", "{t}/empty", "--kernels", "{t}/k_good", "--out", "{t}/out"],
        ["--images", "empty", "holds no"],
    ),
    (
        "imuedge-predict",
        "wrong file type",
        ["--ckpt", SMALL, "--images", "{t}/notimage", "--kernels", "{t}/k_good", "--out", "{t}/out"],
        ["a.png", "could not be decoded"],
    ),
    ("imuedge-predict", "corrupted file", [*PREDICT, "--kernels", "{t}/k_corrupted"], ["a.npy", "not a readable"]),
    (
        "imuedge-predict",
        "corrupted checkpoint",
        ["--ckpt", "{t}/bad.ckpt", "--images", "{t}/images", "--kernels", "{t}/k_good", "--out", "{t}/out"],
        ["bad.ckpt", "not a readable"],
    ),
    ("imuedge-predict", "NaN", [*PREDICT, "--kernels", "{t}/k_nan"], ["a.npy", "NaN/Inf"]),
    ("imuedge-predict", "Inf", [*PREDICT, "--kernels", "{t}/k_inf"], ["a.npy", "NaN/Inf"]),
    ("imuedge-predict", "negative", [*PREDICT, "--kernels", "{t}/k_negative"], ["a.npy", "non-negative"]),
    ("imuedge-predict", "wrong shape", [*PREDICT, "--kernels", "{t}/k_shape"], ["a.npy", "2-D"]),
    ("imuedge-predict", "even size", [*PREDICT, "--kernels", "{t}/k_even"], ["a.npy", "odd size"]),
    ("imuedge-predict", "oversize kernel", [*PREDICT, "--kernels", "{t}/k_oversize"], ["a.npy", "larger than"]),
    ("imuedge-predict", "unknown option", [*PREDICT, "--kernels", "{t}/k_good", "--sharpen"], ["--sharpen"]),
    (
        "imuedge-predict",
        "misspelt key",
        ["--ckpt", SMALL, "--imgs", "{t}/images", "--kernels", "{t}/k_good", "--out", "{t}/out"],
        ["--imgs"],
    ),
    # imuedge-bsds
    ("imuedge-bsds", "missing path", ["--pred", "{t}/missing", "--gt", "{t}/empty", *BSDS], ["--pred", "missing"]),
    ("imuedge-bsds", "empty folder", ["--pred", "{t}/images", "--gt", "{t}/empty", *BSDS], ["--gt", "empty"]),
    (
        "imuedge-bsds",
        "wrong type",
        ["--pred", "{t}/images", "--gt", "{t}/empty", "--nthresh", "abc", *BSDS],
        ["--nthresh", "abc"],
    ),
    (
        "imuedge-bsds",
        "negative",
        ["--pred", "{t}/images", "--gt", "{t}/empty", "--nthresh", "-5", *BSDS],
        ["--nthresh"],
    ),
    ("imuedge-bsds", "unknown option", ["--pred", "{t}/images", "--gt", "{t}/empty", "--fast", *BSDS], ["--fast"]),
    # imuedge-demo
    ("imuedge-demo", "wrong type", ["kernel_size=abc", RUN], ["kernel_size", "int"]),
    ("imuedge-demo", "NaN", ["exposure=nan", RUN], ["exposure", "finite"]),
    ("imuedge-demo", "negative", ["exposure=-0.1", RUN], ["exposure", "> 0"]),
    ("imuedge-demo", "wrong shape", ["imu.gyro_std=[1,2]", RUN], ["imu.gyro_std", "3"]),
    ("imuedge-demo", "even size", ["kernel_size=64", RUN], ["kernel_size", "odd"]),
    ("imuedge-demo", "unknown option", ["imu=shaky", RUN], ["imu=shaky", "handshake"]),
    ("imuedge-demo", "misspelt key", ["exposur=0.1", RUN], ["exposur", "exposure"]),
    # imuedge-data-stats
    ("imuedge-data-stats", "wrong type", ["num_traces=abc", RUN], ["num_traces", "int"]),
    ("imuedge-data-stats", "NaN", ["error_level=nan", RUN], ["error_level", "finite"]),
    ("imuedge-data-stats", "negative", ["error_level=-1", RUN], ["error_level", "> 0"]),
    ("imuedge-data-stats", "wrong shape", ["image_size=[256]", RUN], ["image_size"]),
    ("imuedge-data-stats", "even size", ["kernel_size=128", RUN], ["kernel_size", "odd"]),
    ("imuedge-data-stats", "unknown option", ["imu=shaky", RUN], ["imu=shaky", "paper"]),
    ("imuedge-data-stats", "misspelt key", ["num_trace=10", RUN], ["num_trace", "num_traces"]),
    # imuedge-deblur
    (
        "imuedge-deblur",
        "missing path",
        ["input={t}/missing", "calibration={t}/calibration.yaml", "out={t}/out", RUN],
        ["input=", "missing"],
    ),
    (
        "imuedge-deblur",
        "empty folder",
        ["input={t}/empty", "calibration={t}/calibration.yaml", "out={t}/out", RUN],
        ["empty", "unknown layout"],
    ),
    (
        "imuedge-deblur",
        "corrupted file",
        ["input={t}/images/a.png", "calibration={t}/bad.yaml", "out={t}/out", RUN],
        ["bad.yaml", "not valid YAML"],
    ),
    (
        "imuedge-deblur",
        "wrong file type",
        ["input={t}/images/a.png", "calibration={t}/list.yaml", "out={t}/out", RUN],
        ["list.yaml", "mapping"],
    ),
    (
        "imuedge-deblur",
        "corrupted IMU log",
        [*DEBLUR, "imu_log={t}/garbage.csv", "frame_start_s=0.1", "exposure_s=0.05"],
        ["garbage.csv", "unknown column"],
    ),
    (
        "imuedge-deblur",
        "NaN IMU log",
        [*DEBLUR, "imu_log={t}/nan.csv", "frame_start_s=0.1", "exposure_s=0.05"],
        ["nan.csv", "NaN or Inf"],
    ),
    (
        "imuedge-deblur",
        "IMU log out of order",
        [*DEBLUR, "imu_log={t}/backwards.csv", "frame_start_s=0.1", "exposure_s=0.05"],
        ["backwards.csv", "strictly increasing"],
    ),
    (
        "imuedge-deblur",
        "gyro in deg/s",
        [*DEBLUR, "imu_log={t}/degrees.csv", "frame_start_s=0.1", "exposure_s=0.05"],
        ["degrees.csv", "look like deg/s; set imu_units.gyro=deg/s"],
    ),
    (
        "imuedge-deblur",
        "gyro in deg/s, gyro_scale=auto",
        [*DEBLUR, "imu_log={t}/degrees.csv", "frame_start_s=0.1", "exposure_s=0.05", "gyro_scale=auto"],
        ["degrees.csv", "look like deg/s; set imu_units.gyro=deg/s"],
    ),
    (
        "imuedge-deblur",
        "header-only IMU log",
        [*DEBLUR, "imu_log={t}/header_only.csv", "frame_start_s=0.1", "exposure_s=0.05"],
        ["header_only.csv", "a header but no data rows"],
    ),
    (
        "imuedge-deblur",
        "exposure in ms",
        [*DEBLUR, "imu_log={t}/good.csv", "frame_start_s=0.1", "exposure_s=20"],
        ["exposure_s=20", "20 looks like ms"],
    ),
    (
        "imuedge-deblur",
        "truncated photo",
        ["input={t}/truncated.jpg", *DEBLUR[1:], "imu_log={t}/good.csv", "frame_start_s=0.1", "exposure_s=0.02"],
        ["truncated.jpg", "is truncated"],
    ),
    (
        "imuedge-deblur",
        "damaged photo",
        ["input={t}/damaged.jpg", *DEBLUR[1:], "imu_log={t}/good.csv", "frame_start_s=0.1", "exposure_s=0.02"],
        ["damaged.jpg", "is damaged: Corrupt JPEG data"],
    ),
    (
        "imuedge-deblur",
        "Inf in the calibration",
        ["input={t}/images/a.png", "calibration={t}/calibration_inf.yaml", "out={t}/out", RUN],
        ["calibration_inf.yaml", "fx must be a finite number, got inf"],
    ),
    (
        "imuedge-deblur",
        "NaN in the calibration",
        ["input={t}/images/a.png", "calibration={t}/calibration_nan.yaml", "out={t}/out", RUN],
        ["calibration_nan.yaml", "cx must be a finite number, got nan"],
    ),
    (
        "imuedge-deblur",
        "crop outside the image",
        ["input={t}/images/a.png", "calibration={t}/calibration_crop.yaml", "out={t}/out", RUN],
        ["calibration_crop.yaml", "crop [0, 900, 4032, 2268]", "must lie inside image_size [4032, 3024]"],
    ),
    (
        "imuedge-deblur",
        "image_size 2x",
        ["input={t}/images/a.png", "calibration={t}/calibration_size2x.yaml", "out={t}/out", RUN],
        ["calibration_size2x.yaml", "cx = 1527.36 lies 25% of the width from the centre", "are image_size"],
    ),
    (
        "imuedge-deblur",
        "fx / 10",
        ["input={t}/images/a.png", "calibration={t}/calibration_fx10.yaml", "out={t}/out", RUN],
        ["calibration_fx10.yaml", "fx = 306.489 px gives a 157° field of view across the 3024 px"],
    ),
    ("imuedge-deblur", "empty out", [*DEBLUR[:2], "out=", RUN], ["out= is empty"]),
    ("imuedge-deblur", "out not writable", [*DEBLUR[:2], "out=/sys/x", RUN], ["out=/sys/x is not writable"]),
    ("imuedge-deblur", "out a file", [*DEBLUR[:2], "out={t}/good.csv", RUN], ["good.csv is a file, not a folder"]),
    ("imuedge-deblur", "out the input photo", [*DEBLUR[:2], "out={t}/images/a.png", RUN], ["is the input photo"]),
    ("imuedge-deblur", "out the photo's folder", [*DEBLUR[:2], "out={t}/images", RUN], ["the input photo's folder"]),
    (
        "imuedge-deblur",
        "out inside the capture",
        ["input={t}/empty", "calibration={t}/calibration.yaml", "out={t}/empty/images/x", RUN],
        ["out=", "is inside the input capture's frames folder"],
    ),
    (
        "imuedge-deblur",
        "out of an earlier run",
        [*DEBLUR[:2], "out={t}/earlier_run", RUN],
        ["earlier_run holds an earlier run's outputs (report.json and 2 more)", "overwrite=true"],
    ),
    (
        "imuedge-deblur",
        "overwrite not a boolean",
        [*DEBLUR, "overwrite=sometimes"],
        ["overwrite must be true or false"],
    ),
    ("imuedge-deblur", "no frame", [*DEBLUR, "frames=[]"], ["frames: the list is empty"]),
    ("imuedge-deblur", "frames not an index", [*DEBLUR, "frames=[a]"], ["frames: 'a' is not a frame index"]),
    ("imuedge-deblur", "frames a bad range", [*DEBLUR, "frames='0:9:0'"], ["the step of '0:9:0' must be >= 1"]),
    (
        "imuedge-deblur",
        "frame out of range",
        [*DEBLUR, "imu_log={t}/good.csv", "frame_start_s=0.1", "exposure_s=0.02", "frames=[99]"],
        ["frames: index 99 is outside input=", "1 frame(s) (0 to 0)"],
    ),
    ("imuedge-deblur", "wrong type", [*DEBLUR, "time_offset=soon"], ["time_offset", "number"]),
    ("imuedge-deblur", "NaN", [*DEBLUR, "scale=nan"], ["scale", "finite"]),
    ("imuedge-deblur", "negative", [*DEBLUR, "scale=-0.5"], ["scale", "> 0"]),
    ("imuedge-deblur", "scale above 1", [*DEBLUR, "scale=4"], ["scale must be in (0, 1], got 4"]),
    ("imuedge-deblur", "wrong shape", [*DEBLUR, "grid=[3]"], ["grid"]),
    ("imuedge-deblur", "even size", [*DEBLUR, "kernel_size=64"], ["kernel_size", "odd"]),
    ("imuedge-deblur", "unknown option", [*DEBLUR, "method=sharpen"], ["method", "tls"]),
    ("imuedge-deblur", "misspelt key", [*DEBLUR, "exposure=0.01"], ["exposure", "exposure_s"]),
    ("imuedge-deblur", "missing value", [RUN], ["input is required", "input=<value>"]),
    ("imuedge-deblur", "missing value", ["input={t}/images/a.png", "out={t}/out", RUN], ["calibration is required"]),
    (
        "imuedge-deblur",
        "missing value",
        ["input={t}/images/a.png", "calibration={t}/calibration.yaml", RUN],
        ["out is required"],
    ),
]


@pytest.mark.parametrize(("command", "case", "arguments", "words"), CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(inputs, command, case, arguments, words):
    argv = [str(BIN / command), *(argument.format(t=inputs) for argument in arguments)]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=300, cwd=inputs)
    assert result.returncode == 2, f"{case}: exit {result.returncode}\n{result.stderr}"
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{command}: error: "), result.stderr
    for word in words:
        assert word in lines[0], f"{word!r} not in {lines[0]!r}"
    written = sorted(p.relative_to(inputs / "out").as_posix() for p in (inputs / "out").rglob("*") if p.is_file())
    # A check inside the job (a file only torch can read) comes after Hydra made its run folder:
    # only Hydra's own records may be there, no result.
    results = [p for p in written if p != "earlier.txt" and not p.startswith("run/.hydra/") and not p.endswith(".log")]
    assert results == [], results
    assert (inputs / "out" / "earlier.txt").read_text() == SENTINEL
    assert all(path.read_text() == SENTINEL for path in (inputs / "earlier_run").iterdir())
    assert not (inputs / "empty" / "frames").exists()


def test_every_command_and_kind_of_bad_input_is_covered():
    commands = {
        "imuedge-train",
        "imuedge-eval",
        "imuedge-predict",
        "imuedge-bsds",
        "imuedge-demo",
        "imuedge-data-stats",
        "imuedge-deblur",
    }
    assert {case[0] for case in CASES} == commands
    kinds = {
        "missing path",
        "empty folder",
        "wrong file type",
        "corrupted file",
        "NaN",
        "negative",
        "wrong shape",
        "even size",
        "oversize kernel",
        "unknown option",
        "misspelt key",
        "wrong type",
        "missing value",
    }
    assert kinds <= {case[1] for case in CASES}


def test_the_fast_checks_know_the_same_method_names_as_the_library():
    from imuedge.cli.settings import DEBLUR_METHODS, EVAL_METHODS
    from imuedge.evaluation import METHODS
    from imuedge.real import REAL_METHODS

    assert set(EVAL_METHODS) == set(METHODS) and set(DEBLUR_METHODS) == set(REAL_METHODS)
