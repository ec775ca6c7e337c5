"""Optional compilation of the inner loops with Numba (the ``fast`` extra).

The control laws and the simulator's integrator have two implementations that compute the same
numbers in the same order: the readable NumPy code of :mod:`timescale.control` and
:mod:`timescale.sim.simulator`, and scalar loops (:mod:`timescale.control.kernels`,
:mod:`timescale.sim.fast`) that Numba compiles. Without Numba, or with the environment variable
``TIMESCALE_NUMBA=0``, only the NumPy code runs; the results are the same to the last bit
(tests/test_speed.py), only slower.

Nothing here imports Numba until :func:`enabled` or :func:`njit` is first called, so
``import timescale`` stays light.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

_state: dict[str, Any] = {"numba": None, "off": False}


def _numba() -> Any:
    """The numba module, or False where it is not installed or switched off by the environment."""
    if _state["numba"] is None:
        if os.environ.get("TIMESCALE_NUMBA", "1").strip().lower() in ("0", "false", "no", "off"):
            _state["numba"] = False
        else:
            try:
                import numba

                _state["numba"] = numba
            except ImportError:
                _state["numba"] = False
    return _state["numba"]


def enabled() -> bool:
    """True if the compiled kernels are used (Numba installed and not switched off)."""
    return not _state["off"] and bool(_numba())


def off() -> bool:
    """True inside :func:`disabled` (cheap: no import)."""
    return bool(_state["off"])


@contextmanager
def disabled() -> Iterator[None]:
    """Within this block, run the NumPy code only (for tests that compare the two)."""
    old = _state["off"]
    _state["off"] = True
    try:
        yield
    finally:
        _state["off"] = old


def njit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit`` with the settings every kernel needs, compiled on first call.

    IEEE arithmetic as NumPy's (no fastmath: no reassociation, no fused multiply-add), NumPy's
    error model (x/0 gives inf or nan, as in the NumPy code, instead of raising), and the
    compiled code cached on disk so later processes load it instead of compiling. Without Numba
    the function is returned as it is (it is then never called on the fast path).
    """
    nb = _numba()
    if not nb:
        return fn
    return nb.njit(cache=True, nogil=True, error_model="numpy")(fn)  # type: ignore[no-any-return]


def entry(fn: Callable[..., Any], *example: Any) -> Callable[..., Any]:
    """The compiled entry point of kernel ``fn`` for arguments typed like ``example``.

    Calling it skips Numba's dispatcher, which types every argument of every call (a third of
    a small kernel's cost). The caller must pass arguments of exactly those types (float64
    C-contiguous arrays, floats, ints). Without Numba: ``fn`` itself.
    """
    nb = _numba()
    if not nb:
        return fn
    sig = tuple(nb.typeof(a) for a in example)
    fn.compile(sig)  # type: ignore[attr-defined]
    return fn.overloads[sig].entry_point  # type: ignore[attr-defined, no-any-return]
