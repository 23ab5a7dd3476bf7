"""Trained models shipped inside the package: ``imuedge.pretrained("small")`` needs no training.

Each model is a weights-only Lightning checkpoint (``imuedge/weights/<name>.ckpt``: the state
dict, the hyperparameters and the method family, no optimiser state) beside a JSON record of how
it was made (``<name>.json``: command, commit, data, steps, wall time, scores). Both load with
:func:`imuedge.lit.load_module`; :func:`export_weights` makes them from any ``imuedge-train``
checkpoint.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import torch

from imuedge.io import atomic_path
from imuedge.paths import shipped_models

_PACKAGE = "imuedge.weights"
#: Checkpoint keys a weights-only file keeps (what ``load_from_checkpoint`` reads).
_KEPT = ("state_dict", "hyper_parameters", "hparams_name", "imuedge_family", "pytorch-lightning_version")


def available() -> list[str]:
    """Names of the shipped models."""
    return shipped_models()


def _path(name: str, suffix: str) -> Path:
    names = available()
    if name not in names:
        raise ValueError(f"name must be one of the shipped models {names}, got {name!r}")
    return Path(str(resources.files(_PACKAGE) / f"{name}{suffix}"))


def checkpoint_path(name: str = "small") -> Path:
    """Path of the shipped model ``name``'s weights-only checkpoint (for :func:`imuedge.lit.load_module`)."""
    return _path(name, ".ckpt")


def pretrained(name: str = "small", map_location: str | torch.device = "cpu"):
    """The shipped model ``name`` as its LightningModule, in eval mode (``module(blurred, kernel)[-1]``).

    Examples:
        >>> import imuedge
        >>> model = imuedge.pretrained("small")
        >>> estimates = model(torch.rand(1, 1, 64, 64), torch.full((1, 1, 5, 5), 1 / 25))
        >>> len(estimates), estimates[-1].shape
        (5, torch.Size([1, 1, 64, 64]))
    """
    from imuedge.lit import load_module

    return load_module(checkpoint_path(name), map_location=map_location)


def model_card(name: str = "small") -> dict[str, Any]:
    """The record of how the shipped model ``name`` was made (command, data, scores)."""
    return json.loads(_path(name, ".json").read_text())


def export_weights(checkpoint: str | Path, output: str | Path, card: dict[str, Any]) -> Path:
    """Write a weights-only copy of an ``imuedge-train`` checkpoint and its record beside it.

    The optimiser, loop and callback states are dropped (a third of the size for Adam), so the
    file cannot resume training; it reloads with :func:`imuedge.lit.load_module`.
    """
    stored = torch.load(checkpoint, map_location="cpu", weights_only=True)
    missing = [key for key in ("state_dict", "hyper_parameters") if key not in stored]
    if missing:
        raise ValueError(f"checkpoint {str(checkpoint)!r} is not an imuedge-train checkpoint: no {missing}")
    kept = {key: stored[key] for key in _KEPT if key in stored}
    output = Path(output)
    with atomic_path(output) as tmp:
        torch.save(kept, tmp)
    with atomic_path(output.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps(card, indent=1) + "\n")
    return output
