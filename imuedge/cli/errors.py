"""One style of error for every console command: one line that names the input, exit code 2.

A bad argument, a missing or unreadable file, or a value out of range raises ``FileNotFoundError``
or ``ValueError`` somewhere below a command, with a message that names the argument or file.
:func:`exit_on_usage_error` turns that into ``<command>: error: <message>`` on stderr and exit
status 2 (argparse's convention for usage errors), without a traceback. ``HYDRA_FULL_ERROR=1``
or ``IMUEDGE_DEBUG=1`` lets the exception through with its traceback.
"""

from __future__ import annotations

import argparse
import difflib
import functools
import os
import re
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, TypeVar

# TypeError too: the argument checks raise it for a value of the wrong kind (kernel_size=abc).
USAGE_ERRORS = (FileNotFoundError, NotADirectoryError, IsADirectoryError, ValueError, TypeError)
CONFIG_MODULE = "imuedge.conf"
#: Launchers of the ``launchers`` extra (Hydra plugins); ``slurm`` is ours, on top of submitit.
PLUGIN_LAUNCHERS = ("joblib", "submitit_slurm", "submitit_local", "slurm")
T = TypeVar("T")


def debug_requested() -> bool:
    """Whether the user asked for tracebacks (``HYDRA_FULL_ERROR=1`` or ``IMUEDGE_DEBUG=1``)."""
    return os.environ.get("HYDRA_FULL_ERROR") == "1" or os.environ.get("IMUEDGE_DEBUG") == "1"


def _is_missing_value(error: BaseException | str) -> bool:
    # omegaconf's MissingMandatoryValue (a `???` setting left out), without importing omegaconf here.
    return type(error).__name__ == "MissingMandatoryValue" and hasattr(error, "full_key")


def usage_error(prog: str, error: BaseException | str) -> NoReturn:
    """Print ``prog: error: <first line of the message>`` to stderr and exit with status 2."""
    if _is_missing_value(error):
        key = error.full_key  # type: ignore[union-attr]
        error = f"{key} is required: add {key}=<value> to the command line (see {prog} --help)"
    text = str(error).strip()
    message = text.splitlines()[0] if text else type(error).__name__
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def exit_on_usage_error(prog: str, interrupted: str | None = None) -> Callable[[Callable[..., T]], Callable[..., T]]:
    """Decorator for a command's task function (below ``@hydra.main``): usage errors exit cleanly.

    With ``interrupted``, Ctrl-C is that one line (what the stopped run left behind) and exit
    status 130 instead of a ``KeyboardInterrupt`` traceback.
    """

    def decorate(function: Callable[..., T]) -> Callable[..., T]:
        @functools.wraps(function)
        def wrapper(*args, **kwargs) -> T:
            try:
                return function(*args, **kwargs)
            except KeyboardInterrupt:
                if interrupted is None or debug_requested():
                    raise
                print(f"{prog}: stopped (Ctrl-C); {interrupted}", file=sys.stderr)
                raise SystemExit(130) from None
            except Exception as error:
                if not (isinstance(error, USAGE_ERRORS) or _is_missing_value(error)) or debug_requested():
                    raise
                usage_error(prog, error)

        return wrapper

    return decorate


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are the single line of :func:`usage_error` (no usage dump)."""

    def error(self, message: str) -> NoReturn:  # type: ignore[override]
        usage_error(self.prog, f"{message} (see {self.prog} --help)")

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        # An unknown option first: a misspelt --imgs is the problem, not the --images it leaves out.
        known = {option for action in self._actions for option in action.option_strings}
        for token in sys.argv[1:] if args is None else args:
            name = token.split("=", 1)[0]
            if name.startswith("--") and name not in known and not any(k.startswith(name) for k in known):
                close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.75)
                self.error(f"unrecognized argument {name}" + (f" (did you mean {close[0]}?)" if close else ""))
        return super().parse_args(args, namespace)


def _setting_names(config_name: str) -> list[str]:
    """Every dotted key of the composed default config (for "did you mean")."""
    from hydra import compose, initialize_config_module
    from omegaconf import DictConfig, OmegaConf

    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose(config_name)
    names: list[str] = []

    def walk(node: DictConfig, prefix: str) -> None:
        for key in node.keys():
            name = f"{prefix}{key}"
            names.append(name)
            child = node._get_node(key)
            if isinstance(child, DictConfig):
                walk(child, f"{name}.")

    OmegaConf.set_struct(cfg, False)
    walk(cfg, "")
    return names


def describe_override_error(error: BaseException, config_name: str) -> str:
    """One line for Hydra's multi-line composition errors: what was wrong, and the nearest fix."""
    text = str(error).strip()
    lines = text.splitlines() or [type(error).__name__]
    unknown = re.match(r"Could not override '([^']+)'", lines[0])
    if unknown and "not in struct" in str(error.__cause__):
        key = unknown.group(1)
        close = difflib.get_close_matches(key, _setting_names(config_name), n=1, cutoff=0.6)
        hint = f"did you mean {close[0]}? " if close else ""
        return f"{key}: no such setting ({hint}a new key is added with +{key}=...)"
    plugin = re.search(r"Could not (?:find|load) 'hydra/launcher/([^']+)'", lines[0])
    if plugin and plugin.group(1) in PLUGIN_LAUNCHERS:  # a launcher of the extra, or an experiment using one
        return f"hydra/launcher={plugin.group(1)} needs the launcher plugins: pip install 'imuedge[launchers]'"
    missing = re.search(r"Could not find '([^']+)'", lines[0])
    options = getattr(error, "options", None)
    if missing and options:
        group, _, choice = missing.group(1).rpartition("/")
        return f"{group}={choice}: no such option; choose one of {', '.join(options)}"
    if lines[0].startswith("Ambiguous value"):
        return f"{lines[0]}: add --multirun to sweep over it, or quote it as one value"
    if lines[0].startswith("Error parsing override") and len(lines) > 1:
        return f"{lines[0]}: {lines[1]}"
    return lines[0]


