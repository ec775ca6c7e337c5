"""Size and headless-Chromium render time of a ``--scheme all`` page, for every serial arm.

    PYTHONPATH=$PWD python examples/page_sizes.py [ROBOT ...] [--before DIR] [--timeout S]

For each arm of ``timescale robots`` (or the ones named), three smooth rest-to-rest moves
(1.0, 1.2 and 1.4 s, like the three schemes of ``timescale run --scheme all``) from the
neutral pose to a goal 0.6 rad away are exported with :func:`timescale.show.viz.record_html`
(labels tracking / dahl_nielsen / time_scaling, goal ghost), then rendered by
:func:`timescale.show.viz.screenshot` in headless Chromium (software WebGL, 1024 x 768):

* page: its size [MB];
* paused: the wall time [s] Chromium needs (its start included) to load the page and capture
  it paused 0.9 s into the clip (``at=0.9``);
* playing: the same for the picture after 1 s of the animation playing (the default
  screenshot, what a viewer sees first; every frame is drawn in software);
* cpu: the CPU time [s] of all of Chromium's processes for "playing" (sampled from /proc). On a
  shared machine the wall times depend on the load; CPU time much less.

``--before DIR`` measures an older checkout too (``git archive <commit> | tar -x -C DIR``), arm
by arm, interleaved with this one so that both see the same load, and prints both. Only the
public functions are used, so any checkout with ``record_html`` and ``screenshot`` works. A
render slower than ``--timeout`` [s] is reported as ``>timeout``. This is a benchmark that
prints numbers, not a test.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

_CLK = os.sysconf("SC_CLK_TCK")


def serial_arms() -> list[str]:
    """The names ``timescale robots`` lists (those that load as serial arms)."""
    from timescale import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(["robots"])
    lines = out.getvalue().splitlines()[1:]
    return [line.split()[0] for line in lines if line and not line.startswith("(")]


def tracks(robot) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """Three smooth moves (1.0, 1.2, 1.4 s) to one goal, and that goal."""
    q0 = np.clip(robot.neutral(), robot.q_lower, robot.q_upper)
    q1 = np.clip(q0 + 0.6, robot.q_lower, robot.q_upper)
    out = []
    for duration in (1.0, 1.2, 1.4):
        t = np.linspace(0.0, duration, 201)
        s = (1.0 - np.cos(np.pi * t / duration)) / 2.0
        out.append((t, q0 + s[:, None] * (q1 - q0)))
    return out, q1


class SessionCPU:
    """CPU time [s] of the processes in the sessions whose leader's command line contains
    ``marker`` (Chromium runs in a session of its own), sampled every 50 ms."""

    def __init__(self, marker: str) -> None:
        self.marker = marker.encode()
        self.used: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        sessions: set[int] = set()
        while not self._stop.is_set():
            for entry in os.listdir("/proc"):
                if not entry.isdigit():
                    continue
                pid = int(entry)
                try:
                    with open(f"/proc/{pid}/stat") as fh:
                        fields = fh.read().rsplit(")", 1)[1].split()
                    sid, cpu = int(fields[3]), (int(fields[11]) + int(fields[12])) / _CLK
                    if sid == pid and sid not in sessions:
                        with open(f"/proc/{pid}/cmdline", "rb") as fh:
                            if self.marker in fh.read():
                                sessions.add(sid)
                    if sid in sessions:
                        self.used[pid] = max(self.used.get(pid, 0.0), cpu)
                except (OSError, ValueError, IndexError):
                    continue
            self._stop.wait(0.05)

    def __enter__(self) -> SessionCPU:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    @property
    def total(self) -> float:
        return sum(self.used.values())


def measure(name: str, folder: Path, timeout: float) -> dict[str, float | None]:
    """One arm: page size [MB], write, paused and playing render wall times [s], CPU [s]."""
    try:
        from timescale import ScreenshotError, load_robot, record_html, screenshot
    except ImportError:  # an older checkout (--before) whose public face lacks these names
        from timescale.model.robot import load_robot
        from timescale.show.viz import ScreenshotError, record_html, screenshot

    robot = load_robot(name)
    tr, goal = tracks(robot)
    page = folder / f"{name}.html"
    t0 = time.perf_counter()
    record_html(robot, tr, page, goal=goal, labels=["tracking", "dahl_nielsen", "time_scaling"])
    row: dict[str, float | None] = {
        "mb": page.stat().st_size / 1e6,
        "write": time.perf_counter() - t0,
    }
    for key, at in (("paused", 0.9), ("playing", None)):
        png = folder / f"{name}_{key}.png"
        t0 = time.perf_counter()
        with SessionCPU(f"/.{png.stem}.") as cpu:
            try:
                screenshot(page, png, at=at, timeout=timeout)
                row[key] = time.perf_counter() - t0
            except ScreenshotError:
                row[key] = None
        row[f"{key}_cpu"] = cpu.total
    return row


def _fmt(x: float | None, timeout: float, width: int) -> str:
    return f"{'>' + format(timeout, 'g'):>{width}s}" if x is None else f"{x:{width}.1f}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("robots", nargs="*", help="robot names (default: every serial arm)")
    p.add_argument("--before", metavar="DIR", help="an older checkout to measure as well")
    p.add_argument("--timeout", type=float, default=300.0, help="Chromium limit [s]")
    p.add_argument("--keep", metavar="DIR", help="keep the pages and PNGs in DIR")
    p.add_argument("--one", metavar="ROBOT", help=argparse.SUPPRESS)  # a child's single arm
    args = p.parse_args(argv)
    if args.one:
        folder = Path(args.keep or tempfile.mkdtemp(prefix="timescale-pages-"))
        print(json.dumps(measure(args.one, folder, args.timeout)))
        return 0
    names = args.robots or serial_arms()
    here = Path(__file__).resolve().parents[1]
    versions = [("after", here)] + (
        [("before", Path(args.before).resolve())] if args.before else []
    )
    cols = ["mb", "write", "paused", "playing", "playing_cpu"]
    head = f"{'robot':22s}" + "".join(
        f" | {v:>6s}: {'MB':>5s} {'write':>6s} {'paused':>6s} {'playing':>7s} {'cpu':>5s}"
        for v, _ in versions
    )
    print(head, flush=True)
    with tempfile.TemporaryDirectory(prefix="timescale-pages-") as tmp:
        for name in names:
            cells = []
            for label, root in versions:
                folder = Path(args.keep or tmp) / label
                folder.mkdir(parents=True, exist_ok=True)
                env = {**os.environ, "PYTHONPATH": str(root)}
                cmd = [sys.executable, __file__, "--one", name, "--keep", str(folder)]
                cmd += ["--timeout", str(args.timeout)]
                done = subprocess.run(cmd, env=env, cwd=root, capture_output=True, text=True)
                if done.returncode != 0:
                    cells.append(f" | {label:>6s}: failed: {done.stderr.strip().splitlines()[-1]}")
                    continue
                row = json.loads(done.stdout.strip().splitlines()[-1])
                widths = dict(zip(cols, (5, 6, 6, 7, 5), strict=True))
                cells.append(
                    " | " + " " * 8 + " ".join(_fmt(row[c], args.timeout, widths[c]) for c in cols)
                )
            print(f"{name:22s}" + "".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
