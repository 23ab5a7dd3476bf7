"""Training progress that suits where the output goes: a live bar on a terminal, lines in a file.

A bar redraws one line in place, which a log file (``imuedge-train > run.log``, a SLURM job) shows
as nothing for minutes and then a wall of carriage returns. :func:`progress_bar` gives Lightning's
``RichProgressBar`` on a terminal and :class:`ProgressLines` otherwise: one plain line every
``every_n_steps`` training steps and after every validation.
"""

from __future__ import annotations

import sys
import time

from lightning.pytorch.callbacks import Callback, ProgressBar, RichProgressBar

from imuedge.threads import ThreadFollower


def _format_seconds(seconds: float) -> str:
    minutes, seconds = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{seconds:02d}" if hours else f"{minutes}:{seconds:02d}"


def _shown(metrics, split: str) -> str:
    names = [f"{split}/{key}" for key in ("loss", "psnr", "edge_f")]
    return ", ".join(f"{name} {float(metrics[name]):.4g}" for name in names if name in metrics)


class ProgressLines(ProgressBar):
    """Plain progress lines (a Lightning progress bar, so Lightning adds no bar of its own).

    Args:
        every_n_steps: print a line every this many training steps (and at each epoch's end).
        stream: where to print (default ``sys.stdout``, looked up at print time).
    """

    def __init__(self, every_n_steps: int = 50, stream=None):
        super().__init__()
        if every_n_steps < 1:
            raise ValueError(f"every_n_steps must be >= 1, got {every_n_steps}")
        self.every_n_steps = every_n_steps
        self.stream = stream
        self._enabled = True
        self._start = time.perf_counter()
        self._sum, self._count = 0.0, 0

    def disable(self) -> None:
        self._enabled = False

    def enable(self) -> None:
        self._enabled = True

    def _line(self, text: str) -> None:
        if self._enabled and self.trainer.is_global_zero:
            print(
                f"[{_format_seconds(time.perf_counter() - self._start)}] {text}",
                file=self.stream or sys.stdout,
                flush=True,
            )

    def on_train_start(self, trainer, pl_module) -> None:
        self._start = time.perf_counter()
        # What train/loss holds, where the module says (DeblurLoss.describe): its scale is the recipe's.
        describe = getattr(getattr(pl_module, "criterion", None), "describe", None)
        holds = f"; train/loss = {describe()}" if callable(describe) else ""
        self._line(f"training: {self.total_train_batches} steps per epoch, max_epochs={trainer.max_epochs}{holds}")

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self._sum, self._count = 0.0, 0

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        # The epoch's running mean: one step's loss swings several-fold with its batch's blur
        # (2 to 20 in the main job while every validation number improves).
        loss = outputs.get("loss") if isinstance(outputs, dict) else outputs
        if loss is not None:  # summed on the device: a float() every step would wait for a GPU every step
            self._sum, self._count = self._sum + loss.detach(), self._count + 1
        last = batch_idx + 1 == self.total_train_batches
        if (batch_idx + 1) % self.every_n_steps == 0 or last:
            if self._count:
                shown = f" train/loss {float(self._sum) / self._count:.4g} (mean of the epoch's {self._count} steps)"
            else:  # a module that returns no loss (manual optimisation): the last logged value
                metrics = self.get_metrics(trainer, pl_module)
                value = metrics.get("train/loss", metrics.get("train/loss_step"))
                shown = f" train/loss {float(value):.4g}" if value is not None else ""
            self._line(
                f"epoch {trainer.current_epoch} step {batch_idx + 1}/{self.total_train_batches} "
                f"(global {trainer.global_step}){shown}"
            )

    def on_validation_end(self, trainer, pl_module) -> None:
        if trainer.sanity_checking:
            return
        self._line(f"validation after epoch {trainer.current_epoch}: " + _shown(trainer.callback_metrics, "val"))

    def on_test_end(self, trainer, pl_module) -> None:
        self._line("test: " + _shown(trainer.callback_metrics, "test"))


def progress_bar(every_n_steps: int = 50, stream=None) -> ProgressBar:
    """``RichProgressBar`` when ``stream`` (default stdout) is a terminal, else :class:`ProgressLines`."""
    target = stream or sys.stdout
    if hasattr(target, "isatty") and target.isatty():
        return RichProgressBar()
    return ProgressLines(every_n_steps=every_n_steps, stream=stream)


class ThreadPolicy(Callback):
    """Before every training step, a :class:`imuedge.threads.ThreadFollower` (``threads: auto``).

    Every ``every_n_steps`` steps it counts the cores that other processes keep busy and gives
    torch the rest; with a fixed ``setting`` (or ``OMP_NUM_THREADS`` set) it does nothing.
    """

    def __init__(self, setting: object = "auto", every_n_steps: int = 25):
        self.follower = ThreadFollower(setting, every_n_steps)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self.follower.tick()
