"""``imuedge-demo``: IMU trace → kernels → spatially varying blur, drawn as one PNG panel.

The README's picture: it needs no data (the scene is a procedural dead-leaves scene) and runs in
seconds on a CPU. The work is in :mod:`imuedge.cli.demo_job`, imported once the settings are checked.
"""

from __future__ import annotations

from omegaconf import DictConfig

from imuedge._checks import check_int, check_number, check_odd_size
from imuedge.cli.errors import hydra_command
from imuedge.cli.settings import check_imu_settings


def check_config(cfg: DictConfig) -> None:
    """The demo's settings, checked before torch is imported (a usage error comes back at once)."""
    check_int("image_size", cfg.image_size, 16)
    check_number("exposure", cfg.exposure)
    check_int("num_poses", cfg.num_poses, 2)
    check_odd_size("kernel_size", cfg.kernel_size)
    check_imu_settings(cfg.imu)


@hydra_command("imuedge-demo", "demo", check=check_config)
def main(cfg: DictConfig) -> None:
    from imuedge.cli.demo_job import run_demo

    print(f"wrote {run_demo(cfg)}")


if __name__ == "__main__":
    main()
