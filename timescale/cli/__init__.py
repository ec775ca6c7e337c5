"""The ``timescale`` command line: ``robots``, ``run``, ``paper``, ``bench``, ``sweep``.

One module per command (argument parsing and printing only; the work is done by the layers
below). ``main(argv)`` returns the exit code, so tests call it directly. Bad input prints one
line, ``timescale: error: ...``, and returns 2; nothing asked to be written is left
half-written.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from timescale import __version__
from timescale.cli import bench, paper, robots, run, sweep
from timescale.cli.common import EXIT_ERROR, EXIT_OK, PROGRESS_DELAY, Parser, progress
from timescale.exceptions import LimitWarning, SettingsError, TimescaleError

__all__ = ["EXIT_ERROR", "EXIT_OK", "PROGRESS_DELAY", "build_parser", "main", "progress"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command (``timescale --help``)."""
    p = Parser(
        prog="timescale",
        description="Minimum-time point-to-point motion of serial arms under torque limits, "
        "tracked with dynamic time scaling (ISA Transactions 2006) on Pinocchio.",
    )
    p.add_argument("--version", action="version", version=f"timescale {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in (robots, run, paper, bench, sweep):
        command.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``timescale`` command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_OK
    try:
        with np.errstate(all="ignore"), _notes():  # a diverging run: one SimulationError
            code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows up here, inside the try, not at exit
        return code
    except TimescaleError as exc:
        print(f"timescale: error: {_as_option(exc, parser, args)}", file=sys.stderr)
        return EXIT_ERROR
    except MemoryError:
        print(
            "timescale: error: out of memory (a very long --duration, a tiny --dt or a very "
            "high --rate?)",
            file=sys.stderr,
        )
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("timescale: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away, e.g. 'timescale robots | head'
        _silence_stdout()
        return 141  # 128 + SIGPIPE, as a shell reports it


@contextlib.contextmanager
def _notes() -> Iterator[None]:
    """Print each :class:`~timescale.exceptions.LimitWarning` once, as one line
    ``timescale: note: ...`` on stderr (other warnings as Python prints them)."""
    original = warnings.showwarning

    def show(message: Any, category: Any, *rest: Any, **kw: Any) -> None:
        if isinstance(category, type) and issubclass(category, LimitWarning):
            print(f"timescale: note: {message}", file=sys.stderr)
        else:
            original(message, category, *rest, **kw)

    with warnings.catch_warnings():
        warnings.simplefilter("default", LimitWarning)
        warnings.showwarning = show
        yield


def _as_option(
    exc: TimescaleError, parser: argparse.ArgumentParser, args: argparse.Namespace
) -> TimescaleError:
    """A setting the library names as in Python (``torque_max``) renamed to the command's
    option (``--torque-max``) with the value as typed, when the command has that option; the
    user then reads which option to fix."""
    if not isinstance(exc, SettingsError) or exc.name.startswith("-"):
        return exc
    option = "--" + exc.name.replace("_", "-")
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command = sub.choices.get(args.command)
    if command is None or option not in {s for a in command._actions for s in a.option_strings}:
        return exc
    typed = getattr(args, exc.name, None)
    return SettingsError(option, exc.value if typed is None else typed, exc.reason)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's final flush does not fail again."""
    import os

    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (captured in tests)
        return
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, fd)
    os.close(null)
