"""``timescale sweep``: robustness to model error, per scheme and nominal model."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from timescale.cli.common import add_plant_option, floats
from timescale.exceptions import SettingsError
from timescale.experiment import parse_schemes
from timescale.studies.sweep import PAPER, SweepSpec, format_tolerances, read_rows, run_sweep


def _values(option: str, text: str | None, default: tuple[Any, ...]) -> tuple[Any, ...]:
    """'a,b,c' or 'lo:hi:n' (n values, ends included) -> a tuple of floats."""
    if text is None:
        return default
    text = text.strip()
    if text.count(":") == 2 and "," not in text:
        lo_t, hi_t, n_t = text.split(":")
        try:
            lo, hi, n = float(lo_t), float(hi_t), int(n_t)
        except ValueError:
            raise SettingsError(option, text, "expected LO:HI:N or a comma list") from None
        if n < 1:
            raise SettingsError(option, text, "N must be at least 1")
        return tuple(round(float(x), 12) for x in np.linspace(lo, hi, n))
    out: list[Any] = []
    for part in text.split(","):
        part = part.strip()
        if option == "--rate" and part in ("continuous", "none", "inf"):
            out.append(None)
            continue
        try:
            x = float(part)
        except ValueError:
            raise SettingsError(option, part, "not a number") from None
        if not math.isfinite(x):
            raise SettingsError(option, part, "must be finite")
        out.append(x)
    return tuple(dict.fromkeys(out))


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a robustness sweep and print how much model error each scheme tolerates."""
    goal = floats("--goal", args.goal)
    start = floats("--start", args.start)
    if goal is None and args.robot != PAPER:
        raise SettingsError("--goal", None, "give the goal configuration, comma-separated")
    if args.workers is not None and args.workers < 1:
        raise SettingsError("--workers", args.workers, "must be at least 1")
    if args.plot:
        from timescale.sim.result import check_figure

        check_figure(args.plot)  # an unknown figure format fails before the first cell
    models = tuple(m.strip() for m in args.model.split(",") if m.strip())
    spec = SweepSpec(
        robot=args.robot,
        goal=None if goal is None else tuple(float(x) for x in goal),
        start=None if start is None else tuple(float(x) for x in start),
        schemes=parse_schemes(args.scheme),
        models=models,
        payload=_values("--payload", args.payload, (0.0,)),
        mass_scale=_values("--mass-scale", args.mass_scale, (1.0,)),
        friction_scale=_values("--friction-scale", args.friction_scale, (1.0,)),
        noise_q=_values("--noise-q", args.noise_q, (0.0,)),
        noise_v=_values("--noise-v", args.noise_v, (0.0,)),
        rate=_values("--rate", args.rate, (None,)),
        monte_carlo=args.monte_carlo,
        seed=args.seed,
        dt=args.dt,
        duration=args.duration,
        goal_tol=args.goal_tol,
        threshold=args.threshold,
        gravity=args.gravity,
        paper_gains=args.paper_gains,
        bandwidth=args.bandwidth,
        design="axes" if args.axes else "grid",
        optimum=not args.no_optimum,
        plant=args.plant,
    )
    t0 = time.perf_counter()
    try:
        result = run_sweep(
            spec,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=sys.stderr.isatty() and not args.quiet,
            resume=not args.overwrite,
            plot=args.plot,
        )
    except KeyboardInterrupt:
        kept = len({r["cell_id"] for r in read_rows(args.out)}) if Path(args.out).is_file() else 0
        print(
            ("\n" if sys.stderr.isatty() else "")
            + f"timescale: interrupted; {kept} cells kept in {args.out} "
            "(run the same command again to resume)",
            file=sys.stderr,
        )
        return 130
    if not args.quiet:
        print(
            f"{len(result.rows)} rows, {result.computed} cells computed, {result.skipped} "
            f"resumed from {args.out} ({time.perf_counter() - t0:.1f} s wall)"
        )
        print(format_tolerances(result.rows, spec.threshold, spec.goal_tol))
        print(f"wrote {args.out}")
        if result.plot is not None:
            print(f"wrote {result.plot}")
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``sweep``."""
    p = subparsers.add_parser(
        "sweep",
        help="robustness sweep over model error (payload, masses, friction, noise, rate)",
        description="Simulate every scheme and nominal model on perturbed copies of the arm "
        "(the controller keeps the URDF) over a grid or Monte Carlo of model error; write a "
        "tidy CSV (one row per cell x model x scheme, appended as cells finish, resumed if "
        "interrupted) and print the error each scheme tolerates. Values: a comma list or "
        "LO:HI:N.",
    )
    p.add_argument("robot", metavar="ROBOT", help="a robot name, a URDF path, or 'paper'")
    p.add_argument(
        "--goal",
        metavar="Q",
        help="goal [rad or m], comma-separated (required, except for 'paper': its goal)",
    )
    p.add_argument(
        "--start",
        metavar="Q",
        help="start [rad or m] (default: zero, clipped into the joint limits, as in run; for "
        "'paper' its start)",
    )
    p.add_argument("--scheme", default="all", help="schemes, comma list or 'all' (default: all)")
    p.add_argument(
        "--model",
        default="diagonal,diagonal+gravity",
        help="nominal models, comma list of diagonal, diagonal+gravity, full (default: "
        "diagonal,diagonal+gravity)",
    )
    p.add_argument(
        "--payload",
        metavar="V",
        help="payload on the last link [× its mass], e.g. -0.5:1:7 (default: 0)",
    )
    p.add_argument(
        "--mass-scale",
        metavar="V",
        help="mass and inertia factor of every link [× URDF] (default: 1)",
    )
    p.add_argument(
        "--friction-scale",
        metavar="V",
        help="viscous and Coulomb friction factor [× URDF], e.g. 0,1,2 (default: 1)",
    )
    p.add_argument("--noise-q", metavar="V", help="sensor noise std on q [rad] (default: 0)")
    p.add_argument("--noise-v", metavar="V", help="sensor noise std on q̇ [rad/s] (default: 0)")
    p.add_argument(
        "--rate",
        metavar="V",
        help="control rates [Hz] or 'continuous' (default: continuous)",
    )
    p.add_argument(
        "--monte-carlo",
        type=int,
        default=0,
        metavar="N",
        help="N random draws within the payload/mass/friction ranges instead of a grid "
        "(default: 0, the grid)",
    )
    p.add_argument("--seed", type=int, default=0, help="Monte Carlo and noise seed (default: 0)")
    p.add_argument(
        "--dt", type=float, default=1e-4, metavar="S", help="RK4 step [s] (default: 1e-4)"
    )
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="simulated time per run [s] (default: max(1 s, 2.5 t_f), t_f the planned "
        "duration; 1 s for 'paper')",
    )
    p.add_argument(
        "--goal-tol",
        type=float,
        default=1e-3,
        metavar="TOL",
        help="goal band [rad or m]: a run has reached the goal when every joint stays within "
        "it until the end (default: 1e-3)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=0.01,
        metavar="RAD",
        help="peak tracking error [rad] a tolerated cell stays under (default: 0.01)",
    )
    p.add_argument(
        "--gravity",
        type=float,
        metavar="G",
        help="gravity along -z [m/s²] (default: 9.81; 9.8 for 'paper')",
    )
    p.add_argument(
        "--paper-gains",
        action="store_true",
        help="the paper's gains (37): k_p = 4000, k_v = 10, ... (always for 'paper')",
    )
    p.add_argument(
        "--bandwidth",
        type=float,
        metavar="W",
        help="gains k_p = m̂ W², k_v = 2 m̂ W, W [rad/s] (default: 40)",
    )
    p.add_argument(
        "--axes",
        action="store_true",
        help="sweep each axis alone, the others nominal (default: the full grid)",
    )
    p.add_argument(
        "--no-optimum",
        action="store_true",
        help="skip the exact-model optimum (no time-to-goal ratio)",
    )
    add_plant_option(p)
    p.add_argument(
        "--out",
        default="sweep.csv",
        metavar="FILE.csv",
        help="the table, appended to as cells finish (default: sweep.csv)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="also write a figure (.png, .svg, .pdf or .jpg): peak error and time-to-goal "
        "ratio against each swept axis",
    )
    p.add_argument("--overwrite", action="store_true", help="start afresh instead of resuming")
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local processes (default: one per CPU)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="run on a Dask cluster, e.g. tcp://host:8786 (default: local processes)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_sweep)
    return p
