"""Training system: configs, fast runs of every loss, sweeps, DDP on CPU, checkpoints, resume, bad config."""

from __future__ import annotations

import importlib.util
import inspect
import json
import subprocess
import sys
from pathlib import Path

import lightning as L
import pytest
import torch
from helpers import TINY_TRAIN
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import MissingConfigException
from hydra.utils import get_class, instantiate
from omegaconf import open_dict
from tools.collect_multirun import collect  # experiments/ is on pytest's pythonpath (pyproject)

from imuedge.cli.train_job import build_module, build_trainer, train
from imuedge.lit import DeblurEdgeModule
from imuedge.paths import bsds500_root

ROOT = Path(__file__).resolve().parents[1]

TINY = TINY_TRAIN
OPTIONS = {
    "data": ["deadleaves", "bsds500"],
    "imu": ["paper", "handshake", "handshake_mild"],
    "model": ["small", "ours_cpu", "ours_cpu_nobn", "paper", "ircnn", "fdn", "deblurgan_v2"],
    "loss": ["none", "output", "all", "tolerant"],
    "trainer": ["cpu", "gpu", "ddp", "ddp_sim"],
    "logger": ["csv", "tensorboard"],
    "experiment": [
        "demo",
        "paper",
        "ablation",
        "table2_cpu",
        "competitors",
        "bsds_cpu",
        "paper_table1",
        "paper_stages",
    ],
}


# Options that need an extra of pyproject (dev installs both): skipped without it.
SUBMITIT = "hydra_plugins.hydra_submitit_launcher"
NEEDS_EXTRA = {
    ("logger", "tensorboard"): "tensorboard",
    ("experiment", "paper_table1"): SUBMITIT,
    ("experiment", "paper_stages"): SUBMITIT,
    ("launcher", "joblib"): "hydra_plugins.hydra_joblib_launcher",
    ("launcher", "submitit_slurm"): SUBMITIT,
    ("launcher", "slurm"): SUBMITIT,
}


def _needs_extra(group: str, option: str) -> None:
    if (group, option) in NEEDS_EXTRA:
        pytest.importorskip(NEEDS_EXTRA[group, option], reason=f"{group}={option} needs an extra (install .[dev])")


