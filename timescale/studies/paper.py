"""The paper's Section 6 example and its reproduction table.

Two-link direct-drive arm (Appendix, ``robots/two_link_direct_drive.urdf``), g = 9.8 m/s²,
m̂ = (2.0, 0.1), torque limits ±45, ±4 N m, from q = (0, 0) to (π/4, π/4) along
q_d(s) = (s − 1, s − 1), gains (37), k_vc = 100, k_pc = 2500, α = 5000, 1 s simulated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from timescale.control import Gains
from timescale.experiment import ALL_SCHEMES, Report, Task
from timescale.model.catalogue import load_robot
from timescale.model.robot import Robot

ROBOT = "two_link_direct_drive"
GRAVITY = 9.8
NOMINAL_INERTIA = (2.0, 0.1)
START = (0.0, 0.0)
GOAL = (math.pi / 4, math.pi / 4)
DURATION = 1.0
DT = 1e-4


@dataclass(frozen=True)
class PaperNumber:
    """One number the paper states, where it states it, and how we compute ours."""

    key: str
    label: str
    where: str
    paper: float


#: Every number of Sections 6 and 6.4 that can be compared.
PAPER_NUMBERS = (
    PaperNumber("t_switch", "switching time t_s [s]", "eq. (36)", 0.1868),
    PaperNumber("t_final", "final time t_f [s]", "eq. (36)", 0.3736),
    PaperNumber("half_sdd_max", "s(t) coefficient s̈_max/2 on [0, t_s]", "eq. (36)", 11.25),
    PaperNumber("half_sdd_min", "s(t) coefficient s̈_min/2 on (t_s, t_f]", "eq. (36)", -11.25),
    PaperNumber("sd_switch", "ṡ_s [1/s]", "eq. (36), Sec. 6.2", 4.2),
    PaperNumber("s_switch", "s_s = 1 + π/8", "eq. (36), Sec. 6.2", 1.39),
    PaperNumber("sf", "s_f", "Sec. 6.2", 1.78),
    PaperNumber("sdd_max", "s̈_max [1/s²]", "Sec. 6.2", 22.5),
    PaperNumber("sdd_min", "s̈_min [1/s²]", "Sec. 6.2", -22.5),
    PaperNumber("tracking_e1", "tracking: peak |e_p1| [rad]", "Sec. 6.4", 0.2),
    PaperNumber("tracking_e2", "tracking: peak |e_p2| [rad]", "Sec. 6.4", 0.11),
    PaperNumber("dahl_nielsen_e1", "Dahl–Nielsen: peak |e_p1| [rad]", "Sec. 6.4", 0.01),
    PaperNumber("dahl_nielsen_e2", "Dahl–Nielsen: peak |e_p2| [rad]", "Sec. 6.4", 0.001),
    PaperNumber("time_scaling_e1", "time scaling: peak |e_p1| [rad]", "Sec. 6.4", 0.01),
    PaperNumber("time_scaling_e2", "time scaling: peak |e_p2| [rad]", "Sec. 6.4", 0.001),
)

#: Why a number differs from the paper's by more than 10 %, where it does (see the README).
EXPLANATIONS = {
    "tracking_e2": (
        "with the Appendix model, joint 2 cannot follow: the coupling M21 q̈1 alone asks "
        "about 4 N m while joint 1 accelerates at 22.5 rad/s², so τ2 sits at its ±4 N m limit "
        "for most of the motion and e_p2 grows far past the paper's 0.11 rad"
    ),
}


def paper_robot() -> Robot:
    """The Appendix arm under g = 9.8 m/s²."""
    return load_robot(ROBOT, gravity=GRAVITY)


def paper_task(
    robot: Robot | None = None,
    dt: float = DT,
    rate: float | None = None,
    plant: str = "pinocchio",
) -> Task:
    """The Section 6 task with all three schemes on ``plant`` (:mod:`timescale.sim.plant`), in
    the paper's configuration (:meth:`Task.paper_defaults`: diagonal model, no arrival stage)
    with its m̂ and gains."""
    return Task.paper_defaults(
        paper_robot() if robot is None else robot,
        np.array(START),
        np.array(GOAL),
        schemes=ALL_SCHEMES,
        nominal_inertia=np.array(NOMINAL_INERTIA),
        gains=Gains.paper(2),
        duration=DURATION,
        dt=dt,
        rate=rate,
        plant=plant,
    )


def our_numbers(report: Report) -> dict[str, float]:
    """Our values of :data:`PAPER_NUMBERS`, from a run of :func:`paper_task`."""
    plan = report.nominal_plan
    ours: dict[str, float] = {
        "t_switch": plan.t_switch,
        "t_final": plan.duration,
        "half_sdd_max": plan.sdd_max / 2,
        "half_sdd_min": plan.sdd_min / 2,
        "sd_switch": plan.sd_switch,
        "s_switch": plan.s_switch,
        "sf": plan.path.sf,
        "sdd_max": plan.sdd_max,
        "sdd_min": plan.sdd_min,
    }
    for scheme, block in report.summary["schemes"].items():
        ours[f"{scheme}_e1"] = block["peak_error"][0]
        ours[f"{scheme}_e2"] = block["peak_error"][1]
    return ours


def reproduction_rows(report: Report) -> list[dict[str, Any]]:
    """Rows of the reproduction table: label, where, paper, ours, relative difference, note."""
    ours = our_numbers(report)
    rows = []
    for p in PAPER_NUMBERS:
        if p.key not in ours:
            continue
        val = ours[p.key]
        rel = (val - p.paper) / abs(p.paper)
        note = EXPLANATIONS.get(p.key, "") if abs(rel) > 0.10 else ""
        if abs(rel) > 0.10 and not note:
            note = "differs by more than 10 %: see the README"
        rows.append(
            {
                "key": p.key,
                "label": p.label,
                "where": p.where,
                "paper": p.paper,
                "ours": val,
                "rel_diff": rel,
                "note": note,
            }
        )
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The reproduction table as aligned text."""
    lines = [f"{'quantity':44s} {'where':18s} {'paper':>9s} {'ours':>10s} {'diff':>8s}"]
    for r in rows:
        lines.append(
            f"{r['label']:44s} {r['where']:18s} {r['paper']:9.4g} {r['ours']:10.4g} "
            f"{100 * r['rel_diff']:+7.1f}%" + (f"  ({r['note']})" if r["note"] else "")
        )
    return "\n".join(lines)


def format_markdown(rows: list[dict[str, Any]]) -> str:
    """The reproduction table as Markdown (the README's table; ``paper`` writes it as
    ``reproduction.md``), followed by the explanation of every row marked "(see below)"."""
    lines = ["| quantity | where | paper | ours | difference |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['label'].replace('|', chr(92) + '|')} | {r['where']} | {r['paper']:.4g} | {r['ours']:.4g} | "
            f"{100 * r['rel_diff']:+.1f} %{' (see below)' if r['note'] else ''} |"
        )
    noted = [r for r in rows if r["note"]]
    if noted:
        lines += ["", "Where we differ by more than 10 %:", ""]
        for r in noted:
            lines.append(
                f"- **{r['label']}** ({r['ours']:.4g} against the paper's {r['paper']:.4g}): "
                f"{r['note']}."
            )
    return "\n".join(lines)
