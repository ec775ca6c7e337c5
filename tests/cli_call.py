"""The command line called in-process, for the tests of ``timescale.cli`` (not a test module)."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest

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


def call_keeping(argv: list[str], module: Any, name: str) -> tuple[int, str, str, list[Any]]:
    """:func:`call` with ``module.name`` wrapped so that what each of its calls returns is kept,
    in order: (exit code, stdout, stderr, the values)."""
    kept: list[Any] = []
    original = getattr(module, name)

    def keep(*args: Any, **kwargs: Any) -> Any:
        kept.append(original(*args, **kwargs))
        return kept[-1]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(module, name, keep)
        code, out, err = call(argv)
    return code, out, err, kept


def npz_series(path: Path) -> dict[str, np.ndarray]:
    """Every array of the .npz file ``path``, loaded."""
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}
