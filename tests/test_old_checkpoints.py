"""Checkpoints written before the one-constructor change still load, as their class, with the same outputs.

``tests/data/old_checkpoints`` (its README says how they were made) holds one checkpoint of each
method family written by commit 07f04c5, when ours took ``model``/``model_overrides``, and their
outputs under that commit's ``load_module``; the shipped ``small.ckpt`` is in the old format too.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from imuedge.lit import DeblurEdgeModule, load_module, module_class
from imuedge.zoo import checkpoint_path

DATA = Path(__file__).parent / "data" / "old_checkpoints"
OUTPUTS = torch.load(DATA / "outputs.pt", weights_only=True)


@pytest.mark.parametrize("family", ["tls", "ircnn", "fdn", "deblurgan_v2"])
def test_an_old_checkpoint_of_every_family_loads_with_its_outputs(family):
    module = load_module(DATA / f"{family}.ckpt")
    assert type(module) is module_class(family) and not module.training
    with torch.no_grad():
        output = module(OUTPUTS["blurred"], OUTPUTS["kernel"])[-1]
    # float32 rounding: the reference outputs were computed with contiguous weights, today's run
    # channels-last, whose convolutions sum in another order (IRCNN's 30 iterations: up to 3e-6); the
    # float64 tests pin the function (tests/test_competitors.py). One convolution's weights 1 % off
    # move IRCNN's, FDN's and DeblurGAN-v2's output by 8e-4 to 1e-2.
    torch.testing.assert_close(output, OUTPUTS[family], rtol=1e-5, atol=1e-5)


def test_old_hyperparameter_names_reach_todays_arguments():
    # Lightning drops stored hyperparameters that __init__ does not take: without the rename the
    # network would be the bare preset, and its weights would not fit it.
    stored = torch.load(DATA / "tls.ckpt", weights_only=True)["hyper_parameters"]
    assert "model_overrides" in stored and "overrides" not in stored
    module = DeblurEdgeModule.load_from_checkpoint(DATA / "tls.ckpt")  # Lightning's own route
    assert module.hparams.preset == "small" and module.hparams.overrides == stored["model_overrides"]
    assert "model" not in module.hparams and len(module.net.stages) == 1
    # An override under the old name wins over the stored value, as under the new one.
    wider = load_module(DATA / "tls.ckpt", model_overrides={**stored["model_overrides"], "padding": 80})
    assert wider.hparams.overrides["padding"] == 80 and wider.net.padding == 80


def test_the_shipped_model_gives_the_outputs_it_gave_before():
    module = load_module(checkpoint_path("small"))
    with torch.no_grad():
        output = module(OUTPUTS["blurred"], OUTPUTS["kernel"])[-1]
    torch.testing.assert_close(output, OUTPUTS["small"], rtol=1e-5, atol=1e-6)
