"""``imuedge-eval``: one results row (ODS, OIS, AP, R50, PSNR) per method, over ``conf/eval.yaml``.

See :mod:`imuedge.evaluation` for the protocol. Writes into ``results_dir``: ``<name>.json`` (row
and curves), ``results.{md,csv}`` (every row of the folder), ``pr_curves.png`` (every row) and
``<name>_example.png`` (the first test image: blurred, estimate, edge maps).
"""

from __future__ import annotations

from omegaconf import DictConfig

from imuedge.cli.errors import hydra_command
from imuedge.cli.settings import check_eval


def run(cfg: DictConfig) -> dict:
    """Score ``cfg.method`` and add its row to ``cfg.results_dir``; returns the row."""
    check_eval(cfg)
    from imuedge.cli.evaluate_job import run as run_job

    return run_job(cfg)


@hydra_command(
    "imuedge-eval",
    "eval",
    check=check_eval,
    interrupted="nothing was written (the row is added only when it is complete)",
)
def main(cfg: DictConfig) -> None:
    from imuedge.cli.evaluate_job import run as run_job  # the settings are checked: hydra_command

    run_job(cfg)


if __name__ == "__main__":
    main()
