"""What the commands print: a short summary table, and no third-party noise.

Lightning prints an advertisement for its cloud logger on every ``Trainer`` and a line for each
accelerator it did not find, and the PyTorch it runs on warns about a deprecated pytree class that
Lightning still uses. None concerns an imuedge user; :func:`quiet_third_party` drops exactly those
(nothing else), in the commands only, so library users keep every warning.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping

from rich.console import Console
from rich.table import Table

_ADVERTISEMENT = "💡 Tip:"
_DEPRECATED_PYTREE = r".*LeafSpec.* is deprecated"


#: Lightning's accelerator lines that say only what is absent (nothing a user can act on); a GPU
#: that is there but unused is still reported.
_ABSENT_ACCELERATORS = ("GPU available: False", "TPU available: False", "HPU available: False")


class _DropAdvertisement(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        message = str(record.getMessage())
        return not (message.startswith(_ADVERTISEMENT) or message.startswith(_ABSENT_ACCELERATORS))


def quiet_third_party() -> None:
    """Silence Lightning's advertisement, its absent-accelerator lines and the pytree deprecation (idempotent)."""
    warnings.filterwarnings("ignore", message=_DEPRECATED_PYTREE)
    # Lightning gives its loggers console handlers of their own when it is imported; under Hydra,
    # whose root logger already prints (and writes the run's log file), every line came twice.
    if logging.getLogger().handlers:
        for name in ("lightning", "lightning.pytorch", "lightning.fabric"):
            logger = logging.getLogger(name)
            for handler in list(logger.handlers):
                if type(handler) is logging.StreamHandler:
                    logger.removeHandler(handler)
            logger.propagate = True
    for name in ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, _DropAdvertisement) for f in logger.filters):
            logger.addFilter(_DropAdvertisement())


def training_summary(result: Mapping) -> Table:
    """The end-of-run table: PSNR and edge F of the model and of its blurred input, val and test."""
    table = Table(title="imuedge-train", show_edge=False)
    for column in ("split", "PSNR (dB)", "blurred PSNR", "edge F", "blurred edge F"):
        table.add_column(column, justify="right" if column != "split" else "left")
    for split, metrics in (("val", result.get("fit", {})), ("test", result.get("test", {}))):
        if not metrics:
            continue
        cells = [metrics.get(f"{split}/{key}") for key in ("psnr", "psnr_blurred", "edge_f", "edge_f_blurred")]
        table.add_row(split, *("–" if v is None else f"{v:.2f}" if i < 2 else f"{v:.3f}" for i, v in enumerate(cells)))
    return table


def print_training_summary(result: Mapping, output: object, checkpoint: str) -> None:
    console = Console()
    console.print(training_summary(result))
    # Plain prints: rich wraps a long path across lines (mid-name) and reads [..] in it as markup.
    print(f"run folder: {output}\nmetrics: {output}/metrics.json\ncheckpoint: {checkpoint or 'none'}")
