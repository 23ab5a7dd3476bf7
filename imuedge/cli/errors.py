"""One style of error for every console command: one line that names the input, exit code 2.

A bad argument, a missing or unreadable file, or a value out of range raises ``FileNotFoundError``
or ``ValueError`` somewhere below a command, with a message that names the argument or file.
:func:`exit_on_usage_error` turns that into ``<command>: error: <message>`` on stderr and exit
status 2 (argparse's convention for usage errors), without a traceback. ``HYDRA_FULL_ERROR=1``
or ``IMUEDGE_DEBUG=1`` lets the exception through with its traceback.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn, TypeVar

USAGE_ERRORS = (FileNotFoundError, NotADirectoryError, IsADirectoryError, ValueError)
T = TypeVar("T")


def debug_requested() -> bool:
    """Whether the user asked for tracebacks (``HYDRA_FULL_ERROR=1`` or ``IMUEDGE_DEBUG=1``)."""
    return os.environ.get("HYDRA_FULL_ERROR") == "1" or os.environ.get("IMUEDGE_DEBUG") == "1"


def usage_error(prog: str, error: BaseException | str) -> NoReturn:
    """Print ``prog: error: <first line of the message>`` to stderr and exit with status 2."""
    text = str(error).strip()
    message = text.splitlines()[0] if text else type(error).__name__
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def exit_on_usage_error(prog: str) -> Callable[[Callable[..., T]], Callable[..., T]]:
    """Decorator for a command's task function (below ``@hydra.main``): usage errors exit cleanly."""

    def decorate(function: Callable[..., T]) -> Callable[..., T]:
        @functools.wraps(function)
        def wrapper(*args, **kwargs) -> T:
            try:
                return function(*args, **kwargs)
            except USAGE_ERRORS as error:
                if debug_requested():
                    raise
                usage_error(prog, error)

        return wrapper

    return decorate


def check_checkpoint_argument(method: str, checkpoint: object) -> None:
    """``method=checkpoint`` needs ``checkpoint=`` to name a file: checked before torch is imported."""
    if method == "checkpoint" and not (checkpoint and Path(str(checkpoint)).is_file()):
        raise FileNotFoundError(f"checkpoint must name an existing imuedge-train .ckpt file, got {checkpoint!r}")


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are the single line of :func:`usage_error` (no usage dump)."""

    def error(self, message: str) -> NoReturn:  # type: ignore[override]
        usage_error(self.prog, f"{message} (see {self.prog} --help)")
