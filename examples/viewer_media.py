"""Make the README's two viewer pictures with the library itself, in headless Chromium.

    PYTHONPATH=$PWD python examples/viewer_media.py [OUT_DIR]   (default: examples/media)

* ``ur5_viewer.png``: a smooth UR5 move to a goal, exported with
  :func:`timescale.show.viz.record_html` and captured 0.7 s into the motion (1024 x 768).
* ``paper_animation.png``: ``timescale paper``'s ``animation.html`` (the three schemes on the
  paper's arm), captured at t = 0.33 s of its readout (1000 x 700).

Needs Chromium (``bash .ci/browser.sh``).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from timescale import load_robot, record_html, screenshot
    from timescale import main as cli

    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0] if args else Path(__file__).parent / "media")
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="timescale-media-") as tmp:
        robot = load_robot("ur5")
        q0 = np.array([-0.4, -1.75, 1.9, -1.7, -1.57, 0.0])
        q1 = np.array([1.3, -0.75, 1.0, -1.8, -1.57, 0.6])
        t = np.linspace(0.0, 2.0, 201)
        s = (1.0 - np.cos(np.pi * t / 2.0)) / 2.0
        page = record_html(
            robot, [(t, q0 + s[:, None] * (q1 - q0))], Path(tmp) / "ur5.html", goal=q1
        )
        print(screenshot(page, out / "ur5_viewer.png", at=0.7))

        paper = Path(tmp) / "paper"
        code = cli(["paper", "--out", str(paper), "--no-optimum", "--quiet"])
        if code != 0:
            return code
        shot = screenshot(
            paper / "animation.html", out / "paper_animation.png", size=(1000, 700), at=0.33
        )
        print(shot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
