"""Console output of the commands: the summary table, and the third-party lines that are dropped."""

from __future__ import annotations

import logging
import warnings

from rich.console import Console

from imuedge.cli.console import quiet_third_party, training_summary


def test_advertisement_absent_accelerators_and_pytree_deprecation_are_dropped_but_nothing_else(caplog):
    quiet_third_party()
    logger = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    with caplog.at_level(logging.INFO, logger=logger.name):
        logger.info("💡 Tip: For seamless cloud logging, try installing litlogger")
        logger.info("GPU available: False, used: False")  # absent: nothing to act on (issue 38 item 8)
        logger.info("TPU available: False, using: 0 TPU cores")
        logger.info("GPU available: True (cuda), used: False")  # there and unused: worth a line
        logger.info("Restoring states from the checkpoint path at x.ckpt")
    assert [r.getMessage() for r in caplog.records] == [
        "GPU available: True (cuda), used: False",
        "Restoring states from the checkpoint path at x.ckpt",
    ]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        quiet_third_party()  # after simplefilter: the filter is inserted in front again
        warnings.warn("`isinstance(treespec, LeafSpec)` is deprecated, use ...", FutureWarning, stacklevel=1)
        warnings.warn("something else", FutureWarning, stacklevel=1)
    assert [str(w.message) for w in caught] == ["something else"]


def test_training_summary_shows_model_and_blurred_rows():
    result = {
        "fit": {"val/psnr": 21.234, "val/psnr_blurred": 20.0, "val/edge_f": 0.5, "val/edge_f_blurred": 0.4},
        "test": {"test/psnr": 22.0, "test/psnr_blurred": 20.5},
    }
    console = Console(record=True, width=100)
    console.print(training_summary(result))
    text = console.export_text()
    assert "21.23" in text and "20.00" in text and "0.500" in text and "22.00" in text
    assert "–" in text  # test edge F missing


def test_the_run_s_paths_are_printed_whole_whatever_the_terminal_width(capsys, monkeypatch):
    # Issue 38 item 8: the checkpoint path came out wrapped across two lines, mid-name.
    from imuedge.cli.console import print_training_summary

    monkeypatch.setenv("COLUMNS", "40")
    folder = "logs/train/runs/2026-12-24_19-07-12_[a-long-experiment-name]/with/more/parts"
    checkpoint = f"{folder}/checkpoints/epoch=2-step=96-val_loss=0.123.ckpt"
    print_training_summary({"fit": {"val/psnr": 29.1}}, folder, checkpoint)
    lines = capsys.readouterr().out.splitlines()
    assert f"checkpoint: {checkpoint}" in lines and f"run folder: {folder}" in lines
    assert f"metrics: {folder}/metrics.json" in lines
