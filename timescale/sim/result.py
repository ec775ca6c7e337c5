"""Simulation results: time series, the per-scheme summary, and safe saving to .npz/.csv/.json."""

from __future__ import annotations

import json
import math
import os
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import OutputError

if TYPE_CHECKING:
    from timescale.plan.path import JointPath

#: tolerances [rad or m] at which time_to_goal is always reported
GOAL_TOLERANCES = (1e-2, 1e-3, 1e-4)
#: at rest: max_i |q̇_i| ≤ this [rad/s or m/s] (the ``arrived`` verdict of :meth:`metrics`)
REST_SPEED = 1e-3
#: q̇ of the rest test is the mean over this last stretch of the run [s] (:meth:`rest_speed`)
REST_WINDOW = 0.1


def time_to_goal(t: np.ndarray, q: np.ndarray, goal: np.ndarray, tol: float) -> float | None:
    """The earliest sample time t_k [s] after which max_i |q_goal,i − q_i| ≤ ``tol`` [rad or m]
    at every sample until the end, for samples t (m,) and q (m, n); None if never (the last
    sample is outside the band)."""
    dist = np.max(np.abs(np.asarray(goal) - np.asarray(q)), axis=1)
    outside = np.flatnonzero(dist > tol)
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last == len(t) - 1:
        return None
    return float(t[last + 1])


# ---- along the geometric path --------------------------------------------------------------
#: the states :func:`max_path_deviation` gives to one :meth:`JointPath.closest` call: its
#: distance table is (rows × ~2000 nodes) float64, 16 MB at 1000 rows
DEVIATION_CHUNK = 1000
#: :func:`max_path_deviation` measures every this-many-th state first (see there)
DEVIATION_STRIDE = 16
#: σ has reached a waypoint's s_k when σ ≥ s_k − this × (1 + |s_k|): c s ends within rounding
#: of s_f (c → 1 leaves c s = s_f − 2e-15 on the UR5), never on it
PASSING_TOLERANCE = 1e-9


def path_waypoints(path: JointPath) -> np.ndarray:
    """The waypoints [rad or m] of ``path``, shape (m, n), start and goal included: a path
    through waypoints (``BlendedPath``, ``SplinePath``) holds them; any other path (the line)
    has two, its start and its goal."""
    held = getattr(path, "waypoints", None)
    if held is not None:
        return np.asarray(held, dtype=float).copy()
    return np.stack([path.start, path.goal])


def waypoint_parameters(path: JointPath) -> np.ndarray:
    """s_k [s-units] of each of :func:`path_waypoints`, shape (m,): the path point that stands
    for waypoint k. The path's own record where it has one: a blend's ``corner_s`` (a blended
    corner's arc midpoint, which is the path's closest point to the waypoint; the waypoint
    itself where the path stops there), a spline's ``knots`` (it passes through them); s0 and
    sf on the line; else each waypoint's closest point (:meth:`JointPath.closest`)."""
    for name in ("corner_s", "knots"):
        held = getattr(path, name, None)
        if held is not None:
            return np.asarray(held, dtype=float).copy()
    W = path_waypoints(path)
    if W.shape[0] == 2:
        return np.array([path.s0, path.sf], dtype=float)
    return path.closest(W)[0]


