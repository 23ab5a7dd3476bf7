"""imuedge.zoo: weights-only export, reload by load_module, and the shipped models."""

from __future__ import annotations

import json

import pytest
import torch
from helpers import TINY_TRAIN
from hydra import compose, initialize_config_module

import imuedge
from imuedge.cli.train_job import train
from imuedge.lit import load_module
from imuedge.zoo import available, export_weights, model_card

TINY = [*TINY_TRAIN, "test=false"]


def test_weights_only_export_reloads_with_identical_outputs_and_is_smaller(tmp_path):
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, f"paths.output_dir={tmp_path / 'run'}"])
    train(cfg)
    checkpoint = tmp_path / "run" / "checkpoints" / "last.ckpt"
    exported = export_weights(checkpoint, tmp_path / "tiny.ckpt", {"name": "tiny", "command": "imuedge-train"})
    assert exported.stat().st_size < 0.6 * checkpoint.stat().st_size  # no Adam moments
    assert "optimizer_states" not in torch.load(exported, weights_only=True)
    assert json.loads(exported.with_suffix(".json").read_text())["name"] == "tiny"
    blurred, kernel = torch.rand(1, 1, 40, 40), torch.full((1, 1, 5, 5), 1 / 25)
    with torch.no_grad():
        for a, b in zip(load_module(exported)(blurred, kernel), load_module(checkpoint)(blurred, kernel), strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_export_refuses_a_file_that_is_not_a_training_checkpoint(tmp_path):
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.ckpt")
    with pytest.raises(ValueError, match="not an imuedge-train checkpoint"):
        export_weights(tmp_path / "other.ckpt", tmp_path / "out.ckpt", {})
    assert not (tmp_path / "out.ckpt").exists()


def test_unknown_name_lists_the_shipped_models():
    with pytest.raises(ValueError, match="name must be one of the shipped models"):
        imuedge.pretrained("huge")


@pytest.mark.skipif("small" not in available(), reason="no shipped 'small' model")
def test_shipped_small_model_loads_runs_is_small_and_has_its_card():
    import imuedge.zoo as zoo

    model = imuedge.pretrained("small")
    assert not model.training and model.family == "tls"
    assert zoo._path("small", ".ckpt").stat().st_size < 3e6
    card = model_card("small")
    assert card["command"] and card["scores"] and card["global_step"] > 0
    with torch.no_grad():
        out = model(torch.rand(1, 1, 64, 64), torch.full((1, 1, 5, 5), 1 / 25))[-1]
    assert out.shape == (1, 1, 64, 64) and torch.isfinite(out).all()


@pytest.mark.skipif("small" not in available(), reason="no shipped 'small' model")
def test_the_shipped_model_is_the_default_of_predict_and_a_checkpoint_name_for_eval(tmp_path):
    import cv2
    import numpy as np

    from imuedge.cli.predict import main as predict_main
    from imuedge.cli.settings import check_checkpoint_argument
    from imuedge.evaluation import make_method
    from imuedge.paths import resolve_checkpoint
    from imuedge.zoo import checkpoint_path

    assert resolve_checkpoint("small") == checkpoint_path("small")
    assert resolve_checkpoint(tmp_path / "run.ckpt") == tmp_path / "run.ckpt" and resolve_checkpoint(None) is None
    check_checkpoint_argument("checkpoint", "small")  # no error
    with pytest.raises(FileNotFoundError, match="checkpoint must name an existing"):
        check_checkpoint_argument("checkpoint", "large")
    blurred, kernel = torch.rand(1, 1, 48, 48), torch.full((1, 1, 5, 5), 1 / 25)
    with torch.no_grad():
        expected = imuedge.pretrained("small")(blurred, kernel)[-1]
        torch.testing.assert_close(make_method("checkpoint", checkpoint="small")(blurred, kernel, None), expected)
    images, kernels, out = tmp_path / "images", tmp_path / "kernels", tmp_path / "out"
    images.mkdir()
    kernels.mkdir()
    cv2.imwrite(str(images / "shot.png"), (blurred[0, 0].numpy() * 255).astype(np.uint8))
    np.save(kernels / "shot.npy", kernel[0, 0].numpy())
    predict_main(["--images", str(images), "--kernels", str(kernels), "--out", str(out)])  # no --ckpt: small
    assert (out / "shot_deblurred.png").is_file()


@pytest.mark.skipif("small" not in available(), reason="no shipped 'small' model")
def test_predict_takes_the_shipped_model_by_name(tmp_path, capsys):
    import cv2
    import numpy as np

    from imuedge.cli.predict import main as predict_main

    images, kernels = tmp_path / "images", tmp_path / "kernels"
    images.mkdir()
    kernels.mkdir()
    cv2.imwrite(str(images / "shot.png"), (np.random.default_rng(0).random((40, 48)) * 255).astype(np.uint8))
    np.save(kernels / "shot.npy", np.full((5, 5), 1 / 25, dtype=np.float32))
    predict_main(
        ["--model", "small", "--images", str(images), "--kernels", str(kernels), "--out", str(tmp_path / "out")]
    )
    assert "wrote 1 deblurred images" in capsys.readouterr().out
    assert any((tmp_path / "out").iterdir())


def test_predict_runs_the_training_free_fstep_and_names_bad_options(tmp_path, capsys):
    import cv2
    import numpy as np
    import torch

    from imuedge.cli.predict import main as predict_main
    from imuedge.deconv import fft_deconv

    images, kernels, out = tmp_path / "images", tmp_path / "kernels", tmp_path / "out"
    images.mkdir()
    kernels.mkdir()
    cv2.imwrite(str(images / "shot.png"), (np.random.default_rng(0).random((40, 48)) * 255).astype(np.uint8))
    np.save(kernels / "shot.npy", np.full((5, 5), 1 / 25, dtype=np.float32))
    common = ["--images", str(images), "--kernels", str(kernels), "--out", str(out)]
    predict_main(["--method", "fstep", "--options", '{"lam": 2.0}', *common])
    blurred = torch.from_numpy(cv2.imread(str(images / "shot.png"), 0).astype(np.float32) / 255)[None, None]
    expected = fft_deconv(blurred, torch.full((1, 1, 5, 5), 1 / 25), lam=2.0).clamp(0, 1)[0, 0].numpy() * 255
    written = cv2.imread(str(out / "shot_deblurred.png"), 0).astype(np.float32)
    assert np.abs(written - expected.round()).max() <= 1
    assert set(np.unique(cv2.imread(str(out / "shot_edges.png"), 0))) <= {0, 255}
    for bad, message in (
        ('{"lam": ', "--options: not JSON"),
        ("[1]", "must be a JSON object"),
        ('{"lamb": 1}', "lamb"),
    ):
        with pytest.raises(SystemExit):
            predict_main(["--method", "fstep", "--options", bad, *common])
        assert message in capsys.readouterr().err


@pytest.mark.skipif("small" not in available(), reason="no shipped 'small' model")
def test_predict_runs_every_method_and_the_bare_ones_without_lightning(tmp_path):
    # Issue 38 item 3: one inference path (imuedge.methods.make_restorer) for every method of
    # imuedge-predict; the checkpoint route gives the shipped model's own outputs.
    import subprocess
    import sys

    import cv2
    import numpy as np

    from imuedge.cli.predict import PREDICT_METHODS
    from imuedge.cli.predict import main as predict_main

    assert set(PREDICT_METHODS) >= {"checkpoint", "tls", "fstep", "wiener", "hl", "blurred"}
    images, kernels = tmp_path / "images", tmp_path / "kernels"
    images.mkdir()
    kernels.mkdir()
    blurred = (np.random.default_rng(1).random((40, 48)) * 255).astype(np.uint8)
    cv2.imwrite(str(images / "shot.png"), blurred)
    np.save(kernels / "shot.npy", np.full((5, 5), 1 / 25))
    written = {}
    for method in ("checkpoint", "tls", "fstep", "wiener", "hl", "blurred"):
        out = tmp_path / method
        predict_main(["--method", method, "--images", str(images), "--kernels", str(kernels), "--out", str(out)])
        written[method] = cv2.imread(str(out / "shot_deblurred.png"), cv2.IMREAD_GRAYSCALE).astype(int)
        assert cv2.imread(str(out / "shot_edges.png"), cv2.IMREAD_GRAYSCALE).shape == (40, 48)
    assert (written["checkpoint"] == written["tls"]).all()  # --ckpt small is the shipped model
    with torch.no_grad():
        expected = imuedge.pretrained("small")(
            torch.from_numpy(blurred / 255.0).float()[None, None], torch.full((1, 1, 5, 5), 1 / 25)
        )[-1].clamp(0, 1)
    assert np.abs(written["tls"] - (expected[0, 0].numpy() * 255).round()).max() <= 1
    assert np.abs(written["blurred"] - blurred).max() <= 1 and (written["hl"] != written["wiener"]).any()
    code = (
        "import sys\n"
        "from imuedge.cli.predict import main\n"
        f"for m in ('hl', 'wiener', 'fstep', 'tls'):\n"
        f"    main(['--method', m, '--images', {str(images)!r}, '--kernels', {str(kernels)!r}, "
        f"'--out', {str(tmp_path / 'bare')!r}])\n"
        "assert 'lightning' not in sys.modules, 'lightning was imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)