def _compose(tmp_path: Path, *overrides: str):
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("train", overrides=[*overrides], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.output_dir = str(tmp_path)
    return cfg


@pytest.mark.parametrize(("group", "option"), [(g, o) for g, opts in OPTIONS.items() for o in opts])
def test_every_group_option_composes_and_instantiates(tmp_path, group, option):
    _needs_extra(group, option)
    cfg = _compose(tmp_path, f"{group}={option}")
    build_module(cfg)  # the model and loss groups
    if cfg.data.source == "deadleaves" or (bsds500_root() / "data" / "images").is_dir():
        instantiate(cfg.data, _convert_="all")
    trainer_args = dict(cfg.trainer)
    if trainer_args["accelerator"] == "cpu":
        build_trainer(cfg)
    else:  # no GPU here: check that every key is a Trainer argument
        accepted = inspect.signature(get_class(trainer_args.pop("_target_"))).parameters
        assert set(trainer_args) <= set(accepted)
    for node in (cfg.get("logger") or {}).values():
        instantiate(node)


@pytest.mark.parametrize(("experiment", "jobs"), [("paper_table1", 9), ("paper_stages", 6)])
def test_paper_suite_sweeps_expand_to_one_composable_job_per_point(tmp_path, experiment, jobs):
    import itertools

    _needs_extra("experiment", experiment)

    cfg = _compose(tmp_path, f"experiment={experiment}")
    assert cfg.hydra.mode.name == "MULTIRUN" and cfg.hydra.launcher.gpus_per_node == cfg.trainer.devices == 1
    params = {key: str(values).split(",") for key, values in cfg.hydra.sweeper.params.items()}
    points = [dict(zip(params, values, strict=True)) for values in itertools.product(*params.values())]
    assert len(points) == jobs
    for point in points:
        job = _compose(tmp_path, f"experiment={experiment}", *(f"{key}={value}" for key, value in point.items()))
        assert job.model.preset == "paper" and job.data.source == "bsds500"
        if "seed" in point:
            assert (job.loss.mode, job.seed, job.data.seed) == (point["loss"], int(point["seed"]), int(point["seed"]))
        else:
            assert job.model.overrides.num_iters == int(point["++model.overrides.num_iters"])
    assert len(build_module(job).net.stages) == (6 if experiment == "paper_stages" else 4)


@pytest.mark.parametrize("launcher", ["basic", "joblib", "submitit_slurm", "slurm"])
def test_launchers_compose(tmp_path, launcher):
    _needs_extra("launcher", launcher)
    cfg = _compose(tmp_path, f"hydra/launcher={launcher}")
    assert get_class(cfg.hydra.launcher._target_)
    if launcher == "slurm":
        assert cfg.hydra.launcher.tasks_per_node == 1 and cfg.hydra.launcher.timeout_min == 1440


@pytest.mark.parametrize("loss", ["none", "output", "all"])
def test_fast_dev_run_trains_every_loss(tmp_path, loss):
    cfg = _compose(tmp_path, *TINY, f"loss={loss}", "+trainer.fast_dev_run=true")
    result = train(cfg)
    assert result["test"]["test/loss"] > 0
    assert json.loads((tmp_path / "metrics.json").read_text())["config"]["loss"]["mode"] == loss


def test_multirun_over_the_three_losses(tmp_path):
    command = [
        sys.executable,
        "-m",
        "imuedge.cli.train",
        "-m",
        "loss=none,output,all",
        *TINY,
        "+trainer.fast_dev_run=true",
        f"hydra.sweep.dir={tmp_path}",
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    rows = collect(tmp_path)
    assert sorted(r["overrides"].split()[0] for r in rows) == ["loss=all", "loss=none", "loss=output"]
    assert all(r["test/loss"] > 0 for r in rows)


def test_ddp_sim_completes_a_tiny_fit(tmp_path):
    cfg = _compose(
        tmp_path, *TINY, "trainer=ddp_sim", "+trainer.max_steps=1", "test=false", "+trainer.limit_val_batches=1"
    )
    train(cfg)
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()


def test_a_budget_stop_between_validations_still_saves_the_last_step(tmp_path):
    # 2 steps per epoch, validation at each epoch end, stopped by max_steps=3 in the second epoch
    # (max_time stops the same way): last.ckpt must hold step 3, not step 2, and no partial file.
    cfg = _compose(tmp_path, *TINY, "trainer.max_epochs=5", "+trainer.max_steps=3", "test=false")
    result = train(cfg)
    saved = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=True)
    assert result["global_step"] == 3 and saved["global_step"] == 3
    assert not list((tmp_path / "checkpoints").glob("*.partial"))


def _fixed_input():
    gen = torch.Generator().manual_seed(0)
    kernel = torch.rand(1, 1, 9, 9, generator=gen)
    return torch.rand(1, 1, 48, 48, generator=gen), kernel / kernel.sum()


def test_checkpoint_reloads_with_defaults_and_same_outputs(tmp_path):
    cfg = _compose(tmp_path, *TINY, "test=false")
    train(cfg)
    checkpoint = tmp_path / "checkpoints" / "last.ckpt"
    reloaded = DeblurEdgeModule.load_from_checkpoint(checkpoint)  # Lightning's defaults: weights_only
    saved = torch.load(checkpoint, weights_only=True)
    module = build_module(cfg)
    module.load_state_dict(saved["state_dict"])
    module.eval()
    reloaded.eval()
    blurred, kernel = _fixed_input()
    with torch.no_grad():
        for a, b in zip(reloaded(blurred, kernel), module(blurred, kernel), strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=0)
    # The main job's model=ours_cpu, with TINY's stage count added.
    assert reloaded.hparams.loss == "all" and reloaded.hparams.overrides == {
        "learn_lambdas": True,
        "padding": 64,
        "lambdas": [2.0, 0.5],
        "num_iters": 2,
    }


def test_resumed_run_ends_with_the_weights_of_an_uninterrupted_one(tmp_path):
    straight = _compose(tmp_path / "straight", *TINY, "trainer.max_epochs=2", "test=false")
    train(straight)
    first = _compose(tmp_path / "resumed", *TINY, "trainer.max_epochs=1", "test=false")
    train(first)
    last = tmp_path / "resumed" / "checkpoints" / "last.ckpt"
    second = _compose(tmp_path / "resumed", *TINY, "trainer.max_epochs=2", "test=false", f"ckpt_path={last}")
    train(second)
    a = torch.load(tmp_path / "straight" / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
    b = torch.load(last, weights_only=True)["state_dict"]
    assert torch.load(last, weights_only=True)["global_step"] == 4
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=0, atol=0, msg=name)


def test_unknown_loss_lists_the_valid_ones(tmp_path):
    with pytest.raises(ValueError, match=r"loss must be one of \['none', 'output', 'all'\], got 'edges'"):
        build_module(_compose(tmp_path, "loss.mode=edges"))
    with pytest.raises(MissingConfigException, match="Could not find 'loss/edges'") as error:
        _compose(tmp_path, "loss=edges")
    assert all(name in str(error.value) for name in ("none", "output", "all"))


def test_a_model_yaml_with_a_bad_target_or_argument_is_one_line(tmp_path):
    with pytest.raises(ValueError, match=r"^model._target_='imuedge.lit.NoSuchModule' does not import here"):
        build_module(_compose(tmp_path, "model._target_=imuedge.lit.NoSuchModule"))
    with pytest.raises(ValueError, match=r"^model._target_='builtins.dict' is not an imuedge.lit.DeblurModule"):
        build_module(_compose(tmp_path, "model._target_=builtins.dict"))
    with pytest.raises(TypeError, match="unexpected keyword argument 'learning_rate'"):
        build_module(_compose(tmp_path, "+model.learning_rate=0.1"))


def test_missing_bsds_root_says_where_it_looked(tmp_path):
    cfg = _compose(tmp_path, "data=bsds500", f"data.root={tmp_path / 'nowhere'}")
    with pytest.raises(FileNotFoundError, match=r"BSDS500 not found at .*nowhere.*IMUEDGE_BSDS500"):
        instantiate(cfg.data, _convert_="all").setup("fit")


def test_seeded_runs_are_reproducible(tmp_path):
    L.seed_everything(0)
    one = train(_compose(tmp_path / "a", *TINY, "test=false"))["fit"]
    two = train(_compose(tmp_path / "b", *TINY, "test=false"))["fit"]
    assert one["val/loss"] == two["val/loss"]


def test_predict_writes_deblurred_images_and_edges(tmp_path):
    import cv2
    import numpy as np

    from imuedge.cli.predict import main as predict_main

    train(_compose(tmp_path / "run", *TINY, "test=false"))
    images, kernels, out = tmp_path / "images", tmp_path / "kernels", tmp_path / "out"
    images.mkdir()
    kernels.mkdir()
    blurred, kernel = _fixed_input()
    cv2.imwrite(str(images / "shot.png"), (blurred[0, 0].numpy() * 255).astype(np.uint8))
    np.save(kernels / "shot.npy", kernel[0, 0].numpy())
    predict_main(
        [
            "--ckpt",
            str(tmp_path / "run" / "checkpoints" / "last.ckpt"),
            "--images",
            str(images),
            "--kernels",
            str(kernels),
            "--out",
            str(out),
        ]
    )
    for suffix in ("deblurred", "edges", "edge_probability"):
        written = cv2.imread(str(out / f"shot_{suffix}.png"), cv2.IMREAD_UNCHANGED)
        assert written.shape == (48, 48)
    assert set(np.unique(cv2.imread(str(out / "shot_edges.png"), 0))) <= {0, 255}
    (kernels / "shot.npy").unlink()
    with pytest.raises(SystemExit):
        predict_main(
            [
                "--ckpt",
                str(tmp_path / "run" / "checkpoints" / "last.ckpt"),
                "--images",
                str(images),
                "--kernels",
                str(kernels),
                "--out",
                str(out),
            ]
        )


def test_loss_groups_share_one_base_and_tolerant_is_the_spelled_out_recipe():
    from omegaconf import OmegaConf

    long_form = ["loss.edge_head.soft=gradient", "loss.balance=true", "loss.tolerance=2", "loss.image_weight=1000.0"]
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        loss = {
            name: OmegaConf.to_container(compose("train", overrides=["experiment=bsds_cpu", f"loss={name}"]).loss)
            for name in ("none", "output", "all", "tolerant")
        }
        spelled = compose("train", overrides=["experiment=bsds_cpu", "loss=all", *long_form]).loss
    assert {name: value.pop("mode") for name, value in loss.items()} == {
        "none": "none",
        "output": "output",
        "all": "all",
        "tolerant": "all",
    }
    assert loss["none"] == loss["output"] == loss["all"] != loss["tolerant"]
    assert {**loss["tolerant"], "mode": "all"} == OmegaConf.to_container(spelled)


def test_a_missing_extra_is_named_with_its_install_command(monkeypatch):
    from hydra.errors import MissingConfigException

    from imuedge.cli import settings
    from imuedge.cli.errors import describe_override_error

    # What Hydra raises for hydra/launcher=joblib when the plugin is not installed.
    error = MissingConfigException(
        "Could not find 'hydra/launcher/joblib'\n\nAvailable options:\n\tbasic",
        "hydra/launcher/joblib",
        options=["basic"],
    )
    assert describe_override_error(error, "train") == (
        "hydra/launcher=joblib needs the launcher plugins: pip install 'imuedge[launchers]'"
    )
    # experiment=paper_table1 without the plugin: its launcher cannot be loaded.
    error = MissingConfigException("In 'hydra/launcher/slurm': Could not load 'hydra/launcher/submitit_slurm'.", "x")
    assert describe_override_error(error, "train").startswith("hydra/launcher=submitit_slurm needs the launcher")
    error = MissingConfigException("Could not find 'loss/edges'", "loss/edges", options=["all", "none"])
    assert describe_override_error(error, "train") == "loss=edges: no such option; choose one of all, none"
    cfg = _compose(Path("."), "logger=tensorboard")
    if importlib.util.find_spec("tensorboard"):
        settings.check_logger(cfg.logger)  # installed (the dev extra): no error
    monkeypatch.setattr("importlib.util.find_spec", lambda name: None)
    with pytest.raises(ValueError, match=r"^logger=tensorboard needs TensorBoard: pip install 'imuedge\[tensorboard\]"):
        settings.check_logger(cfg.logger)
    settings.check_logger(_compose(Path("."), "logger=csv").logger)  # the default needs nothing


def test_adam_is_fused_on_cpu_and_steps_as_the_plain_loop():
    from imuedge.lit import adam

    torch.manual_seed(0)
    weights = [
        torch.randn(5, 3, dtype=torch.float64, requires_grad=True),
        torch.randn(4, dtype=torch.float64, requires_grad=True),
    ]
    copies = [w.detach().clone().requires_grad_() for w in weights]
    fused = adam([{"params": weights[:1]}, {"params": weights[1:], "lr": 1e-2}], lr=1e-3, weight_decay=1e-4)
    plain = torch.optim.Adam(
        [{"params": copies[:1]}, {"params": copies[1:], "lr": 1e-2}], lr=1e-3, weight_decay=1e-4, foreach=False
    )
    assert fused.defaults["fused"] and not plain.defaults["fused"]
    for step in range(3):
        for group in (weights, copies):
            for w in group:
                w.grad = torch.full_like(w, 0.5 * (step + 1)) + w.detach()
        fused.step()
        plain.step()
    for w, c in zip(weights, copies, strict=True):
        torch.testing.assert_close(w, c, rtol=0, atol=1e-12)


def test_the_edge_heads_detector_scale_is_a_loss_setting():
    from imuedge.evaluation import unit_step_magnitude

    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        default = build_module(compose("train", overrides=["experiment=bsds_cpu"]))
        coarse = build_module(
            compose(
                "train", overrides=["experiment=bsds_cpu", "loss.edge_head.sigma=2.0", "loss.edge_head.kernel_size=13"]
            )
        )
    assert (default.edge_head.sigma, default.edge_head.kernel_size) == ((1.0, 1.0), (5, 5))  # Kornia's, the protocol
    assert (coarse.edge_head.sigma, coarse.edge_head.kernel_size) == ((2.0, 2.0), (13, 13))
    # The loss's head and the evaluation's detector read a unit step alike at σ = 2.
    step = torch.zeros(1, 1, 64, 64)
    step[..., 32:] = 1
    magnitude, _ = coarse.edge_head._canny(step)
    assert float(magnitude.max()) == pytest.approx(unit_step_magnitude(2.0), rel=1e-4)


def test_training_can_start_from_saved_network_weights(tmp_path):
    # model.init_weights: a fit from a checkpoint of ours, or from a TLSDeblur state dict, starts at
    # those weights (lr 0: Adam moves nothing, so the parameters it ends with are the ones it read);
    # a resumed run does not read the file again, and a missing file is named.
    train(_compose(tmp_path / "source", *TINY, "trainer.max_epochs=1", "test=false"))
    source = tmp_path / "source" / "checkpoints" / "last.ckpt"
    stored = torch.load(source, weights_only=True)["state_dict"]
    network = {name[len("net.") :]: value for name, value in stored.items() if name.startswith("net.")}
    torch.save(network, tmp_path / "network.pt")
    fresh = {name: value for name, value in build_module(_compose(tmp_path / "x", *TINY)).net.named_parameters()}
    assert any(not torch.equal(fresh[name], network[name]) for name in fresh)  # a fresh start differs
    for label, weights in (("ckpt", source), ("pt", tmp_path / "network.pt")):
        run = tmp_path / label
        train(
            _compose(run, *TINY, "trainer.max_epochs=1", "test=false", "model.lr=0.0", f"model.init_weights={weights}")
        )
        ended = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
        for name in fresh:  # the parameters; batch norm's running statistics move even at lr 0
            torch.testing.assert_close(ended[f"net.{name}"], network[name], rtol=0, atol=0, msg=f"{label}: {name}")
    (tmp_path / "network.pt").unlink()
    last = tmp_path / "pt" / "checkpoints" / "last.ckpt"
    resumed = _compose(
        tmp_path / "pt",
        *TINY,
        "trainer.max_epochs=2",
        "test=false",
        "model.lr=0.0",
        f"model.init_weights={tmp_path / 'network.pt'}",
        f"ckpt_path={last}",
    )
    train(resumed)
    assert torch.load(last, weights_only=True)["global_step"] > 2
    missing = _compose(tmp_path / "missing", *TINY, "test=false", f"model.init_weights={tmp_path / 'network.pt'}")
    with pytest.raises(FileNotFoundError, match="init_weights must name an existing weights file"):
        train(missing)
