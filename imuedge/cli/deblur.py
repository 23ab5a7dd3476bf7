"""``imuedge-deblur``: deblur real photos with the camera's own gyroscope log.

    imuedge-deblur input=../shared/real/deepgyro-shield calibration=experiments/real/deepgyro_shield.yaml \\
        time_offset=auto method=tls kernel_size=201 out=outputs/shield

``input`` is a capture folder (:func:`imuedge.imu.io.load_capture`: the DeepGyro or the MARS
logger layout) or one photo with ``imu_log=<file>`` (``.gcsv``, Android ``.txt`` or CSV; not
``imu=``, which is the simulator's config group), ``frame_start_s=`` (first row's exposure start,
camera clock) and ``exposure_s=``;
``calibration`` a device file (:class:`imuedge.real.Calibration`). The camera–IMU time offset is
estimated from the frames (``time_offset=auto``) or given in seconds, and so may
a gain error of the gyroscope (``gyro_scale=auto``: :func:`imuedge.real.estimate_gyro_scale`).
Every frame the IMU log covers is deblurred in tiles at ``scale`` (rolling shutter: each tile has
its own kernel; the method deblurs the luminance, a Wiener filter the colour differences) and
gets, in ``out``: ``<frame>_deblurred.png`` (colour), ``<frame>_edges.png`` (binary Canny),
``<frame>_edge_probability.png`` and ``<frame>_panel.jpg`` (blurred | kernels drawn on the photo |
deblurred | edges). ``report.json`` holds the offset and the gyro scale with their uncertainties,
the kernels' extents, the method, the timing and the burst consistency of consecutive frames
(blurred and deblurred). Every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from imuedge.cli.errors import check_checkpoint_argument, exit_on_usage_error


def check_inputs(cfg: DictConfig) -> None:
    """The paths a run reads, checked before torch is imported (a usage error comes back at once)."""
    if not Path(str(cfg.input)).exists():
        raise FileNotFoundError(f"input={cfg.input}: no such capture folder or photo")
    if not Path(str(cfg.calibration)).is_file():
        raise FileNotFoundError(f"calibration file {cfg.calibration} does not exist")
    check_checkpoint_argument(cfg.method, cfg.checkpoint)
    if cfg.get("imu_log") is not None and not Path(str(cfg.imu_log)).is_file():
        raise FileNotFoundError(f"imu_log={cfg.imu_log}: no such file")


def run(cfg: DictConfig) -> dict:
    """Deblur the capture of ``cfg`` (``conf/deblur.yaml``) and write its outputs; returns the report."""
    check_inputs(cfg)
    from imuedge.cli.deblur_job import run as run_job

    return run_job(cfg)


@hydra.main(version_base="1.3", config_path="pkg://imuedge.conf", config_name="deblur")
@exit_on_usage_error("imuedge-deblur")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
