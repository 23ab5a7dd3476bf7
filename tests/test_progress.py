"""Progress output: plain lines when the output is not a terminal, a live bar when it is."""

from __future__ import annotations

import io

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import RichProgressBar
from torch.utils.data import DataLoader, TensorDataset

from imuedge.lit import column_labels
from imuedge.progress import ProgressLines, progress_bar


class _Line(L.LightningModule):
    def __init__(self):
        super().__init__()
        self.layer = torch.nn.Linear(1, 1)

    def training_step(self, batch, batch_idx):
        loss = (self.layer(batch[0]) - batch[1]).pow(2).mean()
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True)
        return loss

    def validation_step(self, batch, batch_idx):
        self.log("val/loss", (self.layer(batch[0]) - batch[1]).pow(2).mean())

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def test_progress_lines_report_steps_and_validation_to_a_file():
    data = TensorDataset(torch.rand(20, 1), torch.rand(20, 1))
    stream = io.StringIO()
    trainer = L.Trainer(
        max_epochs=2,
        callbacks=[ProgressLines(every_n_steps=4, stream=stream)],
        logger=False,
        enable_checkpointing=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
    )
    trainer.fit(_Line(), DataLoader(data, batch_size=2), DataLoader(data, batch_size=10))
    lines = stream.getvalue().splitlines()
    assert lines[0].endswith("training: 10 steps per epoch, max_epochs=2")
    steps = [line for line in lines if " step " in line]
    # Steps 4, 8 and the epoch's last (10) of each of the two epochs, each with the running loss.
    assert [line.split(" step ")[1].split(" ")[0] for line in steps] == ["4/10", "8/10", "10/10"] * 2
    assert all("train/loss" in line for line in steps)
    # The epoch's running mean, not one step's value (issue 38 item 8): its count says how many.
    assert [line.split("mean of the epoch's ")[1] for line in steps] == ["4 steps)", "8 steps)", "10 steps)"] * 2
    assert sum("validation after epoch" in line and "val/loss" in line for line in lines) == 2
    assert all(line.startswith("[0:") for line in lines)  # elapsed time first


def test_progress_bar_is_a_live_bar_only_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    assert isinstance(progress_bar(stream=io.StringIO()), ProgressLines)
    assert isinstance(progress_bar(stream=Terminal()), RichProgressBar)


def test_panel_column_labels_write_each_label_over_its_own_tile():
    strip = column_labels(["blurred", "output", "sharp"], tile_width=64)
    assert strip.shape == (16, 192) and strip.dtype == np.float32
    for tile in range(3):
        assert strip[:, tile * 64 : (tile + 1) * 64].min() < 0.5  # dark text on white in every tile
    assert strip.max() == 1.0
