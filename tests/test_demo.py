"""The README's main job: imuedge-demo through Hydra writes a readable PNG panel."""

from __future__ import annotations

import subprocess
import sys

import cv2
from hydra import compose, initialize_config_module

from imuedge.cli.demo_job import run_demo


def test_run_demo_writes_a_panel(tmp_path):
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("demo", overrides=[f"output={tmp_path / 'panel.png'}", "image_size=96", "num_poses=20"])
    output = run_demo(cfg)
    image = cv2.imread(str(output))
    assert image is not None and image.shape[0] > 300 and image.shape[1] > 300
    assert [p.name for p in tmp_path.iterdir()] == ["panel.png"]  # no temporary file left behind


def test_console_script_runs_end_to_end(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "imuedge.cli.demo",
            f"hydra.run.dir={tmp_path}",
            "image_size=64",
            "num_poses=10",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "demo_panel.png").is_file()
    assert str(tmp_path / "demo_panel.png") in result.stdout


def test_bad_override_fails_with_the_argument_name(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "imuedge.cli.demo", f"hydra.run.dir={tmp_path}", "kernel_size=64"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode != 0
    assert "kernel_size must be odd" in result.stderr
