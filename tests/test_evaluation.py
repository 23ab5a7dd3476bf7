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
    return SyntheticBlurDataset(
        source="deadleaves", split="test", image_size=64, length=3, kernel_size=41, imu="handshake_mild", **kwargs
    )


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
    names = r"\['sharp', 'blurred', 'wiener', 'hl', 'fstep', 'tls', 'checkpoint'\]"
    with pytest.raises(ValueError, match=rf"method must be one of {names}"):
        make_method("unet")
    with pytest.raises(FileNotFoundError, match="checkpoint must name an existing"):
        make_method("checkpoint", checkpoint=str(tmp_path / "none.ckpt"))


def test_cli_rows_accumulate_in_one_results_folder(tmp_path):
    common = [
        f"results_dir={tmp_path}",
        "data.image_size=64",
        "data.kernel_size=41",
        "data.lengths.test=2",
        "nthresh=5",
        "workers=1",
        "imu=handshake_mild",
    ]
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        for method in ("sharp", "blurred"):
            run(compose("eval", overrides=[*common, f"method={method}"]))
    table = (tmp_path / "results.md").read_text()
    assert "| sharp | sharp | deadleaves | test | 1.0 | 1.0 | 2 |" in table and "| blurred |" in table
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


def test_the_fstep_method_is_the_tls_networks_first_step():
    from imuedge.deconv import TLSDeblur
    from imuedge.methods import make_restorer

    generator = torch.Generator().manual_seed(0)
    blurred = torch.rand(2, 1, 48, 40, generator=generator)
    kernel = torch.rand(2, 1, 9, 9, generator=generator)
    kernel = kernel / kernel.sum(dim=(-2, -1), keepdim=True)
    for lam in (0.5, 2.0):
        network = TLSDeblur.from_preset("small", num_iters=1, lambdas=(lam, 0.5)).eval()
        restore = make_restorer("fstep", {"lam": lam})
        with torch.no_grad():
            torch.testing.assert_close(restore(blurred, kernel), network(blurred, kernel)[0], rtol=0, atol=1e-6)
    # The default is the λ⁽⁰⁾ = 0.5 of the recovered-kernel rows; a heavier λ smooths more.
    default, heavy = make_restorer("fstep")(blurred, kernel), make_restorer("fstep", {"lam": 8.0})(blurred, kernel)
    torch.testing.assert_close(default, make_restorer("fstep", {"lam": 0.5})(blurred, kernel), rtol=0, atol=0)
    roughness = [float((image[..., 1:] - image[..., :-1]).abs().mean()) for image in (default, heavy)]
    assert roughness[1] < roughness[0]


def test_the_detector_scale_is_a_setting_and_every_row_records_it():
    from imuedge.evaluation import detector_kernel_size, detector_scale, edge_map, result_row, unit_step_magnitude

    assert detector_kernel_size(1.0) == 5 and detector_kernel_size(2.0) == 13 and detector_kernel_size(1.5) == 11
    # A Gaussian-smoothed unit step's steepest slope is 1 / (σ √(2π)); Kornia's Sobel reads 8 × slope.
    for sigma in (2.0, 3.0):
        assert unit_step_magnitude(sigma) * sigma * np.sqrt(2 * np.pi) / 8 == pytest.approx(1.0, abs=0.07)
    assert detector_scale(1.0) == 2.59  # the committed rows' protocol
    step = torch.zeros(1, 1, 64, 64)
    step[..., 32:] = 1
    for sigma in (1.0, 2.0):
        assert edge_map(step, edge_sigma=sigma).max() == pytest.approx(1.0, abs=0.01)  # a unit step reads 1 at any σ
    # Texture: a coarser detector finds less of it.
    texture = torch.rand(1, 1, 64, 64, generator=torch.Generator().manual_seed(1))
    assert edge_map(texture, edge_sigma=2.0).mean() < edge_map(texture, edge_sigma=1.0).mean()
    dataset = _tiny()
    summary, extra = evaluate_method(
        dataset, make_method("blurred"), nthresh=5, workers=1, progress=False, edge_sigma=2
    )
    row = result_row("blurred", "blurred", dataset, summary, extra)
    assert (row["edge_sigma"], row["edge_kernel_size"], row["kernel_source"]) == (2.0, 13, "estimated")
    with pytest.raises(ValueError, match="edge_sigma must be a finite number > 0"):
        edge_map(step, edge_sigma=0.0)
    with pytest.raises(ValueError, match="edge_kernel_size must be odd"):
        edge_map(step, edge_sigma=2.0, edge_kernel_size=12)
