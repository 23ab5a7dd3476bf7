"""Competing methods through the project's own commands: imuedge-train → checkpoint → imuedge-eval.

Every learned row of the paper's Table 2 (IRCNN, FDN, DeblurGAN-v2) is trained by ``imuedge-train
model=<family>`` and scored by ``imuedge-eval method=checkpoint`` with the same alignment, Canny
protocol and benchmark as the other rows. The faithfulness tests of each method are in
``test_ircnn.py``, ``test_fdn.py`` and ``test_deblurgan_v2.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict

from imuedge.cli.evaluate import run as evaluate
from imuedge.cli.predict import predict_folder
from imuedge.cli.train_job import build_module, train
from imuedge.competitors import FDN, DeblurGANv2Generator, DoubleScaleDiscriminator, IRCNNDeblur
from imuedge.lit import MODULE_FAMILIES, DeblurModule, load_module, module_class

COMPETITORS = ["ircnn", "fdn", "deblurgan_v2"]
# Small images, few items, and each method's cheapest settings, so each run takes seconds.
TINY = [
    "data.image_size=64",
    "data.kernel_size=33",
    "imu=handshake_mild",  # the calibrated shake needs kernel_size 129
    "data.lengths={train: 8, val: 4, test: 4}",
    "data.batch_size=4",
    "data.eval_batch_size=4",
    "~callbacks.progress",
    "+trainer.enable_progress_bar=false",
]
CHEAP = {
    "ircnn": ["+model.overrides.num_iters=4"],
    "fdn": ["+model.overrides.num_stages=2", "model.greedy_steps=1"],
    "deblurgan_v2": [],
}


def _compose(name: str, *overrides: str, output: Path | None = None):
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose(name, overrides=[*overrides], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    if output is not None:
        with open_dict(cfg):
            cfg.paths.output_dir = str(output)
    return cfg


@pytest.mark.parametrize("family", COMPETITORS)
def test_family_maps_to_its_module_class(family):
    cls = module_class(family)
    assert issubclass(cls, DeblurModule) and cls.family == family
    assert MODULE_FAMILIES[family].endswith(cls.__name__)


def test_unknown_family_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"family must be one of \['tls', 'ircnn', 'fdn', 'deblurgan_v2'\], got 'gan'"):
        module_class("gan")


@pytest.mark.parametrize("family", COMPETITORS)
@pytest.mark.parametrize("preset", ["small", "paper"])
def test_both_sizes_compose_and_build(tmp_path, family, preset):
    cfg = _compose("train", f"model={family}", f"model.preset={preset}", output=tmp_path)
    module = build_module(cfg)
    assert type(module) is module_class(family) and module.hparams.preset == preset


def test_paper_sizes_are_larger_than_small_ones(tmp_path):
    for family in COMPETITORS:
        sizes = {}
        for preset in ("small", "paper"):
            module = build_module(_compose("train", f"model={family}", f"model.preset={preset}", output=tmp_path))
            sizes[preset] = sum(p.numel() for p in module.parameters())
        assert sizes["paper"] > 2 * sizes["small"], (family, sizes)


@pytest.mark.parametrize("family", COMPETITORS)
def test_fast_dev_run_through_imuedge_train(tmp_path, family):
    cfg = _compose("train", f"model={family}", *TINY, *CHEAP[family], "+trainer.fast_dev_run=true", output=tmp_path)
    result = train(cfg)
    assert torch.isfinite(torch.tensor(result["test"]["test/loss"]))
    assert 0 < result["test"]["test/psnr"] < 100
    target = json.loads((tmp_path / "metrics.json").read_text())["config"]["model"]["_target_"]
    assert target == MODULE_FAMILIES[family].replace(":", ".")


@pytest.mark.parametrize("family", COMPETITORS)
def test_checkpoint_reloads_and_runs_through_imuedge_eval(tmp_path, family):
    run = tmp_path / "run"
    cfg = _compose(
        "train",
        f"model={family}",
        *TINY,
        *CHEAP[family],
        "trainer.max_epochs=1",
        "+trainer.max_steps=2",
        "+trainer.limit_val_batches=1",
        "test=false",
        output=run,
    )
    train(cfg)
    checkpoint = run / "checkpoints" / "last.ckpt"
    module = load_module(checkpoint)
    assert type(module) is module_class(family) and not module.training
    saved = torch.load(checkpoint, weights_only=True)
    fresh = build_module(cfg).eval()
    fresh.load_state_dict(saved["state_dict"])
    gen = torch.Generator().manual_seed(0)
    blurred, kernel = torch.rand(1, 1, 48, 40, generator=gen), torch.rand(1, 1, 9, 9, generator=gen)
    kernel = kernel / kernel.sum()
    with torch.no_grad():
        for a, b in zip(module(blurred, kernel), fresh(blurred, kernel), strict=True):
            assert a.shape == blurred.shape
            torch.testing.assert_close(a, b, rtol=0, atol=0)
    results = tmp_path / "results"
    eval_cfg = _compose(
        "eval",
        "method=checkpoint",
        f"checkpoint={checkpoint}",
        f"name={family}",
        f"results_dir={results}",
        "data.image_size=64",
        "data.kernel_size=33",
        "imu=handshake_mild",
        "data.lengths.test=2",
        "nthresh=5",
        "workers=1",
    )
    row = evaluate(eval_cfg)
    assert row["name"] == family and row["images"] == 2 and 0 <= row["ODS"] <= 1 and row["PSNR"] > 5
    assert f"| {family} | checkpoint | deadleaves |" in (results / "results.md").read_text()
    assert (results / f"{family}_example.png").stat().st_size > 0
    # imuedge-predict takes any family's checkpoint too (the blind one ignores the kernel file).
    images, kernels = tmp_path / "images", tmp_path / "kernels"
    images.mkdir()
    kernels.mkdir()
    cv2.imwrite(str(images / "shot.png"), (blurred[0, 0].numpy() * 255).astype(np.uint8))
    np.save(kernels / "shot.npy", kernel[0, 0].numpy())
    written = predict_folder(checkpoint, images, kernels, tmp_path / "out")
    assert cv2.imread(str(written[0]), cv2.IMREAD_UNCHANGED).shape == (48, 40)


def test_eval_can_replace_a_stored_inference_setting(tmp_path):
    """IRCNN's last denoiser level only acts at inference: imuedge-eval tunes it without retraining."""
    run = tmp_path / "run"
    train(
        _compose(
            "train",
            "model=ircnn",
            *TINY,
            *CHEAP["ircnn"],
            "trainer.max_epochs=1",
            "+trainer.max_steps=1",
            "+trainer.limit_val_batches=1",
            "test=false",
            output=run,
        )
    )
    checkpoint = run / "checkpoints" / "last.ckpt"
    assert load_module(checkpoint).net.schedule()[0][-1].item() == pytest.approx(2.55)
    assert load_module(checkpoint, final_sigma=10.0).net.schedule()[0][-1].item() == pytest.approx(10.0)
    eval_cfg = _compose(
        "eval",
        "method=checkpoint",
        f"checkpoint={checkpoint}",
        "name=ircnn_s10",
        f"results_dir={tmp_path / 'results'}",
        "data.image_size=64",
        "data.kernel_size=33",
        "imu=handshake_mild",
        "data.lengths.test=1",
        "nthresh=5",
        "workers=1",
        "+checkpoint_overrides.final_sigma=10",
    )
    assert evaluate(eval_cfg)["checkpoint_overrides"] == {"final_sigma": 10}


