"""``timescale paper``: the paper's Section 6, reproduced (files, figures, table, page)."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from timescale.cli.common import (
    EXIT_OK,
    add_optimum,
    add_plant_option,
    add_view_options,
    html_page,
    outputs,
    print_summary,
    progress,
    status,
    verdict_lines,
    view,
    write_all,
)
from timescale.exceptions import OutputError, SettingsError


def cmd_paper(args: argparse.Namespace) -> int:
    """Reproduce Section 6: all three schemes on the two-link arm, files, figures, table."""
    from timescale.sim import result as res

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise OutputError(str(out), "exists and is not a folder")
    if not out.exists():
        res.check_writable(out)  # its parent: a folder that exists, is writable, not a file
    elif not os.access(out, os.W_OK):
        raise OutputError(str(out), "the folder is not writable")
    if args.dt is not None and not (math.isfinite(args.dt) and args.dt > 0):
        raise SettingsError("--dt", args.dt, "must be positive")
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise SettingsError("--rate", args.rate, "must be positive")
    html_path = outputs(args, ("html",)).get("html")
    made = _make_folder(out)  # before the run: a folder that cannot be made fails now
    try:
        names = [*DATA_FILES, *FIGURES.values(), *([] if args.no_html else [PAGE])]
        for name in names:  # each file created and removed again: what the run will write
            res.check_writable(out / name)
        return _paper(args, out, html_path)
    except BaseException:
        if made and not any(out.iterdir()):  # leave nothing behind, not even the folder
            out.rmdir()
        raise


#: the files ``paper`` writes into its folder: data, figures per scheme (+ fig6, fig7), page
DATA_FILES = ("summary.json", "series.npz", "series.csv", "reproduction.md")
FIGURES = {
    "tracking": "fig3_tracking.png",
    "dahl_nielsen": "fig4_dahl_nielsen.png",
    "time_scaling": "fig5_time_scaling.png",
    "errors": "fig6_errors.png",
    "scale": "fig7_scale.png",
}
PAGE = "animation.html"


def _make_folder(out: Path) -> bool:
    """Create ``out`` if needed (True if this call made it); OutputError if it cannot be."""
    if out.is_dir():
        return False
    try:
        out.mkdir()
    except OSError as exc:
        raise OutputError(str(out), f"cannot create the folder ({exc.strerror or exc})") from None
    return True


def _paper(args: argparse.Namespace, out: Path, html_path: Path | None) -> int:
    """The run, the files and the printout of :func:`cmd_paper`, into the folder ``out``."""
    from timescale.experiment import run
    from timescale.show import plots
    from timescale.sim import result as res
    from timescale.studies import paper

    task = paper.paper_task(dt=args.dt or paper.DT, rate=args.rate, plant=args.plant)
    interactive = sys.stderr.isatty() and not args.quiet
    t0 = time.perf_counter()
    report = run(task, progress=progress(interactive))
    if not args.no_optimum:
        add_optimum(report)
    rows = paper.reproduction_rows(report)
    report.summary["reproduction"] = rows
    summary, npz, csv, md = (out / name for name in DATA_FILES)
    markdown = (paper.format_markdown(rows) + "\n").encode()
    jobs: list[tuple[Path, Callable[[Path], Path]]] = [
        (summary, lambda p: res.save_json(report.summary, p)),
        (npz, lambda p: res.save_npz(report.results, p)),
        (csv, lambda p: res.save_csv(report.results, p)),
        (md, lambda p: res.atomic_write(p, lambda fh: fh.write(markdown))),
    ]
    for scheme in ("tracking", "dahl_nielsen", "time_scaling"):
        jobs.append((out / FIGURES[scheme], partial(plots.scheme_figure, report.results[scheme])))
    jobs.append((out / FIGURES["errors"], partial(plots.error_figure, report.results)))
    jobs.append(
        (out / FIGURES["scale"], partial(plots.scale_figure, report.results["time_scaling"]))
    )
    pages = ([] if args.no_html else [out / PAGE]) + ([html_path] if html_path else [])

    def first_page(path: Path) -> Path:
        status(interactive, "writing the Meshcat animation")
        try:
            return html_page(report, path)
        finally:
            status(interactive, None)

    def copy_page(path: Path) -> Path:  # the same page again: copied rather than exported twice
        page = pages[0].read_bytes()
        return res.atomic_write(path, lambda fh: fh.write(page))

    jobs += list(zip(pages, (first_page, copy_page), strict=False))
    t1 = time.perf_counter()
    written = write_all(jobs)
    writing = time.perf_counter() - t1
    if not args.quiet:
        print("Reproduction of Section 6 (paper vs. this simulation of the Appendix model)")
        print(paper.format_table(rows))
        print()
        print_summary(report.summary)
        for line in verdict_lines(report.summary):
            print(line)
        if any(line for line in verdict_lines(report.summary)):
            print(
                "(the paper's controller as written: no gravity term and no arrival stage, so "
                "the arm settles where the PD balances gravity and friction; 'timescale run "
                "paper --scheme all --model diagonal+gravity --arrival' is the same task with "
                "the options under which Dahl–Nielsen and time scaling arrive)"
            )
        for p in written:
            print(f"wrote {p}")
        if pages:
            print(f"open {pages[-1].resolve().as_uri()} in a browser to watch")
        print(
            f"({t1 - t0:.1f} s simulating, {writing:.1f} s writing {len(written)} files; "
            f"{time.perf_counter() - t0:.1f} s wall in all)"
        )
    if args.view:
        view(report)
    return EXIT_OK


def add_parser(sub: Any) -> None:
    """Register ``paper``."""
    pp = sub.add_parser(
        "paper",
        help="reproduce the paper's Section 6 (files, figures, table, animation)",
        description="Run the paper's example with all three schemes and write summary.json, "
        "series.npz/.csv, figures fig3-fig7 and animation.html into --out.",
    )
    pp.add_argument(
        "--out",
        default="timescale-paper",
        metavar="DIR",
        help="output folder, created if needed (default: ./timescale-paper)",
    )
    pp.add_argument(
        "--dt", type=float, metavar="S", help="RK4 integration step [s] (default: 1e-4)"
    )
    pp.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="sampled control rate [Hz] with zero-order hold (default: continuous, as the paper)",
    )
    add_plant_option(pp)
    pp.add_argument("--no-html", action="store_true", help="do not write DIR/animation.html")
    add_view_options(pp, html_help=", besides DIR/animation.html (unless --no-html)")
    pp.set_defaults(func=cmd_paper)
