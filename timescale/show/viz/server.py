"""The meshcat server: started as a subprocess, fed commands, always killed at the end.

``meshcat.Visualizer()`` starts a ZeroMQ/Tornado server as a subprocess (in a session of its
own). It keeps the scene as a tree and replays it to every browser that connects, and it also
renders the scene as a self-contained HTML page (``static_html()``), so the exported page and
the live viewer show the same commands. The server is always killed and reaped afterwards
(meshcat's own ``Visualizer.close()`` raises ``AttributeError`` in 0.3.2).
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
from collections.abc import Iterator, Sequence
from typing import Any

from timescale.exceptions import TimescaleError

_ZMQ_TIMEOUT_MS = 120_000


class MeshcatServerError(TimescaleError, RuntimeError):
    """The meshcat server subprocess did not start or did not answer."""


def import_meshcat() -> None:
    """Import meshcat without its pyzmq deprecation warning (zmq.eventloop.ioloop)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat.servers.zmqserver  # noqa: F401


@contextlib.contextmanager
def meshcat_session() -> Iterator[Any]:
    """A ``meshcat.Visualizer`` on its own server subprocess, killed and reaped on exit."""
    import_meshcat()
    import meshcat
    import zmq

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL on start
            vis = meshcat.Visualizer()
    except RuntimeError as exc:
        raise MeshcatServerError(f"the meshcat server did not start: {exc}") from None
    window = vis.window
    try:
        window.zmq_socket.setsockopt(zmq.RCVTIMEO, _ZMQ_TIMEOUT_MS)
        window.zmq_socket.setsockopt(zmq.SNDTIMEO, _ZMQ_TIMEOUT_MS)
        yield vis
    except zmq.Again:
        raise MeshcatServerError(
            f"the meshcat server did not answer within {_ZMQ_TIMEOUT_MS / 1000:g} s"
        ) from None
    finally:
        shutdown(window)


def shutdown(window: Any) -> None:
    """Close the socket, kill the server's process group and reap it."""
    with contextlib.suppress(Exception):
        window.zmq_socket.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is None:
        return
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # meshcat starts it in a session of its own
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            with contextlib.suppress(OSError):
                stream.close()


class _Command:
    """A ready meshcat command (a dict with ``type`` and ``path``) for ``ViewerWindow.send``."""

    __slots__ = ("data",)

    def __init__(self, data: dict[str, Any]) -> None:
        self.data = data

    def lower(self) -> dict[str, Any]:
        return self.data


def send(vis: Any, commands: Sequence[dict[str, Any]]) -> None:
    """Send the commands (from :func:`~timescale.show.viz.scene.build_scene`) in order."""
    for command in commands:
        vis.window.send(_Command(command))


def static_html(vis: Any) -> str:
    """The server's scene as one self-contained HTML page (meshcat's JavaScript inlined)."""
    html = vis.static_html()
    if not isinstance(html, str) or "MeshCat.Viewer" not in html:
        raise MeshcatServerError("the meshcat server returned no scene")
    return html
