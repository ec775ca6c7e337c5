"""The command line called in-process, for the tests of ``timescale.cli`` (not a test module)."""

from __future__ import annotations

import contextlib
import io

from timescale.cli import main


def call(argv: list[str]) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``main(argv)`` with both captured; an argparse error
    (SystemExit) gives its code."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, out.getvalue(), err.getvalue()
