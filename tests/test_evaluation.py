"""imuedge-eval: the evaluation protocol, its results folder, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module

from imuedge.cli.evaluate import run
from imuedge.data import SyntheticBlurDataset
from imuedge.evaluation import edge_map, evaluate_method, make_method


def _tiny(**kwargs) -> SyntheticBlurDataset:
    return SyntheticBlurDataset(source="deadleaves", split="test", image_size=64, length=3, kernel_size=41,
                                imu="handshake_mild", **kwargs)  # fmt: skip


def test_edge_map_reads_the_contrast_of_a_step():
    image = torch.zeros(1, 1, 32, 32)
    image[..., 16:] = 0.6
    values = edge_map(image)
    assert values.max() == pytest.approx(0.6, abs=0.05)
    assert (values > 0.05).sum(axis=1).max() <= 2  # thin: one or two columns per row after NMS


def test_sharp_beats_blurred_and_is_not_shifted():
    dataset = _tiny()
    sharp, sharp_extra = evaluate_method(dataset, make_method("sharp"), nthresh=9, workers=1, progress=False)
    blurred, blurred_extra = evaluate_method(dataset, make_method("blurred"), nthresh=9, workers=1, progress=False)
    assert sharp.ods_f > blurred.ods_f + 0.05
    assert np.allclose(sharp_extra["shifts"], 0)
    assert sharp_extra["psnr"] == pytest.approx(100.0) and blurred_extra["psnr"] < 40
    assert len(sharp.names) == 3


def test_bad_method_and_checkpoint_are_named(tmp_path):
    names = r"\['sharp', 'blurred', 'wiener', 'hl', 'tls', 'checkpoint'\]"
    with pytest.raises(ValueError, match=rf"method must be one of {names}"):
        make_method("unet")
    with pytest.raises(FileNotFoundError, match="checkpoint must name an existing"):
        make_method("checkpoint", checkpoint=str(tmp_path / "none.ckpt"))


def test_cli_rows_accumulate_in_one_results_folder(tmp_path):
    common = [f"results_dir={tmp_path}", "data.image_size=64", "data.kernel_size=41", "data.lengths.test=2",
              "nthresh=5", "workers=1", "imu=handshake_mild"]  # fmt: skip
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        for method in ("sharp", "blurred"):
            run(compose("eval", overrides=[*common, f"method={method}"]))
    table = (tmp_path / "results.md").read_text()
    assert "| sharp | sharp | deadleaves | test | 1.0 | 2 |" in table and "| blurred |" in table
    stored = json.loads((tmp_path / "blurred.json").read_text())
    assert len(stored["summary"]["recall"]) == 5
    for name in ("pr_curves.png", "sharp_example.png", "blurred_example.png", "results.csv"):
        assert (tmp_path / name).stat().st_size > 0
    # Another job writing into the same folder leaves a hidden, half-written temporary row: ignored.
    (tmp_path / ".wiener.json.tmp123.json").write_text("")
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        run(compose("eval", overrides=[*common, "method=wiener"]))
    assert "| wiener |" in (tmp_path / "results.md").read_text()
    # Another JSON file kept in the folder (not a row) is left out of the table, with a warning.
    (tmp_path / "notes.json").write_text(json.dumps({"steps": 800}))
    with pytest.warns(UserWarning, match="notes.json: not an imuedge-eval row"):
        with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
            run(compose("eval", overrides=[*common, "method=hl", "name=hl"]))
    table = (tmp_path / "results.md").read_text()
    assert "| hl |" in table and "notes" not in table
