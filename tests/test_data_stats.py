"""imuedge-data-stats: it measures what the presets say about blur and kernel error."""

from __future__ import annotations

import json

from hydra import compose, initialize_config_module

from imuedge.cli.data_stats import run


def _stats(tmp_path, *overrides):
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("data_stats", overrides=[f"output_dir={tmp_path}", "num_traces=300", *overrides])
    run(cfg)
    return json.loads((tmp_path / "data_stats.json").read_text())["summary"]


def test_handshake_blurs_materially_and_paper_values_barely(tmp_path):
    handshake = _stats(tmp_path / "hand")
    assert (tmp_path / "hand" / "data_stats.png").stat().st_size > 10_000
    # The calibrated shake (issue 11): median extent ~29 px, a heavy tail beyond the 129 support.
    assert 15 < handshake["extent_px"]["median"] < 50
    assert 0.6 < handshake["fits_kernel"]["fraction"] < 0.95
    assert handshake["extent_px_in_support"]["max"] <= 64 * 2**0.5  # fits = each axis within ±63 px
    assert handshake["ncc"]["median"] < 0.9  # the error model makes the estimate differ
    mild = _stats(tmp_path / "mild", "imu=handshake_mild")
    assert 3 < mild["extent_px"]["median"] < 20 and mild["fits_kernel"]["fraction"] > 0.99
    paper = _stats(tmp_path / "paper", "imu=paper")
    assert paper["extent_px"]["median"] < 1.0  # the literal §3.4 values: roll only, sub-pixel blur
    assert paper["ncc"]["median"] > 0.95


def test_higher_error_levels_mean_longer_blur_and_worse_kernels(tmp_path):
    one = _stats(tmp_path / "1", "imu=handshake_mild")
    three = _stats(tmp_path / "3", "imu=handshake_mild", "error_level=3")
    assert three["extent_px"]["median"] > 2 * one["extent_px"]["median"]
    assert three["ncc"]["median"] < one["ncc"]["median"]
    assert abs(three["delay_s"]["mean"] - 0.09) < 0.004
