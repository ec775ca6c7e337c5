"""Headless Chromium: a page (an exported file or the live viewer's URL) rendered to a PNG.

Chromium runs with a fresh profile, WebGL on SwiftShader (software, no GPU), no network
services, and its virtual time: the page's clock (hence the animation) advances ``wait_ms`` of
virtual time, however long the meshes take to parse, then the window is captured.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from timescale.exceptions import TimescaleError

#: Where :func:`screenshot` looks for Chromium (Debian's package; see ``.ci/browser.sh``).
CHROMIUM = "/usr/bin/chromium"


class BrowserNotFoundError(TimescaleError, FileNotFoundError):
    """Headless Chromium is not installed where :func:`screenshot` looks."""


class ScreenshotError(TimescaleError, RuntimeError):
    """Chromium ran but produced no PNG (or timed out)."""


def screenshot(
    page: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (1024, 768),
    wait_ms: int = 1000,
    at: float | None = None,
    chromium: str | os.PathLike[str] | None = None,
    timeout: float = 180.0,
) -> Path:
    """Render a page in headless Chromium to a PNG.

    Args:
        page: an HTML file (e.g. from :func:`~timescale.show.viz.record_html`), or an
            ``http://`` URL (e.g. the live viewer's, printed by
            :func:`~timescale.show.viz.view_live`).
        png_path: the PNG to write (atomically; parent folders are created).
        size: window ``(width, height)`` [px].
        wait_ms: virtual time [ms] the page runs before the capture. A playing animation keeps
            Chromium rendering frames in software, so this costs wall time too.
        at: show the motion paused at this time [s] of the page's time readout, the motion's
            own clock (through the ``#t=`` fragment that exported pages understand: the frame
            whose readout is nearest), for a reproducible picture; ``None`` captures whatever
            the page shows after ``wait_ms`` (the animation playing).
        chromium: the Chromium executable (default :data:`CHROMIUM`).
        timeout: wall-clock limit [s] for Chromium.

    Returns:
        The PNG path.

    Raises:
        BrowserNotFoundError: if Chromium is not installed (``bash .ci/browser.sh`` installs it).
        FileNotFoundError: if ``page`` is neither a URL nor an existing file.
        ScreenshotError: if Chromium fails, times out or writes no PNG.
    """
    from timescale.show.viz.scene import VizError

    exe = find_chromium(chromium)
    text = os.fspath(page)
    if text.startswith(("http://", "https://")):
        url = text
    else:
        html = Path(text).resolve()
        if not html.is_file():
            raise FileNotFoundError(f"no such HTML file: '{html}'")
        url = html.as_uri()
    width, height = (int(v) for v in size)
    if width <= 0 or height <= 0:
        raise VizError(f"size must be two positive integers, got {size!r}")
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=".png", dir=out.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    tmp.unlink()  # Chromium must create it: an empty file left behind would look like success
    try:
        with tempfile.TemporaryDirectory(prefix="timescale-chromium-") as profile:
            cmd = [
                exe,
                *chromium_flags(profile),
                f"--screenshot={tmp}",
                f"--window-size={width},{height}",
                f"--virtual-time-budget={int(wait_ms)}",
                url + ("" if at is None else f"#t={float(at):.6g}"),
            ]
            code, log = _run_chromium(cmd, timeout)
        if code != 0 or not tmp.is_file() or tmp.stat().st_size == 0:
            tail = "\n".join(log.strip().splitlines()[-8:])
            raise ScreenshotError(f"chromium exited with code {code} and wrote no PNG:\n{tail}")
        with tmp.open("rb") as fh:
            if fh.read(8) != b"\x89PNG\r\n\x1a\n":
                raise ScreenshotError(f"chromium wrote a file that is not a PNG: '{tmp}'")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def chromium_flags(profile_dir: str | os.PathLike[str]) -> list[str]:
    """The command-line flags :func:`screenshot` passes to headless Chromium.

    ``--use-angle=swiftshader --enable-unsafe-swiftshader`` give WebGL without a GPU (newer
    Chromium no longer falls back to SwiftShader for WebGL on its own);
    ``--run-all-compositor-stages-before-draw`` keeps virtual time from running while the page
    is still busy (without it, a scene that takes longer to load than the budget and then stops
    drawing, e.g. paused with ``at``, is never captured: Chromium waits forever); the rest keep
    Chromium off the network and out of the user's profile.
    """
    return [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-quic",
        "--no-first-run",
        "--no-default-browser-check",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-extensions",
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        "--run-all-compositor-stages-before-draw",
        f"--user-data-dir={os.fspath(profile_dir)}",
    ]


def find_chromium(chromium: str | os.PathLike[str] | None = None) -> str:
    """The Chromium executable: ``chromium``, ``$TIMESCALE_CHROMIUM``, :data:`CHROMIUM` or
    ``chromium`` on the PATH; else :class:`BrowserNotFoundError`."""
    candidates = [os.fspath(chromium)] if chromium is not None else []
    if chromium is None:
        env = os.environ.get("TIMESCALE_CHROMIUM")
        if env:
            candidates.append(env)
        candidates.append(CHROMIUM)
        found = shutil.which("chromium")
        if found:
            candidates.append(found)
    for c in candidates:
        if os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    raise BrowserNotFoundError(
        f"headless Chromium not found (looked for {', '.join(candidates) or CHROMIUM}); "
        "install it with `bash .ci/browser.sh` (Debian: apt-get install chromium)"
    )


def _run_chromium(cmd: Sequence[str], timeout: float) -> tuple[int, str]:
    """Run Chromium in a session of its own; on timeout kill its whole process group."""
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(
            list(cmd),
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            code = -9
        finally:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)  # helpers (zygote, GPU) that outlived it
            proc.wait()
        log.seek(0)
        text = log.read().decode("utf-8", "replace")
    if code == -9:
        text += f"\n(timed out after {timeout:g} s)"
    return code, text