def test_the_competitor_networks_import_without_lightning():
    # The networks are plain nn.Modules; only their LightningModules (imuedge.competitors.training) need Lightning.
    code = (
        "import sys, imuedge.competitors as c; from imuedge.competitors import FDN, IRCNNDeblur, DeblurGANv2Generator; "
        "assert not any(m == 'lightning' or m.startswith('lightning.') for m in sys.modules), 'lightning imported'; "
        "assert c.FDNModule.family == 'fdn' and 'lightning' in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


_KERNEL = torch.full((2, 1, 5, 5), 1 / 25)
#: Each competitor network's small preset and a call of it on an image batch.
SMALL_NETWORKS = {
    "fdn": (lambda: FDN.from_preset("small"), lambda net, x: net(x, _KERNEL.to(x), 0.01)),
    "ircnn": (lambda: IRCNNDeblur.from_preset("small", num_iters=3), lambda net, x: net(x, _KERNEL.to(x), 0.01)),
    "deblurgan_v2": (lambda: DeblurGANv2Generator.from_preset("small"), lambda net, x: net(x)),
    "discriminator": (lambda: DoubleScaleDiscriminator.from_preset("small"), lambda net, x: net(x)),
}


@pytest.mark.parametrize("name", list(SMALL_NETWORKS))
def test_competitor_networks_keep_channels_last_weights_and_compute_the_contiguous_function(name):
    # Every method's convolutions run channels-last (imuedge.nets.init.channels_last), so that budget
    # comparisons are not decided by layout; the values and gradients are those of contiguous weights.
    build, run = SMALL_NETWORKS[name]
    torch.manual_seed(0)
    net = build().double()
    convolutions = [p for p in net.parameters() if p.dim() == 4]
    assert convolutions and all(p.is_contiguous(memory_format=torch.channels_last) for p in convolutions)
    reference = build().double()
    reference.load_state_dict(net.state_dict())
    assert all(p.is_contiguous(memory_format=torch.channels_last) for p in reference.parameters() if p.dim() == 4)
    reference.to(memory_format=torch.contiguous_format)
    assert not all(p.is_contiguous(memory_format=torch.channels_last) for p in reference.parameters() if p.dim() == 4)
    x = torch.rand(2, 1, 40, 40, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    outputs, expected = run(net, x), run(reference, x)
    for a, b in zip(outputs, expected, strict=True):
        torch.testing.assert_close(a, b, atol=1e-10, rtol=0)
    sum(o.square().sum() for o in outputs).backward()
    sum(o.square().sum() for o in expected).backward()
    for (key, a), b in zip(net.named_parameters(), reference.parameters(), strict=True):
        if a.grad is not None or b.grad is not None:
            torch.testing.assert_close(a.grad, b.grad, atol=1e-9, rtol=1e-9, msg=key)
