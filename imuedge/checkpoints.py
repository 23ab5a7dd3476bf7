"""Reading ``imuedge-train`` checkpoints without Lightning: the stored dictionary and ours' network.

A checkpoint is a plain ``torch.save`` dictionary (``state_dict``, ``hyper_parameters``, the
method's family tag). Inference with ours needs only its :class:`~imuedge.deconv.TLSDeblur`, so
:func:`tls_network` rebuilds that from the hyperparameters and loads its weights, which spares
``imuedge-deblur`` the seconds of importing Lightning; the LightningModule of any method is
:func:`imuedge.lit.load_module`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

FAMILY_KEY = "imuedge_family"
CLASS_KEY = "imuedge_class"  # ``module:Class`` of the LightningModule that wrote the checkpoint
#: Ours' hyperparameters renamed since: old name → today's (checkpoints before issue 25, the shipped small.ckpt).
TLS_RENAMED_HPARAMS = {"model": "preset", "model_overrides": "overrides"}


def read_checkpoint(checkpoint: str | Path) -> dict[str, Any]:
    """The stored dictionary of a checkpoint file, or a one-line ``ValueError`` saying it is not one.

    A truncated download or a text file named ``.ckpt`` makes ``torch.load`` fail with advice about
    zip serialisation that does not apply; this names the file and what it holds instead.
    """
    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(path)!r} is not an existing .ckpt file")
    try:
        stored = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception as error:  # torch raises RuntimeError, UnpicklingError, EOFError, … for a bad file
        raise ValueError(
            f"checkpoint {str(path)!r} is not a readable PyTorch checkpoint ({type(error).__name__}); "
            "is it a complete .ckpt written by imuedge-train?"
        ) from None
    if not isinstance(stored, dict) or "state_dict" not in stored:
        raise ValueError(f"checkpoint {str(path)!r} holds no state_dict: not an imuedge-train checkpoint")
    return stored


def rename_hparams(hparams: dict[str, Any], renamed: dict[str, str]) -> dict[str, Any]:
    """``hparams`` with the old names of ``renamed`` replaced by today's (a value under today's name wins)."""
    upgraded = dict(hparams)
    for old, new in renamed.items():
        if old in upgraded:
            value = upgraded.pop(old)
            upgraded.setdefault(new, value)
    return upgraded


def checkpoint_family(stored: dict[str, Any]) -> str:
    """The method family that wrote ``stored`` (from :func:`read_checkpoint`); untagged checkpoints are ours."""
    return stored.get(FAMILY_KEY, "tls")


def is_tls(stored: dict[str, Any]) -> bool:
    """Whether ``stored`` (from :func:`read_checkpoint`) is ours."""
    return checkpoint_family(stored) == "tls"


def tls_hparams(stored: dict[str, Any], **overrides: Any) -> dict[str, Any]:
    """Ours' stored hyperparameters with ``overrides`` replacing some, under today's names."""
    return rename_hparams({**stored.get("hyper_parameters", {}), **overrides}, TLS_RENAMED_HPARAMS)


def network_state(stored: dict[str, Any]) -> dict[str, Any]:
    """The ``TLSDeblur`` weights of ours' checkpoint dictionary: its ``net.`` entries, without the prefix."""
    return {name[len("net.") :]: value for name, value in stored["state_dict"].items() if name.startswith("net.")}


def tls_network(stored: dict[str, Any], **overrides: Any) -> torch.nn.Module:
    """Ours' ``TLSDeblur`` from a checkpoint dictionary, with its weights, in eval mode.

    ``overrides`` replace stored hyperparameters as in :func:`imuedge.lit.load_module` (old names
    are renamed); only ``preset`` and ``overrides`` shape the network. The outputs are those of
    the reloaded LightningModule's ``forward``, which calls this network.
    """
    from imuedge.deconv import TLSDeblur

    if not is_tls(stored):
        raise ValueError(f"checkpoint holds family {checkpoint_family(stored)!r}, not ours (tls)")
    hparams = tls_hparams(stored, **overrides)
    network = TLSDeblur.from_preset(hparams.get("preset", "small"), **(hparams.get("overrides") or {}))
    network.load_state_dict(network_state(stored))
    return network.eval()


def edge_head_settings(stored: dict[str, Any]) -> dict[str, Any]:
    """The ``CannyEdgeHead`` arguments a checkpoint's module was trained with (``{}``: the defaults).

    The head has no weights: its thresholds and scale are hyperparameters, so its edges need no Lightning.
    """
    return dict(stored.get("hyper_parameters", {}).get("edge_head") or {})
