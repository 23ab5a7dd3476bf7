"""The console commands' settings, checked before torch is imported.

Each check raises ``ValueError``/``TypeError``/``FileNotFoundError`` with the setting's command-line
name (``model.lr``, ``data.kernel_size``), so a bad value is one usage-error line within a second of
the command starting, instead of an error from deep inside a library several seconds later.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from imuedge._checks import check_choice, check_int, check_number, check_odd_size
from imuedge.methods import EVAL_METHODS
from imuedge.methods import REAL_METHODS as DEBLUR_METHODS  # the methods of imuedge-deblur
from imuedge.real.output_folder import check_output_folder
from imuedge.real.settings import check_deblur_settings
from imuedge.threads import check_threads


def check_imu_settings(settings: object) -> None:
    """The ``imu`` group's settings as :class:`imuedge.imu.simulator.IMUConfig` checks them (numpy only)."""
    from imuedge.imu.simulator import IMUConfig

    try:
        IMUConfig.from_dict(OmegaConf.to_container(settings, resolve=True))
    except (TypeError, ValueError) as error:
        raise type(error)(f"imu.{error}") from error


def check_data(data: DictConfig) -> None:
    """The ``data`` group: sizes, lengths, and the BSDS500 root when the source is BSDS500."""
    from imuedge.paths import resolve_bsds500_root

    if isinstance(data.get("imu"), DictConfig):
        check_imu_settings(data.imu)
    check_odd_size("data.kernel_size", data.kernel_size)
    check_int("data.num_poses", data.num_poses, 2)
    check_int("data.batch_size", data.batch_size, 1)
    check_number("data.error_level", data.error_level)
    check_number("data.noise_std", data.noise_std, inclusive=True)
    for split, length in (data.get("lengths") or {}).items():
        check_int(f"data.lengths.{split}", length, 1)
    if data.get("crop_size") is not None:
        check_int("data.crop_size", data.crop_size, 8)
    if data.source == "bsds500":
        resolve_bsds500_root(data.get("root"))


def check_train(cfg: DictConfig) -> None:
    """``imuedge-train``: the optimiser, the data and a checkpoint to resume from."""
    check_number("model.lr", cfg.model.lr)
    check_number("model.weight_decay", cfg.model.weight_decay, inclusive=True)
    check_threads(cfg.get("threads", "auto"))
    check_data(cfg.data)
    check_logger(cfg.get("logger"))
    if cfg.get("ckpt_path") and not Path(str(cfg.ckpt_path)).is_file():
        raise FileNotFoundError(f"ckpt_path={cfg.ckpt_path}: no such checkpoint to resume from")


def check_logger(loggers: DictConfig | None) -> None:
    """``logger=tensorboard`` needs TensorBoard, an extra (Lightning would fail after the data are built)."""
    import importlib.util

    targets = [str(node.get("_target_", "")) for node in (loggers or {}).values() if isinstance(node, DictConfig)]
    wants_tensorboard = any(target.endswith("TensorBoardLogger") for target in targets)
    if wants_tensorboard and not any(importlib.util.find_spec(name) for name in ("tensorboard", "tensorboardX")):
        raise ValueError("logger=tensorboard needs TensorBoard: pip install 'imuedge[tensorboard]'")


def check_checkpoint_argument(method: str, checkpoint: object) -> None:
    """``method=checkpoint`` needs ``checkpoint=`` to name a file or a shipped model (``small``)."""
    from imuedge.paths import existing_checkpoint

    if method == "checkpoint":
        existing_checkpoint(checkpoint)


def check_eval(cfg: DictConfig) -> None:
    """``imuedge-eval``: the method, its checkpoint, the number of images and the data."""
    check_choice("method", cfg.method, EVAL_METHODS)
    check_checkpoint_argument(cfg.method, cfg.checkpoint)
    if cfg.get("limit") is not None:
        check_int("limit", cfg.limit, 1)
    check_int("nthresh", cfg.nthresh, 2)
    check_int("workers", cfg.workers, 1)
    check_number("edge_sigma", cfg.get("edge_sigma", 1.0))
    if cfg.get("edge_kernel_size") is not None:
        check_odd_size("edge_kernel_size", cfg.edge_kernel_size)
    if cfg.get("edge_scale") is not None:
        check_number("edge_scale", cfg.edge_scale)
    check_threads(cfg.get("threads", "auto"))
    check_data(cfg.data)


def check_footage(cfg: DictConfig) -> None:
    """``imuedge-deblur``'s ``frames=`` (indices, ranges, steps), a video input FFmpeg opens, ``out=<x>.mp4``
    only for a video input (PyAV only: no frame is decoded)."""
    from imuedge.real.selection import parse_frames
    from imuedge.real.video import VIDEO_SUFFIXES, check_clip, is_clip

    parse_frames(OmegaConf.to_container(cfg.frames) if OmegaConf.is_config(cfg.frames) else cfg.frames)
    clip = is_clip(str(cfg.input))
    if clip:
        check_clip(str(cfg.input), f"input={cfg.input}")
    if Path(str(cfg.out)).suffix.lower() in VIDEO_SUFFIXES and not clip:
        raise ValueError(f"out={cfg.out}: a video is written for a video input only; give a folder for PNG frames")


def check_deblur(cfg: DictConfig) -> None:
    """``imuedge-deblur``: the paths it reads and the numbers that shape the run."""
    from imuedge.io import read_yaml_mapping

    # All three before anything else (`out` matters even when the input is bad): reading a `???`
    # raises omegaconf's MissingMandatoryValue, which cli.errors reports as "<key> is required".
    for key in ("input", "calibration", "out"):
        cfg[key]
    if not Path(str(cfg.input)).exists():
        raise FileNotFoundError(f"input={cfg.input}: no such capture folder, photo or video")
    check_footage(cfg)
    if not isinstance(cfg.get("overwrite", False), bool):
        raise ValueError(f"overwrite must be true or false, got {cfg.overwrite!r}")
    check_output_folder(cfg.out, str(cfg.input), cfg.get("overwrite", False))
    read_yaml_mapping(str(cfg.calibration), "calibration file")
    check_choice("method", cfg.method, DEBLUR_METHODS)
    check_checkpoint_argument(cfg.method, cfg.checkpoint)
    if cfg.get("imu_log") is not None and not Path(str(cfg.imu_log)).is_file():
        raise FileNotFoundError(f"imu_log={cfg.imu_log}: no such file")
    check_deblur_settings(cfg)
    check_number("chroma_nsr", cfg.chroma_nsr)
    if cfg.time_offset != "auto":
        check_number("time_offset", cfg.time_offset, minimum=-float("inf"))
    if cfg.gyro_scale not in (None, "auto"):
        check_number("gyro_scale", cfg.gyro_scale)
    check_choice("registration", cfg.registration, ("images", "gyro"))
    check_choice("output_size", cfg.output_size, ("native", "working"))
    if not isinstance(cfg.fast_fft, bool):
        raise ValueError(f"fast_fft must be true or false, got {cfg.fast_fft!r}")
    check_threads(cfg.get("threads", "auto"))
