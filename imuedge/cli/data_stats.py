"""``imuedge-data-stats``: how much blur an IMU preset makes and how wrong its estimated kernels are.

For ``num_traces`` draws of the simulator it reports the true kernel's extent (farthest point of
the image centre's trajectory from its shutter-open position, px) and path length (px), and the
kernel error: normalised cross-correlation (NCC) between the true and the estimated kernel, and
the distance between their centroids (px). Printed as a table; written as JSON and a PNG of
histograms under the run folder. The work is in :mod:`imuedge.cli.data_stats_job`.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from imuedge._checks import check_int, check_number, check_odd_size
from imuedge.cli.errors import hydra_command
from imuedge.cli.settings import check_imu_settings


def check_config(cfg: DictConfig) -> None:
    """The settings, checked before torch is imported (a usage error comes back at once)."""
    check_imu_settings(cfg.imu)
    check_number("error_level", cfg.error_level)
    check_int("num_traces", cfg.num_traces, 1)
    if len(cfg.image_size) != 2:
        raise ValueError(f"image_size must be [height, width], got {list(cfg.image_size)}")
    for side in cfg.image_size:
        check_int("image_size", side, 16)
    check_int("num_poses", cfg.num_poses, 2)
    check_odd_size("kernel_size", cfg.kernel_size)
    check_odd_size("measure_kernel_size", cfg.measure_kernel_size)


def run(cfg: DictConfig) -> Path:
    """Check the settings, then measure, print and write (:func:`imuedge.cli.data_stats_job.run`)."""
    check_config(cfg)
    from imuedge.cli.data_stats_job import run as run_job

    return run_job(cfg)


@hydra_command("imuedge-data-stats", "data_stats", check=check_config)
def main(cfg: DictConfig) -> None:
    from imuedge.cli.data_stats_job import run as run_job  # the settings are checked: hydra_command

    run_job(cfg)


if __name__ == "__main__":
    main()