def passing_times(t: np.ndarray, sigma: np.ndarray, s_points: np.ndarray) -> list[float | None]:
    """The first time [s] the path parameter σ(t) (samples ``t``, ``sigma``, shape (m,))
    reaches each of ``s_points`` [s-units]: linear between the two samples that bracket it
    (σ is smooth at the step), the first sample if σ starts there; None if it never does.

    "Reaches" allows :data:`PASSING_TOLERANCE`: with time scaling σ = c s, and c returns to
    1 only to rounding, so c s stops a few ulps short of s_f."""
    t = np.asarray(t, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    out: list[float | None] = []
    for sk in np.asarray(s_points, dtype=float).reshape(-1):
        reached = np.flatnonzero(sigma >= sk - PASSING_TOLERANCE * (1.0 + abs(sk)))
        if reached.size == 0:
            out.append(None)
            continue
        j = int(reached[0])
        if j == 0:
            out.append(float(t[0]))
            continue
        rise = sigma[j] - sigma[j - 1]
        share = min(max((sk - sigma[j - 1]) / rise, 0.0), 1.0) if rise > 0 else 1.0
        out.append(float(t[j - 1] + share * (t[j] - t[j - 1])))
    return out


def max_path_deviation(q: np.ndarray, path: JointPath) -> float:
    """max_j |q_j − q_d(s*_j)| [rad]: the largest joint-space distance of the states ``q``
    (shape (m, n)) from the geometric path, each by :meth:`JointPath.closest`; 0 for no states.

    Exact, and cheaper than every state through ``closest`` (1.9 s for 10⁵ states on the
    UR5): the distance d(q) to a set is 1-Lipschitz, d(q_j) ≤ d(q_i) + |q_j − q_i|. So every
    :data:`DEVIATION_STRIDE`-th state (and the last) is measured first; each other state gets
    the bound from the measured states on either side of it, and only those whose bound
    exceeds the largest distance measured are measured too. The states of a run move little
    from one sample to the next, so few are left."""
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    m = Q.shape[0]
    if m == 0:
        return 0.0

    def measure(rows: np.ndarray) -> np.ndarray:
        parts = [
            path.closest(Q[rows[k : k + DEVIATION_CHUNK]])[1]
            for k in range(0, rows.size, DEVIATION_CHUNK)
        ]
        return np.concatenate(parts) if parts else np.zeros(0)

    picked = np.unique(np.r_[np.arange(0, m, DEVIATION_STRIDE), m - 1])
    d_picked = measure(picked)
    best = float(d_picked.max())
    rows = np.arange(m)
    right = np.minimum(np.searchsorted(picked, rows), picked.size - 1)  # picked[right] ≥ row
    left = np.where(picked[right] == rows, right, np.maximum(right - 1, 0))
    bound = np.minimum(
        d_picked[left] + np.linalg.norm(Q - Q[picked[left]], axis=1),
        d_picked[right] + np.linalg.norm(Q - Q[picked[right]], axis=1),
    )
    bound[picked] = -np.inf  # measured already
    rest = np.flatnonzero(bound > best)
    if rest.size:
        best = max(best, float(measure(rest).max()))
    return best


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """The time series of one simulated run; arrays have m rows (samples), n columns (joints).

    ``error`` is e_p against the scheme's own reference (Section 6.4): q_d(s(t)) for tracking,
    q_d(σ) for Dahl–Nielsen, q_d(c(t) s(t)) for time scaling.
    """

    scheme: str
    joint_names: tuple[str, ...]
    t: np.ndarray  #: [s], (m,)
    q: np.ndarray  #: [rad], (m, n)
    v: np.ndarray  #: [rad/s], (m, n)
    tau_cmd: np.ndarray  #: commanded torque before saturation [N m], (m, n)
    tau: np.ndarray  #: applied (saturated) torque [N m], (m, n)
    q_ref: np.ndarray  #: the scheme's reference q_d [rad], (m, n)
    v_ref: np.ndarray  #: its velocity [rad/s], (m, n)
    path_parameter: np.ndarray  #: s, σ or c s, (m,)
    scale: np.ndarray  #: c(t) for time scaling, NaN otherwise, (m,)
    empty: np.ndarray  #: the path-acceleration interval was empty, (m,) bool
    start: np.ndarray  #: (n,)
    goal: np.ndarray  #: (n,)
    torque_min: np.ndarray  #: (n,)
    torque_max: np.ndarray  #: (n,)
    t_final: float  #: the plan's t_f [s]
    dt: float  #: integration step [s]
    rate: float | None  #: control rate [Hz], None for continuous
    plant: str = "pinocchio"  #: the plant that produced it (:mod:`timescale.sim.plant`)
    #: the joint velocity limits v_max [rad/s or m/s], (n,); inf where a joint has none
    #: (default: none)
    velocity_max: np.ndarray | None = None
    #: the joint position limits q_lower, q_upper [rad or m], (n,) each; ±inf where a joint has
    #: none (default: none)
    position_lower: np.ndarray | None = None
    position_upper: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.joint_names)

        def limit(value: np.ndarray | None, fill: float) -> np.ndarray:
            if value is None:
                return np.full(n, fill)
            return np.asarray(value, dtype=float).reshape(-1)

        object.__setattr__(self, "velocity_max", limit(self.velocity_max, np.inf))
        object.__setattr__(self, "position_lower", limit(self.position_lower, -np.inf))
        object.__setattr__(self, "position_upper", limit(self.position_upper, np.inf))

    def velocity_ratios(self) -> tuple[float | None, float | None]:
        """(max_i,t |q̇_i|/v_i of the true arm, the same of the reference q̇_d); None for both
        when no joint has a velocity limit."""
        vmax = np.asarray(self.velocity_max)
        limited = np.isfinite(vmax)
        if not np.any(limited):
            return None, None
        true = np.abs(self.v[:, limited]) / vmax[limited]
        ref = np.abs(self.v_ref[:, limited]) / vmax[limited]
        return float(np.max(true, initial=0.0)), float(np.max(ref, initial=0.0))

    def position_violations(self) -> tuple[float, float]:
        """(of the true arm q, of the scheme's reference q_d): max_i,t of how far it is outside
        [q_lower,i, q_upper,i] [rad or m], max(q_lower,i − q_i, q_i − q_upper,i, 0); 0 when it
        stayed inside (or no joint has limits)."""
        lower = np.asarray(self.position_lower)[None, :]
        upper = np.asarray(self.position_upper)[None, :]

        def outside(q: np.ndarray) -> float:
            return float(max(np.max(lower - q, initial=0.0), np.max(q - upper, initial=0.0)))

        return outside(self.q), outside(self.q_ref)

    @property
    def error(self) -> np.ndarray:
        """e_p = q_d − q [rad], (m, n)."""
        return self.q_ref - self.q

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1] - self.t[0])

    def time_to_goal(self, tol: float) -> float | None:
        """Earliest t after which max_i |q_goal,i − q_i| ≤ tol until the end; None if never
        (:func:`time_to_goal`)."""
        return time_to_goal(self.t, self.q, self.goal, tol)

    def rest_speed(self, window: float = REST_WINDOW) -> float:
        """max_i |q_i(T) − q_i(T − w)| / w [rad/s]: the speed at the end T of the run, as the
        mean over the last ``window`` w [s] (the whole run if it is shorter).

        Why a mean and not q̇(T): at rest the simulator's Coulomb friction f_C sgn(q̇) switches
        sign from step to step (a numerical stick), which leaves a velocity jitter of about
        f_C dt / M_ii — 0.1 rad/s on a light wrist (z1: f_C = 1 N m, M_66 ≈ 8e-4 kg m², dt =
        1e-4 s) — while the position jitters by up to 1e-5 rad. A robot's velocity estimate is
        a difference over periods as well; a jitter of amplitude A moves the mean by ≤ 2A / w,
        2e-4 rad/s for w = 0.1 s, while a creep at the 1e-3 rad/s of the test moves the arm
        1e-4 rad over it.
        """
        if self.t.size < 2:
            return 0.0
        j = int(np.searchsorted(self.t, self.t[-1] - window, side="right")) - 1
        j = min(max(j, 0), self.t.size - 2)
        span = float(self.t[-1] - self.t[j])
        return float(np.max(np.abs(self.q[-1] - self.q[j]), initial=0.0)) / span

    def arrived(self, goal_tol: float = 1e-3) -> bool:
        """The arm ends at rest (:meth:`rest_speed` ≤ :data:`REST_SPEED`) within ``goal_tol``
        of the goal (every joint)."""
        return bool(
            self.rest_speed() <= REST_SPEED
            and np.max(np.abs(self.goal - self.q[-1]), initial=0.0) <= goal_tol
        )

    def max_path_deviation(self, path: JointPath) -> float:
        """The true arm's largest joint-space distance from the geometric ``path`` over the
        logged states [rad] (:func:`max_path_deviation`)."""
        return max_path_deviation(self.q, path)

    def waypoint_times(self, path: JointPath) -> list[float | None]:
        """When the scheme's reference passes each waypoint of ``path`` [s]
        (:func:`passing_times` of :attr:`path_parameter`, which is s, σ or c s: the reference
        is q_d of it, at the waypoints' path points :func:`waypoint_parameters`); None for one
        it never reaches. On the line: the start at t = 0, the goal when σ reaches s_f."""
        return passing_times(self.t, self.path_parameter, waypoint_parameters(path))

    def metrics(self, goal_tol: float = 1e-3, path: JointPath | None = None) -> dict[str, Any]:
        """The per-scheme block of the summary (see the README's schema); with the geometric
        ``path`` also ``max_path_deviation`` [rad] and ``waypoint_times`` [s]."""
        err = np.abs(self.error)
        planned = self.t <= self.t_final + 1e-12
        clipped = np.abs(self.tau_cmd - self.tau) > 1e-12
        out: dict[str, Any] = {
            "peak_error": err.max(axis=0).tolist(),
            "peak_error_planned": err[planned].max(axis=0).tolist(),
            "final_error": np.abs(self.goal - self.q[-1]).tolist(),
            "final_speed": self.rest_speed(),
            "arrived": self.arrived(goal_tol),
            "time_to_goal": self.time_to_goal(goal_tol),
            "goal_tol": goal_tol,
            "time_to_goal_at": {f"{tol:g}": self.time_to_goal(tol) for tol in GOAL_TOLERANCES},
            "max_abs_torque": np.abs(self.tau).max(axis=0).tolist(),
            "torque_violation": bool(
                np.any(self.tau > self.torque_max + 1e-9)
                or np.any(self.tau < self.torque_min - 1e-9)
            ),
            "saturated_fraction": clipped.mean(axis=0).tolist(),
            "empty_interval_fraction": float(np.mean(self.empty)),
            "duration": self.duration,
            "dt": self.dt,
            "rate": self.rate,
            "plant": self.plant,
        }
        true_ratio, ref_ratio = self.velocity_ratios()
        out["peak_velocity"] = np.abs(self.v).max(axis=0).tolist()
        out["max_velocity_ratio"] = true_ratio
        out["max_reference_velocity_ratio"] = ref_ratio
        arm_out, ref_out = self.position_violations()
        out["max_position_violation"] = arm_out
        out["max_reference_position_violation"] = ref_out
        if path is not None:
            out["max_path_deviation"] = self.max_path_deviation(path)
            out["waypoint_times"] = self.waypoint_times(path)
        if self.scheme == "time_scaling":
            out["c_min"] = float(np.nanmin(self.scale))
            out["c_final"] = float(self.scale[-1])
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        """Every series by name (what .npz holds)."""
        return {
            "t": self.t,
            "q": self.q,
            "v": self.v,
            "tau_cmd": self.tau_cmd,
            "tau": self.tau,
            "q_ref": self.q_ref,
            "v_ref": self.v_ref,
            "error": self.error,
            "path_parameter": self.path_parameter,
            "scale": self.scale,
            "empty": self.empty,
            "start": self.start,
            "goal": self.goal,
            "torque_min": self.torque_min,
            "torque_max": self.torque_max,
            "velocity_max": np.asarray(self.velocity_max),
            "joint_names": np.array(self.joint_names),
        }

    def csv_columns(self) -> tuple[list[str], np.ndarray]:
        """(header, table of shape (m, columns)) for the CSV export."""
        names: list[str] = ["t"]
        cols: list[np.ndarray] = [self.t[:, None]]
        for key, arr in (
            ("q", self.q),
            ("v", self.v),
            ("tau_cmd", self.tau_cmd),
            ("tau", self.tau),
            ("q_ref", self.q_ref),
            ("error", self.error),
        ):
            names += [f"{key}[{j}]" for j in self.joint_names]
            cols.append(arr)
        names += ["path_parameter", "scale", "empty"]  # the .npz names
        cols += [self.path_parameter[:, None], self.scale[:, None], self.empty[:, None]]
        return names, np.hstack([np.asarray(c, dtype=float) for c in cols])


