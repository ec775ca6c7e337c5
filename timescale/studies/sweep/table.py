"""The sweep's tidy table: its columns and the CSV, appended to cell by cell and read back
(a line cut short by an interruption is dropped)."""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from timescale.exceptions import OutputError

#: The result columns, in order (the CSV header).
COLUMNS = (
    "sweep_id",
    "cell_id",
    "robot",
    "model",
    "scheme",
    "sample",
    "payload",
    "mass_scale",
    "friction_scale",
    "noise_q",
    "noise_v",
    "rate",
    "peak_error",
    "peak_error_planned",
    "final_error",
    "time_to_goal",
    "optimum",
    "time_to_goal_ratio",
    "reached",
    "torque_violation",
    "saturated_fraction",
    "empty_fraction",
    "c_min",
    "failure",
    "ok",
    "seconds",
)


def _fmt_factor(value: float | tuple[float, ...]) -> float | str:
    if isinstance(value, tuple):
        return ";".join(f"{v:.6g}" for v in value)
    return float(value)


# ---- the CSV -------------------------------------------------------------------------------------
def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def _parse(key: str, text: str) -> Any:
    if key in ("sweep_id", "cell_id", "robot", "model", "scheme", "failure"):
        return text
    if key in ("reached", "torque_violation", "ok"):
        return text == "true"
    if key in ("mass_scale", "friction_scale") and ";" in text:
        return text
    if text == "":
        return None
    if key == "sample":
        return int(text)
    return float(text)


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The complete rows of a sweep CSV (a line cut short by an interruption is dropped)."""
    p = Path(path)
    if not p.is_file():
        return []
    with p.open(newline="", encoding="utf-8") as fh:
        text = fh.read()
    if not text.strip():
        return []
    if not text.endswith("\n"):  # the last line was being written when the sweep stopped
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        return []
    if tuple(header) != COLUMNS:
        raise OutputError(str(p), "is not a sweep table of this version (other columns)")
    rows = []
    for rec in reader:
        if len(rec) != len(COLUMNS):
            continue
        try:
            rows.append({k: _parse(k, v) for k, v in zip(COLUMNS, rec, strict=True)})
        except ValueError:
            continue
    return rows


def _write_rows(fh: Any, rows: Iterable[dict[str, Any]]) -> None:
    w = csv.writer(fh, lineterminator="\n")
    for row in rows:
        w.writerow([_cell_text(row.get(k)) for k in COLUMNS])


def _start_file(path: Path, keep: list[dict[str, Any]]) -> None:
    """(Re)write ``path`` atomically with the header and the rows kept from a previous run."""
    from timescale.sim.result import atomic_write

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(COLUMNS)
    _write_rows(buf, keep)
    data = buf.getvalue().encode()
    atomic_write(path, lambda fh: fh.write(data))
