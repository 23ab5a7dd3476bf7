"""A new deblurring method is one module and one YAML: nothing in imuedge changes.

The test writes a toy method (a Wiener filter with a learned noise-to-signal ratio) into a
temporary package outside the project and its ``conf/model/toy.yaml`` into a temporary config
folder, then runs it through the console commands as a user would: ``imuedge-train`` (found
through ``hydra.searchpath``), ``imuedge-eval method=checkpoint`` and ``imuedge-predict``, which
find the class from the checkpoint alone.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

BIN = Path(sys.executable).parent

TOY_MODULE = '''
import torch
from imuedge.baselines import wiener_deconv
from imuedge.lit import DeblurModule


class ToyWiener(DeblurModule):
    """A Wiener filter whose noise-to-signal ratio is learned (its log), trained on the MSE."""

    family = "toy_wiener"

    def __init__(self, preset="small", overrides=None, lr=1e-2, weight_decay=0.0, edge_head=None, panel_every=1,
                 initial_nsr=0.1):
        super().__init__(edge_head)  # the base builds self.edge_head
        self.save_hyperparameters()
        self.log_nsr = torch.nn.Parameter(torch.tensor(float(initial_nsr)).log())

    def forward(self, blurred, kernel):
        return [wiener_deconv(blurred, kernel, nsr=self.log_nsr.exp())]

    def evaluation_loss(self, estimates, batch):
        return torch.nn.functional.mse_loss(estimates[-1], batch["sharp"])

    def training_step(self, batch, batch_idx):
        loss = self.evaluation_loss(self(batch["blurred"], batch["kernel"]), batch)
        self.log_training_loss(loss, batch["blurred"].shape[0])
        return loss
'''

TOY_YAML = """\
_target_: toy_method.ToyWiener
preset: small
overrides: {}
lr: 0.05
weight_decay: 0.0
edge_head: ${loss.edge_head}
panel_every: 1
initial_nsr: 0.1
"""

SMALL_DATA = ["data.image_size=64", "data.kernel_size=33", "imu=handshake_mild"]
#: A few-second imuedge-train run in a user's own config folder (the folder and the run's options added).
QUICK_TRAIN = [
    *SMALL_DATA,
    "data.lengths={train: 8, val: 4, test: 4}",
    "threads=1",
    "~callbacks.progress",
    "+trainer.enable_progress_bar=false",
]


def _run(command: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    environment = {**os.environ, "PYTHONPATH": str(cwd), "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [str(BIN / command), *args], cwd=cwd, env=environment, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, f"{command} failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    return result


# Slow (about 30 s: a training, an evaluation and a prediction run): `python -m pytest -m slow`.
@pytest.mark.slow
def test_a_toy_method_from_one_module_and_one_yaml_trains_scores_and_predicts(tmp_path):
    (tmp_path / "toy_method.py").write_text(TOY_MODULE)
    config = tmp_path / "my_conf"
    (config / "model").mkdir(parents=True)
    (config / "model" / "toy.yaml").write_text(TOY_YAML)
    run = tmp_path / "run"

    _run(
        "imuedge-train",
        f"hydra.searchpath=[file://{config}]",
        "model=toy",
        *QUICK_TRAIN,
        "trainer.max_epochs=2",
        f"hydra.run.dir={run}",
        cwd=tmp_path,
    )
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["config"]["model"]["_target_"] == "toy_method.ToyWiener" and metrics["global_step"] == 4
    checkpoint = run / "checkpoints" / "last.ckpt"
    stored = torch.load(checkpoint, weights_only=True)
    assert stored["imuedge_family"] == "toy_wiener" and stored["imuedge_class"] == "toy_method:ToyWiener"
    learned = stored["state_dict"]["log_nsr"].exp().item()
    assert learned != 0.1  # four Adam steps moved it

    results = tmp_path / "results"
    _run(
        "imuedge-eval",
        "method=checkpoint",
        f"checkpoint={checkpoint}",
        "name=toy",
        f"results_dir={results}",
        *SMALL_DATA,
        "data.lengths.test=2",
        "nthresh=5",
        "workers=1",
        f"hydra.run.dir={tmp_path / 'eval'}",
        cwd=tmp_path,
    )
    assert "| toy | checkpoint | deadleaves |" in (results / "results.md").read_text()

    images, kernels, out = tmp_path / "images", tmp_path / "kernels", tmp_path / "out"
    images.mkdir()
    kernels.mkdir()
    gen = torch.Generator().manual_seed(0)
    blurred = torch.rand(48, 40, generator=gen)
    kernel = torch.rand(9, 9, generator=gen)
    kernel /= kernel.sum()
    cv2.imwrite(str(images / "shot.png"), (blurred.numpy() * 255).round().astype(np.uint8))
    np.save(kernels / "shot.npy", kernel.numpy())
    _run(
        "imuedge-predict",
        "--ckpt",
        str(checkpoint),
        "--images",
        str(images),
        "--kernels",
        str(kernels),
        "--out",
        str(out),
        cwd=tmp_path,
    )
    deblurred = cv2.imread(str(out / "shot_deblurred.png"), cv2.IMREAD_UNCHANGED)
    # The written image is the toy method's own output: a Wiener filter at the learned ratio.
    from imuedge.baselines import wiener_deconv

    image = torch.from_numpy(cv2.imread(str(images / "shot.png"), cv2.IMREAD_UNCHANGED) / 255.0).float()
    expected = wiener_deconv(image[None, None], kernel[None, None], nsr=torch.tensor(learned)).clamp(0, 1)
    assert np.abs(deblurred.astype(float) - expected[0, 0].numpy() * 255).max() <= 1.0


LOSS_YAML = """
# A user's own loss setting: the shared keys of loss/base.yaml, changed in one file.
defaults:
  - base
  - _self_
mode: output
balance: true
image_weight: 0.5
tolerance: 1
edge_head:
  low_threshold: 0.15
"""


def test_a_new_loss_setting_is_one_yaml(tmp_path):
    # Issue 38 acceptance: loss/<mine>.yaml in the user's own config folder, nothing in imuedge
    # changes; the model trains with exactly those settings.
    config = tmp_path / "my_conf"
    (config / "loss").mkdir(parents=True)
    (config / "loss" / "mine.yaml").write_text(LOSS_YAML)
    run = tmp_path / "run"
    _run(
        "imuedge-train",
        f"hydra.searchpath=[file://{config}]",
        "loss=mine",
        "model=small",
        "~experiment",  # the main job's experiment sets loss fields of its own (its recipe), over any loss option
        *QUICK_TRAIN,
        "trainer.max_epochs=1",
        "test=false",
        f"hydra.run.dir={run}",
        cwd=tmp_path,
    )
    metrics = json.loads((run / "metrics.json").read_text())
    model = metrics["config"]["model"]
    assert (model["loss"], model["balance"], model["image_weight"], model["tolerance"]) == ("output", True, 0.5, 1)
    assert model["edge_head"]["low_threshold"] == 0.15 and metrics["global_step"] == 2
    stored = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    assert stored["hyper_parameters"]["loss"] == "output" and stored["hyper_parameters"]["image_weight"] == 0.5
