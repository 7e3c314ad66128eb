"""The ``flexantenna`` command line.  No logic of its own: it parses, calls, prints.

Exit codes: 0 done (an experiment: completed); 1 some campaign tasks raised (the same
command retries them); 2 a user error, reported in one line ``flexantenna: error: ...``;
3 the experiment ended in an abort or safety state (its summary is still printed and
written); 130 interrupted.  Only a :class:`~flexantenna.errors.UserError` (or a file-system
error) is a one-line error: anything else is a bug and shows its traceback.

Building the parser imports no numerical code (numpy, scipy, python-control, matplotlib,
sympy, pyarrow, dask): each command imports what it needs when it runs, so ``--help`` is
quick.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

# A real-time process (a served twin, a run on a rig) keeps numpy's BLAS to one thread: a
# multi-threaded expm in the plant would take the cores the other loop runs on.  It must
# be set before numpy is first imported, which the commands do.
if {"serve", "--hil", "--hardware"} & set(sys.argv[1:]):
    for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_name, "1")

from ..errors import UserError
from . import experiments, model, rig
from .common import EXIT_INTERRUPTED, EXIT_USER_ERROR

__all__ = ["build_parser", "main"]


class _VersionAction(argparse.Action):
    """``--version``: the installed version, looked up only when asked for (reading the
    package metadata is a good part of a ``--help``'s time)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS, help: str | None = None) -> None:  # fmt: skip
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "show program's version number and exit")  # fmt: skip

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        from .._version import __version__

        print(f"flexantenna {__version__}")
        parser.exit()


def _common_options() -> argparse.ArgumentParser:
    """``-v`` and ``-q``, which every command takes."""
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_mutually_exclusive_group()
    group.add_argument(
        "-v",
        "--verbose",
        dest="verbosity",
        action="count",
        default=0,
        help="say more (-v: what is being done; -vv: debugging detail)",
    )
    group.add_argument(
        "-q",
        "--quiet",
        dest="verbosity",
        action="store_const",
        const=-1,
        help="only errors: no progress bars, no warnings",
    )
    return common


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    parser = argparse.ArgumentParser(
        prog="flexantenna",
        description="Force control of flexible-link haptic antennas (Haro-Olmo et al. 2024).",
        epilog="Exit codes: 0 done, 1 campaign tasks failed, 2 user error, "
        "3 the experiment aborted or stopped for safety, 130 interrupted.",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = _common_options()
    model.add_commands(sub, common)
    experiments.add_commands(sub, common)
    rig.add_commands(sub, common)
    return parser


def _configure_logging(verbosity: int) -> None:
    level = {-1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO}.get(verbosity, logging.DEBUG)
    logging.basicConfig(level=level, format="flexantenna: %(message)s", stream=sys.stderr)
    logging.getLogger("flexantenna").setLevel(level)


MAX_ERROR_CHARS = 400
"""A one-line error longer than this is cut in its middle (a value repeated in full, a
200,000-character string, would fill the terminal)."""


def _one_line(text: str) -> str:
    if len(text) <= MAX_ERROR_CHARS:
        return text
    half = MAX_ERROR_CHARS // 2
    return f"{text[:half]} [... {len(text) - 2 * half} characters ...] {text[-half:]}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    _configure_logging(getattr(args, "verbosity", 0))
    if getattr(args, "out", "") is None and hasattr(args, "out_default"):
        args.out = args.out_default
    try:
        status: int = args.func(args)
    except UserError as exc:
        print(f"flexantenna: error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as exc:  # the file or directory the user named, not a staging one's
        name = str(exc.filename or "")
        if ".staging-" in name:
            name = str(Path(name).parent)
        what = f"{name}: {exc.strerror}" if name and exc.strerror else str(exc)
        print(f"flexantenna: error: {_one_line(what)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("flexantenna: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return status
