"""``imuedge-eval``: one results row (ODS, OIS, AP, R50, PSNR) per method, over ``conf/eval.yaml``.

See :mod:`imuedge.evaluation` for the protocol. Writes into ``results_dir``: ``<name>.json`` (row
and curves), ``results.{md,csv}`` (every row of the folder), ``pr_curves.png`` (every row) and
``<name>_example.png`` (the first test image: blurred, estimate, edge maps).
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from imuedge.cli.errors import check_checkpoint_argument, exit_on_usage_error


def check_inputs(cfg: DictConfig) -> None:
    """The files a run reads, checked before torch is imported (a usage error comes back at once)."""
    check_checkpoint_argument(cfg.method, cfg.checkpoint)


def run(cfg: DictConfig) -> dict:
    """Score ``cfg.method`` and add its row to ``cfg.results_dir``; returns the row."""
    check_inputs(cfg)
    from imuedge.cli.evaluate_job import run as run_job

    return run_job(cfg)


@hydra.main(version_base="1.3", config_path="pkg://imuedge.conf", config_name="eval")
@exit_on_usage_error("imuedge-eval")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
