"""The work of ``imuedge-train`` (train, validate, test one configured job), imported once its arguments are checked.

Writes into the run folder (printed at the end): ``checkpoints/`` (best and ``last.ckpt``),
``csv/`` or ``tensorboard/`` logs with example panels, and ``metrics.json`` (validation and test
metrics, checkpoint paths, wall time).
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from imuedge.cli.console import print_training_summary
from imuedge.io import atomic_path
from imuedge.lit import build_module, read_checkpoint
from imuedge.threads import apply_threads

log = logging.getLogger(__name__)


def _in_multirun() -> bool:
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def build_trainer(cfg: DictConfig) -> L.Trainer:
    trainer_cfg = OmegaConf.to_container(cfg.trainer, resolve=True)
    if trainer_cfg.get("strategy") == "ddp" and _in_multirun():
        # Plain DDP re-launches sys.argv with hydra.run.dir=..., which breaks inside a sweep
        # (hydra#2070, Lightning#11300); ddp_spawn keeps every rank in this job's process tree.
        log.warning("trainer.strategy=ddp inside a Hydra multirun: using ddp_spawn instead")
        trainer_cfg["strategy"] = "ddp_spawn"
    callbacks = [instantiate(c) for c in (cfg.get("callbacks") or {}).values()]
    loggers = [instantiate(c) for c in (cfg.get("logger") or {}).values()]
    return instantiate(trainer_cfg, callbacks=callbacks, logger=loggers or False)


def save_final_checkpoint(trainer: L.Trainer, dirpath: str | Path) -> Path:
    """Write ``last.ckpt`` as training ends, whatever stopped it.

    The ``last`` callback writes after each validation only, so a run stopped by
    ``trainer.max_time`` (the wall-clock budgets) or ``max_steps`` between two validations would
    lose its last steps. Every rank calls Lightning's ``save_checkpoint`` (rank 0 writes) into a
    ``.partial`` file that is moved onto ``last.ckpt`` only when complete.
    """
    final = Path(dirpath) / "last.ckpt"
    partial = final.with_name(".last.ckpt.partial")
    trainer.save_checkpoint(partial, weights_only=False)  # the whole state: a run resumes from it
    if trainer.is_global_zero:
        os.replace(partial, final)
    trainer.strategy.barrier("save_final_checkpoint")
    return final


def _scalars(metrics: dict) -> dict[str, float]:
    return {k: float(v) for k, v in metrics.items() if torch.is_tensor(v) and v.numel() == 1 or isinstance(v, float)}


def train(cfg: DictConfig) -> dict:
    """Run one configured job; returns the metrics it wrote to ``metrics.json``."""
    start = time.perf_counter()
    threads = apply_threads(cfg.get("threads", "auto"))
    if cfg.ckpt_path:
        read_checkpoint(cfg.ckpt_path)  # a file that is not a checkpoint: one line naming it, before Lightning
    L.seed_everything(cfg.seed, workers=True)
    datamodule = instantiate(cfg.data, _convert_="all")
    module = build_module(cfg)
    trainer = build_trainer(cfg)
    output = Path(cfg.paths.output_dir)
    job_keys = [key for key in cfg if key != "hydra"]  # composed in tests with return_hydra_config
    result: dict = {}
    if cfg.train:
        trainer.fit(
            module, datamodule=datamodule, ckpt_path=cfg.ckpt_path, weights_only=True
        )  # tensors and plain data only
        result["fit"] = _scalars(trainer.callback_metrics)
        result["global_step"] = int(trainer.global_step)
        if trainer.checkpoint_callback is not None and not trainer.fast_dev_run:
            save_final_checkpoint(trainer, trainer.checkpoint_callback.dirpath)
    checkpoint = trainer.checkpoint_callback
    best = checkpoint.best_model_path if checkpoint is not None else ""
    if cfg.test:
        tested = trainer.test(module, datamodule=datamodule, ckpt_path=best or None, verbose=False, weights_only=True)
        result["test"] = _scalars(tested[0]) if tested else {}
    result["best_checkpoint"] = best
    result["last_checkpoint"] = str(Path(checkpoint.dirpath) / "last.ckpt") if checkpoint is not None else ""
    result["wall_time_s"] = round(time.perf_counter() - start, 2)
    result["threads_at_start"] = threads
    # The metrics first, the ~130 lines of the job's config last.
    result["config"] = OmegaConf.to_container(OmegaConf.masked_copy(cfg, job_keys), resolve=True)
    if trainer.is_global_zero:
        with atomic_path(output / "metrics.json") as tmp:
            tmp.write_text(json.dumps(result, indent=2) + "\n")
        print_training_summary(result, output, best)
    return result
