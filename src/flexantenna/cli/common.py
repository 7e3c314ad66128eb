"""What every command shares: argument types, the parameter file, JSON output, exit codes."""

from __future__ import annotations

import argparse
import ipaddress
import json
import logging
import math
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import UserError
from ..jsonutil import jsonable

if TYPE_CHECKING:
    from ..params import SystemParams

__all__ = [
    "DEFAULTS_FORMATTER",
    "EXIT_ABORTED",
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USER_ERROR",
    "add_command",
    "add_realtime_options",
    "floats",
    "headless",
    "number",
    "one_executor",
    "out_dir",
    "params_of",
    "port",
    "positive_int",
    "print_json",
    "progress_on",
    "seed",
]

EXIT_OK = 0
"""The command did what was asked (an experiment: it completed)."""
EXIT_FAILED = 1
"""Some campaign tasks raised (listed in ``failures.jsonl``; the same command retries them)."""
EXIT_USER_ERROR = 2
"""Bad input: a bad option, value or file (one line on stderr)."""
EXIT_ABORTED = 3
"""The experiment ended in an abort or safety state (its summary is still printed and written)."""
EXIT_INTERRUPTED = 130
"""Interrupted (Ctrl-C); what finished is kept."""

log = logging.getLogger("flexantenna")


class DefaultsFormatter(argparse.HelpFormatter):
    """``--help`` shows each option's default, where it has one worth showing."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" in text
            or default is None
            or default is False
            or default == argparse.SUPPRESS
            or action.option_strings in (["-v", "--verbose"], ["-q", "--quiet"])
            or not action.option_strings
        ):
            return text
        return f"{text} (default: %(default)s)" if text else "default: %(default)s"


DEFAULTS_FORMATTER = DefaultsFormatter
"""Every command's ``--help`` shows the defaults."""


def floats(text: str) -> tuple[float, ...]:
    """A comma-separated list of finite numbers (an argparse type).

    Parameters
    ----------
    text : str
        The option's value.
    """
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} holds a value that is not finite")
    return values


def number(text: str) -> float:
    """A finite number (an argparse type).

    Parameters
    ----------
    text : str
        The option's value.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")


def host(text: str) -> str:
    """A host: an IP address or a host name of dot-separated labels (an argparse type).

    Parameters
    ----------
    text : str
        The option's value.
    """
    try:
        ipaddress.ip_address(text)
        return text
    except ValueError:
        pass
    name = text[:-1] if text.endswith(".") else text
    if not name or len(name) > 253 or not all(_LABEL.fullmatch(x) for x in name.split(".")):
        raise argparse.ArgumentTypeError(f"{text!r} is not an IP address or a host name")
    return text


CONTACT_MIN_ND = 1e-3
"""The nearest contact point to the clamp the model's commands take (a thousandth of the
rod: nearer, it is the clamp, and the pinned rod's matrices are singular)."""


def contact_point(text: str) -> float:
    """A contact point in ``[CONTACT_MIN_ND, 1]``, as a fraction of the rod (an argparse
    type).

    Parameters
    ----------
    text : str
        The option's value.
    """
    value = number(text)
    if not CONTACT_MIN_ND <= value <= 1.0:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a contact point in [{CONTACT_MIN_ND:g}, 1] (a fraction of the rod)"
        )
    return value


def _integer(text: str, lo: int, hi: int | None, bounds: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < lo or (hi is not None and value >= hi):
        raise argparse.ArgumentTypeError(f"{text!r} must be {bounds}")
    return value


def add_realtime_options(p: argparse.ArgumentParser) -> None:
    """``--rt-priority N`` and ``--lock-memory`` (a real-time loop; docs/hardware.md)."""
    p.add_argument("--rt-priority", type=rt_priority, metavar="N",
                   help="ask for SCHED_FIFO at this priority (needs CAP_SYS_NICE)")  # fmt: skip
    p.add_argument("--lock-memory", action="store_true",
                   help="ask for mlockall (needs CAP_IPC_LOCK or ulimit -l)")  # fmt: skip


def rt_priority(text: str) -> int:
    """A ``SCHED_FIFO`` priority, 1-99 (an argparse type).

    Parameters
    ----------
    text : str
        The option's value.
    """
    return _integer(text, 1, 99, "in [1, 99]")


def port(text: str) -> int:
    """A UDP/TCP port, 0-65535 (0: the OS picks one)."""
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port in [0, 65535]")
    return int(text)


def out_dir(text: str) -> Path:
    """An output directory: checked before any work is done (not a file, writable, or
    creatable under a writable directory)."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path is no directory")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file, not a directory")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {str(existing)!r} is a file, not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "" if existing == path else f" (in {str(existing)!r})"
        raise argparse.ArgumentTypeError(f"{text!r}: cannot write there{where}")
    return path


def positive_int(text: str) -> int:
    """An integer >= 1 (an argparse type).

    Parameters
    ----------
    text : str
        The option's value.
    """
    return _integer(text, 1, None, ">= 1")


def seed(text: str) -> int:
    """A seed: an integer in [0, 2**32) (an argparse type, refused before anything runs).

    Parameters
    ----------
    text : str
        The option's value.
    """
    return _integer(text, 0, 2**32, "in [0, 2**32)")


def print_json(obj: dict[str, Any]) -> None:
    """Print one JSON object on stdout (NaN and infinity as null).

    Parameters
    ----------
    obj : dict
        The object.
    """
    print(json.dumps(jsonable(obj), allow_nan=False))


def params_of(args: argparse.Namespace) -> SystemParams:
    """The ``--params`` file's parameters, or the prototype's.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from ..params import SystemParams, load_params

    path = getattr(args, "params", None)
    return load_params(path) if path else SystemParams()


def progress_on(args: argparse.Namespace) -> bool:
    """Whether to show progress bars: not with ``--json`` or ``-q``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    return not getattr(args, "json", False) and getattr(args, "verbosity", 0) >= 0


def headless() -> None:
    """Draw figures without a display (the command line writes files, it shows nothing)."""
    import matplotlib

    matplotlib.use("Agg")


def add_command(
    sub: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
    name: str,
    help_text: str,
) -> argparse.ArgumentParser:
    """A subcommand with the common options (``-v``, ``-q``) and defaults in its ``--help``.

    Parameters
    ----------
    sub : argparse subparsers
        Where to add it.
    common : argparse.ArgumentParser
        The options every command has.
    name : str
        The command.
    help_text : str
        Its one-line description.
    """
    return sub.add_parser(
        name, help=help_text, parents=[common], formatter_class=DEFAULTS_FORMATTER
    )


def one_executor(args: argparse.Namespace) -> None:
    """Refuse ``--workers`` together with ``--scheduler``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    if args.workers is not None and args.scheduler is not None:
        raise UserError(
            "give --workers (this machine) or --scheduler (a Dask cluster), not both; "
            "a cluster's size is set by its workers"
        )
