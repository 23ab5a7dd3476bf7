"""Where the read-only shared material lives.

The project expects ``../shared`` beside its root (the layout of this project's machines and CI).
Each path can be overridden by an environment variable, so an installed copy works anywhere:

* ``IMUEDGE_SHARED``: the shared folder (default ``<project root>/../shared``);
* ``IMUEDGE_BSDS500``: the BSDS500 root holding ``data/{images,groundTruth}`` (default
  ``$IMUEDGE_SHARED/BSDS500``);
* ``IMUEDGE_BSDS_BENCH``: the BSDS benchmark example with expected outputs (default
  ``$IMUEDGE_SHARED/bsds-bench``).

Written, not read-only: ``IMUEDGE_CACHE``, where recovered delays are kept (default
``.cache/imuedge`` in the working folder; the data configs' ``delay_cache_dir``).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def shared_dir() -> Path:
    """The shared folder: ``$IMUEDGE_SHARED`` or ``../shared`` next to the project root."""
    return Path(os.environ.get("IMUEDGE_SHARED", PROJECT_ROOT.parent / "shared"))


def bsds500_root() -> Path:
    """The BSDS500 root: ``$IMUEDGE_BSDS500`` or ``<shared>/BSDS500``."""
    return Path(os.environ.get("IMUEDGE_BSDS500", shared_dir() / "BSDS500"))


def bsds_bench_dir() -> Path:
    """The benchmark example: ``$IMUEDGE_BSDS_BENCH`` or ``<shared>/bsds-bench``."""
    return Path(os.environ.get("IMUEDGE_BSDS_BENCH", shared_dir() / "bsds-bench"))


def delay_cache_dir() -> Path:
    """The recovered-delay cache of the data configs (``data.delay_cache_dir``): ``$IMUEDGE_CACHE/delays``
    or ``.cache/imuedge/delays`` in the working folder."""
    return Path(os.environ.get("IMUEDGE_CACHE", ".cache/imuedge")) / "delays"


def resolve_bsds500_root(root: str | os.PathLike | None = None) -> Path:
    """The BSDS500 root to read: ``root`` if given, else :func:`bsds500_root`; raises if it is not there."""
    path = Path(root) if root is not None else bsds500_root()
    if not (path / "data" / "images").is_dir() or not (path / "data" / "groundTruth").is_dir():
        raise FileNotFoundError(
            f"BSDS500 not found at {path} (looked for {path / 'data' / 'images'} and "
            f"{path / 'data' / 'groundTruth'}); set data.root=... or the environment variable IMUEDGE_BSDS500"
        )
    return path


def shipped_models() -> list[str]:
    """Names of the models shipped inside the package (``imuedge/weights/<name>.ckpt``)."""
    folder = resources.files("imuedge.weights")
    return sorted(p.name[: -len(".ckpt")] for p in folder.iterdir() if p.name.endswith(".ckpt"))


def resolve_checkpoint(value: str | os.PathLike | None) -> Path | None:
    """A checkpoint argument as a file: the name of a shipped model (``"small"``, see
    :func:`imuedge.pretrained`) gives its weights-only file; anything else is taken as a path.

    Returns ``None`` when ``value`` is empty; :func:`existing_checkpoint` also checks the file.
    """
    if not value:
        return None
    if str(value) in shipped_models():
        return Path(str(resources.files("imuedge.weights") / f"{value}.ckpt"))
    return Path(value)


def existing_checkpoint(value: str | os.PathLike | None) -> Path:
    """:func:`resolve_checkpoint`, raising the one-line ``FileNotFoundError`` when no such file exists."""
    path = resolve_checkpoint(value)
    if path is None or not path.is_file():
        shipped = ", ".join(shipped_models())
        raise FileNotFoundError(
            f"checkpoint must name an existing imuedge-train .ckpt file or a shipped model ({shipped}), got {value!r}"
        )
    return path
