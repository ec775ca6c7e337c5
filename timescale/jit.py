"""Compilation of the inner loops with Numba (a dependency of the package).

The control laws and the simulator's compiled stages are scalar loops
(:mod:`timescale.control.kernels`, the phase-plane passes of :mod:`timescale.plan.phase_plane`)
written once; Numba compiles them. With the environment variable ``TIMESCALE_NUMBA=0`` (or
Numba missing) the same functions run as plain Python, slower; the simulator then takes its
NumPy loop around the same laws.

Nothing here imports Numba until a kernel is first called or :func:`enabled` is asked, so
``import timescale`` stays light.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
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


@contextmanager
def disabled() -> Iterator[None]:
    """Within this block :func:`enabled` is False: the simulator takes its NumPy loop (the same
    kernels, called through ``Controller.law`` and ``torque``) instead of the compiled stages
    (for tests that compare the two loops)."""
    old = _state["off"]
    _state["off"] = True
    try:
        yield
    finally:
        _state["off"] = old


class _Lazy:
    """A kernel not compiled yet: its module's kernels are compiled (or, without Numba, left as
    Python functions) together at the first call of any of them, and put in place of these
    stand-ins in the module, so that a kernel that calls another finds the compiled one."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.py_func = fn
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__doc__ = fn.__doc__
        self.__module__ = fn.__module__
        self.__wrapped__ = fn

    def resolve(self) -> Callable[..., Any]:
        """The compiled kernel (or the Python function without Numba)."""
        _materialize(self.__module__)
        return _done[(self.__module__, self.__name__)]

    def __call__(self, *args: Any) -> Any:
        return self.resolve()(*args)


_pending: dict[str, list[_Lazy]] = {}
_done: dict[tuple[str, str], Callable[..., Any]] = {}


def _materialize(module: str) -> None:
    """Compile every pending kernel of ``module`` and replace its stand-in there."""
    import sys

    lazies = _pending.pop(module, None)
    if lazies is None:
        return
    nb = _numba()
    mod = sys.modules[module]
    # a kernel of another module imported by name (the laws call the compiled path evaluation
    # of timescale.plan.path_kernel): compile that module first and bind the compiled function,
    # since Numba can call a dispatcher, not a stand-in
    for name, value in list(vars(mod).items()):
        if isinstance(value, _Lazy) and value.__module__ != module:
            setattr(mod, name, value.resolve())
    if nb:  # Numba picks a function's cache directory when it is decorated
        old = nb.config.CACHE_DIR
        nb.config.CACHE_DIR = cache_dir(old)
    try:
        for lazy in lazies:
            fn = lazy.py_func
            real = nb.njit(cache=True, nogil=True, error_model="numpy")(fn) if nb else fn
            _done[(module, lazy.__name__)] = real
            if getattr(mod, lazy.__name__, None) is lazy:
                setattr(mod, lazy.__name__, real)
    finally:
        if nb:
            nb.config.CACHE_DIR = old


def kernel_digest(root: Path) -> str:
    """SHA-256 (hex) of the sources of every module under ``root`` that defines a kernel
    (``@njit``), with their paths relative to ``root``, in sorted order."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"@njit" in text:
            h.update(path.relative_to(root).as_posix().encode())
            h.update(b"\0")
            h.update(text)
            h.update(b"\0")
    return h.hexdigest()


def cache_dir(base: str | None = None) -> str:
    """Where Numba caches the kernels: ``base`` (Numba's ``NUMBA_CACHE_DIR``; by default the
    package's own ``__pycache__/numba``) / ``timescale-<digest>``, the digest of every kernel
    source of the package (:func:`kernel_digest`, also of this file: the compile settings).
    Numba keys its cache on the source file of each function alone, so a kernel that calls one
    in another file kept running the old callee after that file changed; keyed by the digest,
    a change in any kernel source starts a fresh cache. Where the directory is not writable
    Numba falls back to its own locations."""
    root = Path(__file__).parent
    if "digest" not in _state:
        _state["digest"] = kernel_digest(root)[:16]
    top = base or str(root / "__pycache__" / "numba")
    return os.path.join(top, "timescale-" + _state["digest"])


def njit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit`` with the settings every kernel needs, applied at the first call.

    IEEE arithmetic as NumPy's (no fastmath: no reassociation, no fused multiply-add), NumPy's
    error model (x/0 gives inf or nan instead of raising), and the compiled code cached on
    disk so later processes load it instead of compiling. Without Numba (or with
    ``TIMESCALE_NUMBA=0``) the function runs as plain Python, the same code. Nothing is
    imported or compiled when the module is imported (``import timescale`` stays light): the
    module's kernels are compiled together at the first call of any of them (:class:`_Lazy`).
    """
    lazy = _Lazy(fn)
    _pending.setdefault(fn.__module__, []).append(lazy)
    return lazy


#: the compiled entry points :func:`entry` found, by kernel and argument kinds (:func:`_kind`)
_ENTRIES: dict[tuple[Any, ...], Callable[..., Any]] = {}


def entry(fn: Callable[..., Any], *example: Any) -> Callable[..., Any]:
    """The compiled entry point of kernel ``fn`` for arguments typed like ``example``.

    Calling it skips Numba's dispatcher, which types every argument of every call (a third of
    a small kernel's cost). The caller must pass arguments of exactly those types (float64
    C-contiguous arrays, floats, ints). Without Numba: ``fn`` itself.

    Looked up once per process by the kernel and what Numba types each argument by
    (:func:`_kind`): a retarget installs a new plan and builds its controller's law again,
    whose arrays are typed as the last ones were. Typing the examples took 24 µs a lookup
    (3 µs from the cache; the plan clock's slots on UR5), and a retarget makes four (the
    law's tick, evaluation and advance, the plan clock's update): about 0.08 ms of its
    5.5–6 ms.
    """
    if isinstance(fn, _Lazy):
        fn = fn.resolve()
    nb = _numba()
    if not nb:
        return fn
    kinds = tuple(_kind(a) for a in example)
    key = (fn, *kinds) if None not in kinds else None
    found = _ENTRIES.get(key) if key is not None else None
    if found is None:
        sig = tuple(nb.typeof(a) for a in example)
        fn.compile(sig)  # type: ignore[attr-defined]
        found = fn.overloads[sig].entry_point  # type: ignore[attr-defined]
        if key is not None:
            _ENTRIES[key] = found
    return found  # type: ignore[no-any-return]


def _kind(a: Any) -> Any:
    """What Numba types an argument by: an array's dtype, dimensions, layout, writability and
    alignment; a scalar's Python type; a tuple's items. None: not known here (not cached)."""
    import numpy as np

    if isinstance(a, np.ndarray):
        f = a.flags
        return (a.dtype.str, a.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
    if isinstance(a, bool | int | float | complex | np.generic):
        return type(a)
    if isinstance(a, tuple):
        items = tuple(_kind(x) for x in a)
        return None if None in items else ("tuple", *items)
    return None