# ---- saving, atomically -------------------------------------------------------------------
def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> Path:
    """Write a file through ``write(fh)`` into a temporary file beside it, then rename.

    A failure leaves no half-written file. Raises :class:`OutputError` naming the path if the
    folder does not exist or is not writable, or if the system refuses the write itself (a
    full disk, a file system that takes no files).
    """
    target = Path(path)
    folder = _folder_of(target)
    try:
        fd, tmp = _open_beside(folder, target.name)
    except OSError as exc:
        raise OutputError(str(target), exc.strerror or str(exc)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(str(target), exc.strerror or str(exc)) from None
        raise
    return target


def _folder_of(target: Path) -> Path:
    """The existing folder ``target`` goes into, or :class:`OutputError` saying why there is
    none: the folder does not exist, or a part of the path is a file (``my_arm.urdf/out.png``)."""
    folder = target.parent if str(target.parent) else Path(".")
    if folder.is_dir():
        return folder
    for part in (folder, *folder.parents):  # the nearest part of the path that exists
        if part.exists():
            if not part.is_dir():
                raise OutputError(str(target), f"'{part}' is a file, not a folder")
            break
    raise OutputError(str(target), f"folder '{folder}' does not exist")


def _open_beside(folder: Path, name: str) -> tuple[int, str]:
    """Create a new hidden ``.part`` file in ``folder`` with the permissions a plain open() gives
    (0o666 less the umask; tempfile.mkstemp would leave the saved file private, 0o600)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        tmp = os.path.join(folder, f".{name}.{uuid.uuid4().hex[:12]}.part")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue


def check_writable(path: str | os.PathLike[str], suffixes: tuple[str, ...] = ()) -> Path:
    """Raise :class:`OutputError` now if ``path`` could not be written later.

    The check does what the writing will do, so that it holds for every user (root included,
    for whom permission bits say little) and every file system (``/proc`` takes no new file
    although its folder looks writable): it creates the file itself when it does not exist yet
    and the temporary file :func:`atomic_write` writes beside it, and removes both again. An
    existing file is left untouched. ``suffixes`` (e.g. ``(".html",)``): the extensions the
    file must have, any case.
    """
    target = Path(path)
    folder = _folder_of(target)
    if suffixes and target.suffix.lower() not in suffixes:
        raise OutputError(
            str(target),
            f"expected a {' or '.join(suffixes)} file name, not "
            f"'{target.suffix or '(no extension)'}'",
        )
    if target.is_dir():
        raise OutputError(str(target), "is a directory")
    if target.exists() and not target.is_file():  # /dev/null: the rename would replace it
        raise OutputError(str(target), "is not a regular file (a device or a pipe?)")
    if not target.exists():
        try:
            fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except OSError as exc:
            raise OutputError(str(target), f"cannot create it ({exc.strerror or exc})") from None
        os.close(fd)
        try:
            os.unlink(target)
        except OSError as exc:
            raise OutputError(str(target), f"cannot remove it ({exc.strerror or exc})") from None
    try:
        fd, tmp = _open_beside(folder, target.name)
    except OSError as exc:
        raise OutputError(
            str(target), f"folder '{folder}' takes no new file ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(tmp)
    return target


#: Figure formats by file extension (matplotlib writes them all; JPEG through Pillow, which
#: matplotlib requires).
FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf", ".jpg": "jpeg", ".jpeg": "jpeg"}


def figure_format(path: str | os.PathLike[str]) -> str:
    """The matplotlib format of a figure file, from its extension (``out.pdf`` -> ``"pdf"``).

    Raises :class:`OutputError` naming the file for any other extension, so a figure is never
    written in one format under another's name.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in FIGURE_FORMATS:
        raise OutputError(
            str(path),
            f"a figure must be .png, .svg, .pdf or .jpg, not '{suffix or '(no extension)'}'",
        )
    return FIGURE_FORMATS[suffix]


def check_figure(path: str | os.PathLike[str]) -> Path:
    """:func:`check_writable` and :func:`figure_format` together, before any work."""
    target = check_writable(path)
    figure_format(target)
    return target


def save_npz(results: dict[str, SimulationResult], path: str | os.PathLike[str]) -> Path:
    """All schemes' series in one .npz, keys ``<scheme>/<series>``."""
    arrays = {f"{name}/{k}": v for name, r in results.items() for k, v in r.arrays().items()}
    return atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))  # type: ignore[arg-type]


def save_csv(results: dict[str, SimulationResult], path: str | os.PathLike[str]) -> Path:
    """A long-format CSV: one row per (scheme, sample), columns of :meth:`csv_columns`."""

    def write(fh: IO[bytes]) -> None:
        header_done = False
        for name, r in results.items():
            header, table = r.csv_columns()
            if not header_done:
                fh.write(("scheme," + ",".join(header) + "\n").encode())
                header_done = True
            for row in table:
                fh.write((name + "," + ",".join(f"{x:.10g}" for x in row) + "\n").encode())

    return atomic_write(path, write)


def to_jsonable(obj: Any) -> Any:
    """Turn numpy scalars/arrays and non-finite floats into JSON (NaN/inf become null)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def save_json(summary: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """The summary as pretty JSON, written atomically."""
    text = json.dumps(to_jsonable(summary), indent=2) + "\n"
    return atomic_write(path, lambda fh: fh.write(text.encode()))
