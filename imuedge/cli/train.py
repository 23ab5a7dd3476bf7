"""``imuedge-train``: Hydra entry point over ``conf/train.yaml`` (train, validate, test).

Writes into the run folder (printed at the end): ``checkpoints/`` (best and ``last.ckpt``),
``csv/`` or ``tensorboard/`` logs with example panels, and ``metrics.json`` (validation and test
metrics, checkpoint paths, wall time). The work is in :mod:`imuedge.cli.train_job`, imported once
the command line is checked, so a usage error comes back before torch and Lightning load.
"""

from __future__ import annotations

from omegaconf import DictConfig

from imuedge.cli.errors import hydra_command
from imuedge.cli.settings import check_train


@hydra_command("imuedge-train", "train", check=check_train)
def main(cfg: DictConfig) -> float | None:
    from imuedge.cli.console import quiet_third_party
    from imuedge.cli.train_job import train

    quiet_third_party()
    result = train(cfg)
    return result.get("test", {}).get("test/loss")  # for Hydra sweepers that optimise a value


if __name__ == "__main__":
    main()
