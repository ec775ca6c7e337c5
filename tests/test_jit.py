"""Tests of timescale.jit: the lazy kernels, and the cache key of Numba's on-disk cache."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from timescale import jit


def test_cache_key_follows_every_kernel_source(tmp_path: Path) -> None:
    """The digest that keys the cache changes when any module defining a kernel changes (also
    one other than the caller's: a kernel calling into another file must not load a stale
    callee), and not when a module without kernels changes."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("@njit\ndef f(x):\n    return x\n")
    (pkg / "sub" / "b.py").write_text("@njit\ndef g(x):\n    return 2 * x\n")
    (pkg / "c.py").write_text("def h(x):\n    return x\n")
    first = jit.kernel_digest(pkg)
    (pkg / "c.py").write_text("def h(x):\n    return -x\n")
    assert jit.kernel_digest(pkg) == first
    (pkg / "sub" / "b.py").write_text("@njit\ndef g(x):\n    return 3 * x\n")
    second = jit.kernel_digest(pkg)
    assert second != first
    (pkg / "a.py").write_text("@njit\ndef f(x):\n    return x + 0\n")
    assert jit.kernel_digest(pkg) not in (first, second)
    assert jit.cache_dir("/base").startswith("/base/timescale-")


def test_importing_the_kernels_compiles_nothing() -> None:
    """Importing timescale.control (and its kernels) neither imports Numba nor compiles: the
    kernels are stand-ins until the first call, which runs the compiled (or plain Python) one."""
    code = (
        "import sys; import timescale.control.kernels as K; "
        "print('numba' in sys.modules, type(K.clip_into).__name__); "
        "print(K.clip_into(3.0, 0.0, 1.0), type(K.clip_into).__name__ != '_Lazy')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = out.stdout.split("\n")
    assert lines[0] == "False _Lazy"
    assert lines[1] == "1.0 True"


def test_an_entry_point_is_found_once_per_kind_of_arguments() -> None:
    """:func:`jit.entry` looked up again for arguments of the same kinds (dtype, dimensions,
    layout, writability; a scalar's type) is the entry point it found first, and it computes
    what the kernel computes; arrays Numba types differently (read-only, Fortran-ordered) get
    their own entry point, each also right."""
    import numpy as np
    import pytest

    import timescale.control.kernels as K

    if not jit.enabled():
        pytest.skip("Numba is off: entry is the Python function itself")
    P = np.array([[1.0, -7.0, 2.0], [-3.0, 0.5, 4.0]])
    first = jit.entry(K.row_max_abs, P, 0)
    assert jit.entry(K.row_max_abs, np.zeros((5, 2)), 3) is first
    assert first(P, 0) == 7.0 and first(P, 1) == 4.0
    frozen = P.copy()
    frozen.flags.writeable = False
    for other in (frozen, np.asfortranarray(P)):
        found = jit.entry(K.row_max_abs, other, 0)
        assert found is not first and found(other, 1) == 4.0
        assert jit.entry(K.row_max_abs, other, 1) is found