def check_overrides(
    prog: str, config_name: str, argv: Sequence[str], check: Callable[[Any], None] | None = None
) -> bool:
    """Compose ``config_name`` with the command line's overrides before anything heavy is imported.

    A misspelt key, an unknown option of a config group or an override that does not parse is then
    one usage-error line (Hydra itself prints several lines and exits with status 1); ``check``
    then vets the composed settings, so a bad value is reported before Hydra creates the run
    folder. Command lines with flags (``--help``, ``--cfg``, ``-m``) are left to Hydra, and
    ``hydra.*`` overrides are not composed, except ``hydra.searchpath`` (a user's own config
    folder, e.g. with a new ``model/*.yaml``) and Hydra's group choices (``hydra/launcher=…``).
    Returns whether the settings were checked here.
    """
    if any(arg.startswith("-") for arg in argv):
        return False
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    # Hydra's own settings are left to Hydra, except its search path and its group choices
    # (hydra/launcher=joblib), which decide what composes.
    overrides = [arg for arg in argv if not arg.lstrip("+~").startswith("hydra")]
    hydra_choices = [arg for arg in argv if arg.lstrip("+~").startswith(("hydra.searchpath", "hydra/"))]
    if not (overrides or hydra_choices) or GlobalHydra.instance().is_initialized():
        return False  # nothing to compose, or inside another Hydra application (tests)
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            cfg = compose(config_name, overrides=[*hydra_choices, *overrides])
    except (HydraException, OmegaConfBaseException) as error:
        if debug_requested():
            raise
        usage_error(prog, describe_override_error(error, config_name))
    if check is not None:
        exit_on_usage_error(prog)(check)(cfg)
    return True


def hydra_command(
    prog: str, config_name: str, check: Callable[[Any], None] | None = None, interrupted: str | None = None
) -> Callable[[Callable[..., T]], Callable[[], T]]:
    """``@hydra.main`` over ``conf/<config_name>.yaml`` with this module's error style.

    The command line's overrides are composed and vetted by ``check`` first (:func:`check_overrides`);
    where that cannot run (flags such as ``-m``: one check per job of the sweep), the task checks its
    configuration before it starts. Usage errors of the task are one line with exit status 2
    (:func:`exit_on_usage_error`; ``interrupted``: its line for Ctrl-C).
    """

    def decorate(task: Callable[..., T]) -> Callable[[], T]:
        import hydra

        checked_before = False

        @functools.wraps(task)  # Hydra names the job (and its log file) after the task's module
        def checked_task(cfg: Any) -> T:
            if check is not None and not checked_before:
                check(cfg)
            return task(cfg)

        hydra_main = hydra.main(version_base="1.3", config_path=f"pkg://{CONFIG_MODULE}", config_name=config_name)(
            exit_on_usage_error(prog, interrupted)(checked_task)
        )

        @functools.wraps(task)
        def entry() -> T:
            nonlocal checked_before
            checked_before = check_overrides(prog, config_name, sys.argv[1:], check)
            return hydra_main()

        return entry

    return decorate
