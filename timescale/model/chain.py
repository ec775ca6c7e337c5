"""Generated serial arms: random or regular n-joint chains as URDF text, and as loaded Robots.

Used by the property tests, the benchmark and the sweeps. Every chain is a fixed-base arm of
``n`` revolute joints whose axes cycle z, y, x (a real 3-D arm, not a planar one); link ``i`` is
a solid cylinder of length L_i [m] along its local +z, with its centre of mass on the link axis.
At q = 0 the arm stands straight up.

The effort limits satisfy the paper's assumption (3), f_Ci + max_q |g_i(q)| < τ_i^max, for
*every* configuration, not just along one path: the gravity torque on joint i is bounded by

    max_q |g_i(q)| ≤ g Σ_{j ≥ i} m_j d_ij,     d_ij = Σ_{i ≤ k < j} L_k + c_j,

where c_j is the distance of body j's centre of mass from its own joint (the lever of body j
about any axis through joint i is at most the length of the chain between them), and the effort
is ``margin`` × (f_Ci + that bound) with ``margin`` > 1.

    >>> from timescale.model.chain import serial_chain
    >>> robot = serial_chain(4, seed=1)
    >>> robot.n
    4
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from timescale.model.robot import Robot

#: joint axes, cycled along the chain
AXES = ("0 0 1", "0 1 0", "1 0 0")
#: the URDF axis of each axis name of :attr:`ChainParameters.axes`
_AXIS_XYZ = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}
#: default gravity the effort limits are sized for [m/s^2]
GRAVITY = 9.81


@dataclass(frozen=True)
class ChainParameters:
    """The numbers of one generated chain; arrays of shape (n,), SI units."""

    lengths: np.ndarray  #: L_i [m]
    masses: np.ndarray  #: m_i [kg]
    radii: np.ndarray  #: cylinder radius r_i [m] (sets the inertia)
    com: np.ndarray  #: c_i, centre of mass along the link from joint i [m]
    damping: np.ndarray  #: b_i [N m s/rad]
    friction: np.ndarray  #: f_Ci [N m]
    effort: np.ndarray  #: τ_i^max = −τ_i^min [N m]
    gravity_bound: np.ndarray  #: the bound on max_q |g_i(q)| above [N m]
    #: URDF velocity limits v_i [rad/s]; None: 10 rad/s on every joint
    velocity: np.ndarray | None = None
    #: URDF position limits [rad]; None: [−π, π] on every joint
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    #: joint axes ("x", "y" or "z" per joint); None: :data:`AXES` cycled
    axes: tuple[str, ...] | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.lengths.size)


def gravity_bound(
    lengths: np.ndarray, masses: np.ndarray, com: np.ndarray, gravity: float = GRAVITY
) -> np.ndarray:
    """g Σ_{j ≥ i} m_j (Σ_{i ≤ k < j} L_k + c_j) [N m], shape (n,): a bound on max_q |g_i(q)|.

    The bound on joint i's gravity torque over all configurations; with every link straight
    and horizontal and every axis horizontal it is reached, so it is tight for a planar arm.
    """
    L = np.asarray(lengths, dtype=float)
    m = np.asarray(masses, dtype=float)
    c = np.asarray(com, dtype=float)
    n = L.size
    out = np.zeros(n)
    for i in range(n):
        for j in range(i, n):
            out[i] += m[j] * (L[i:j].sum() + c[j])
    return gravity * out


def chain_parameters(
    n: int,
    seed: int | None = None,
    *,
    regular: bool = False,
    length: tuple[float, float] = (0.15, 0.45),
    mass: tuple[float, float] = (0.5, 4.0),
    friction: bool = True,
    margin: tuple[float, float] = (1.5, 3.0),
    acceleration: tuple[float, float] = (5.0, 30.0),
    gravity: float = GRAVITY,
) -> ChainParameters:
    """Draw (or, with ``regular``, fix) the parameters of an ``n``-joint chain.

    The effort limit of joint i is τ_i^max = k_i (f_Ci + G_i) + α_i I_i, with G_i the gravity
    bound of :func:`gravity_bound` (0 for the first joint, whose axis is vertical), k_i drawn
    from ``margin`` (> 1, so assumption (3) holds everywhere), α_i [rad/s^2] from
    ``acceleration`` and I_i the largest diagonal entry M_ii(q) over sampled configurations.

    Args:
        n: number of joints, ≥ 1.
        seed: of the random generator (ignored if ``regular``); None draws fresh entropy.
        regular: every link alike: the middle of each range, masses decreasing towards the
            tip (the middle mass / joint number, at least the low end of ``mass``).
        length, mass: ranges [m], [kg] of the link lengths and masses (uniform); masses are
            sorted so they decrease towards the tip, as on a real arm.
        friction: viscous b_i = β_i min_q M_ii(q) with β_i ∈ [0, 10] 1/s, and Coulomb
            f_Ci = φ_i min_q M_ii(q) × 0.8 rad/s^2 with φ_i ∈ [0, 1] (a dead band f_Ci / k_pi ≤ 5e-4 rad
            under the default gains k_p = m̂ (40 rad/s)^2, m̂ ≥ min_q M_ii); otherwise zero.
        margin: range of k_i, must be > 1.
        acceleration: range of α_i [rad/s^2], ≥ 0.
        gravity: the gravity magnitude the limits are sized for [m/s^2].
    """
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise SettingsError("n", n, "the number of joints must be a positive integer")
    if not (0 < length[0] <= length[1] and 0 < mass[0] <= mass[1]):
        raise SettingsError("length/mass", (length, mass), "ranges must be positive, low <= high")
    if not 1.0 < margin[0] <= margin[1]:
        raise SettingsError("margin", margin, "the effort margin must exceed 1 (assumption (3))")
    if not 0.0 <= acceleration[0] <= acceleration[1]:
        raise SettingsError("acceleration", acceleration, "range must be >= 0, low <= high")
    n = int(n)
    rng = np.random.default_rng(seed)

    def draw(lo: float, hi: float) -> np.ndarray:
        return np.full(n, 0.5 * (lo + hi)) if regular else rng.uniform(lo, hi, n)

    if regular:
        L = draw(*length)
        m = np.maximum(0.5 * (mass[0] + mass[1]) / np.arange(1, n + 1), mass[0])
    else:
        L = draw(*length)
        m = np.sort(rng.uniform(mass[0], mass[1], n))[::-1].copy()
    radius = draw(0.04, 0.12)
    com = draw(0.3, 0.7)
    beta = draw(0.0, 10.0) if friction else np.zeros(n)
    phi = draw(0.0, 1.0) if friction else np.zeros(n)
    return chain_from_values(
        L, m, radius, com, beta, phi, draw(*margin), draw(*acceleration), gravity
    )


def chain_from_values(
    lengths: Any,
    masses: Any,
    radius: Any = 0.08,
    com: Any = 0.5,
    viscous: Any = 0.0,
    coulomb: Any = 0.0,
    margin: Any = 2.0,
    acceleration: Any = 10.0,
    gravity: float = GRAVITY,
) -> ChainParameters:
    """The chain of these per-link values (scalars broadcast to the n = len(lengths) links).

    Args:
        lengths: L_i [m], > 0.
        masses: m_i [kg], > 0.
        radius: r_i / L_i, the cylinder's radius as a fraction of its length, > 0.
        com: c_i / L_i, where the centre of mass sits along the link, in [0, 1].
        viscous: β_i [1/s]: b_i = β_i min_q M_ii(q).
        coulomb: φ_i [rad/s^2 / 0.8]: f_Ci = 0.8 φ_i min_q M_ii(q).
        margin: k_i > 1 of τ_i^max = k_i (f_Ci + G_i) + α_i max_q M_ii(q).
        acceleration: α_i [rad/s^2], ≥ 0.
        gravity: [m/s^2], what G_i is computed for.
    """
    L = np.atleast_1d(np.asarray(lengths, dtype=float))
    n = L.size

    def vec(value: Any, what: str, low: float, strict: bool) -> np.ndarray:
        try:
            arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        except ValueError:
            raise SettingsError(what, value, f"expected 1 or {n} values") from None
        bad = ~np.isfinite(arr) | ((arr <= low) if strict else (arr < low))
        if np.any(bad):
            raise SettingsError(
                what, arr.tolist(), f"values must be {'>' if strict else '>='} {low}"
            )
        return arr

    L = vec(L, "lengths", 0.0, True)
    m = vec(masses, "masses", 0.0, True)
    r = vec(radius, "radius", 0.0, True) * L
    c = np.clip(vec(com, "com", 0.0, False), 0.0, 1.0) * L
    beta = vec(viscous, "viscous", 0.0, False)
    phi = vec(coulomb, "coulomb", 0.0, False)
    k = vec(margin, "margin", 1.0, True)
    alpha = vec(acceleration, "acceleration", 0.0, False)
    g_bound = gravity_bound(L, m, c, gravity)
    g_bound[0] = 0.0  # the first axis is the world's z: gravity never loads it
    i_min, i_max = _inertia_range(L, m, r, c)
    b = beta * i_min
    fc = 0.8 * phi * i_min
    effort = k * (fc + g_bound) + alpha * i_max
    return ChainParameters(L, m, r, c, b, fc, effort, g_bound)


def _inertia_range(
    L: np.ndarray,
    m: np.ndarray,
    r: np.ndarray,
    c: np.ndarray,
    axes: tuple[str, ...] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of diag M(q) [kg m^2] over q = 0 and 32 random configurations, shape (n,)."""
    import pinocchio as pin

    n = L.size
    zero = np.zeros(n)
    probe = ChainParameters(L, m, r, c, zero, zero, np.ones(n), zero, axes=axes)
    model = pin.buildModelFromXML(chain_urdf(probe, "probe"))
    data = model.createData()
    local = np.random.default_rng(0)  # the same probes for every chain: deterministic
    qs = [zero] + [local.uniform(-math.pi, math.pi, n) for _ in range(32)]
    diag = np.array([np.diag(pin.crba(model, data, q)) for q in qs])
    return diag.min(axis=0), diag.max(axis=0)


def chain_urdf(params: ChainParameters, name: str = "serial_chain") -> str:
    """The URDF text of a chain with these parameters (see the module docstring)."""
    lines = [
        '<?xml version="1.0"?>',
        f'<robot name="{name}">',
        '  <material name="link"><color rgba="0.2 0.45 0.8 1"/></material>',
        '  <link name="world"/>',
        '  <link name="base_link"/>',
        '  <joint name="world_joint" type="fixed">',
        '    <parent link="world"/><child link="base_link"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
    ]
    parent = "base_link"
    offset = 0.0
    n = params.n
    velocity = np.full(n, 10.0) if params.velocity is None else params.velocity
    lower = np.full(n, -math.pi) if params.lower is None else params.lower
    upper = np.full(n, math.pi) if params.upper is None else params.upper
    axes = (
        [AXES[i % len(AXES)] for i in range(n)]
        if params.axes is None
        else [_AXIS_XYZ[a] for a in params.axes]
    )
    for i in range(n):
        L, m, r, c = params.lengths[i], params.masses[i], params.radii[i], params.com[i]
        ixx = m * (3.0 * r * r + L * L) / 12.0  # solid cylinder about its centre of mass
        izz = 0.5 * m * r * r
        link = f"link{i + 1}"
        lines += [
            f'  <link name="{link}">',
            "    <inertial>",
            f'      <origin xyz="0 0 {c:.12g}" rpy="0 0 0"/>',
            f'      <mass value="{m:.12g}"/>',
            f'      <inertia ixx="{ixx:.12g}" ixy="0" ixz="0" iyy="{ixx:.12g}" iyz="0" '
            f'izz="{izz:.12g}"/>',
            "    </inertial>",
            "    <visual>",
            f'      <origin xyz="0 0 {0.5 * L:.12g}" rpy="0 0 0"/>',
            f'      <geometry><cylinder radius="{r:.12g}" length="{L:.12g}"/></geometry>',
            '      <material name="link"/>',
            "    </visual>",
            "  </link>",
            f'  <joint name="joint{i + 1}" type="revolute">',
            f'    <parent link="{parent}"/><child link="{link}"/>',
            f'    <origin xyz="0 0 {offset:.12g}" rpy="0 0 0"/>',
            f'    <axis xyz="{axes[i]}"/>',
            f'    <limit lower="{lower[i]:.17g}" upper="{upper[i]:.17g}" '
            f'effort="{params.effort[i]:.12g}" velocity="{velocity[i]:.12g}"/>',
            f'    <dynamics damping="{params.damping[i]:.12g}" '
            f'friction="{params.friction[i]:.12g}"/>',
            "  </joint>",
        ]
        parent = link
        offset = float(L)
    lines += [
        '  <link name="tool"/>',
        '  <joint name="tool_joint" type="fixed">',
        f'    <parent link="{parent}"/><child link="tool"/>',
        f'    <origin xyz="0 0 {offset:.12g}" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(lines)


def serial_chain_urdf(
    n: int, seed: int | None = None, *, regular: bool = False, name: str | None = None, **kw: object
) -> str:
    """The URDF text of a random (or ``regular``) ``n``-joint serial arm.

    Keyword arguments go to :func:`chain_parameters` (length, mass, friction, margin, gravity).
    """
    params = chain_parameters(n, seed, regular=regular, **kw)  # type: ignore[arg-type]
    return chain_urdf(params, name or _default_name(n, seed, regular))


def _default_name(n: int, seed: int | None, regular: bool) -> str:
    if regular:
        return f"regular_chain_{n}"
    return f"serial_chain_{n}" + ("" if seed is None else f"_seed{seed}")


def chain_dir() -> Path:
    """Where :func:`serial_chain` writes its URDFs (``$TMPDIR/timescale-chains``)."""
    return Path(tempfile.gettempdir()) / "timescale-chains"


def write_chain_urdf(text: str, name: str) -> Path:
    """Write URDF text to ``chain_dir()/<hash>/<name>.urdf`` (atomically, once) and return it.

    The folder is named by the content's hash, so different chains never collide and parallel
    workers writing the same chain agree.
    """
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    folder = chain_dir() / digest
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.urdf"
    if not path.is_file():
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".part", dir=folder)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    return path


def serial_chain(
    n: int,
    seed: int | None = None,
    *,
    regular: bool = False,
    name: str | None = None,
    gravity: float = GRAVITY,
    geometry: bool = False,
    **kw: Any,
) -> Robot:
    """A random (or ``regular``) ``n``-joint serial arm, loaded through :func:`load_robot`.

    The URDF is written by :func:`write_chain_urdf`; ``robot.source`` is its path and
    ``robot.name`` the chain's name. Keyword arguments go to :func:`chain_parameters`.
    """
    params = chain_parameters(n, seed, regular=regular, gravity=gravity, **kw)
    return chain_robot(params, name or _default_name(n, seed, regular), gravity, geometry)


def chain_robot(
    params: ChainParameters,
    name: str = "serial_chain",
    gravity: float = GRAVITY,
    geometry: bool = False,
) -> Robot:
    """The :class:`~timescale.model.robot.Robot` of these chain parameters (written, then loaded)."""
    from timescale.model.catalogue import load_robot

    path = write_chain_urdf(chain_urdf(params, name), name)
    return load_robot(path, gravity=gravity, geometry=geometry)


# ---- arms with gear boxes: what the arm matrix runs besides the known robots ---------------
#: rated torques of the gear boxes a joint can get [N m] (harmonic-drive-like sizes); a joint
#: that needs more gets the next multiple of 100 N m
GEAR_SIZES = (2.0, 5.0, 12.0, 28.0, 56.0, 100.0, 150.0, 200.0, 330.0, 500.0, 800.0)


def _gear_size(torque: float) -> float:
    """The smallest rated torque of :data:`GEAR_SIZES` ≥ ``torque`` [N m]."""
    for size in GEAR_SIZES:
        if size >= torque:
            return size
    return 100.0 * math.ceil(torque / 100.0)


def gearbox_chain_parameters(n: int, seed: int, gravity: float = GRAVITY) -> ChainParameters:
    """The parameters of a seeded ``n``-joint arm built like an industrial or cobot arm.

    - **Links**: a base column (0.08–0.2 m), an upper arm and a forearm (0.25–0.55 m; for
      n ≥ 3), wrist links (0.06–0.15 m). Mass m_i = s (ρ_i L_i + μ_i) with a size class s drawn
      log-uniformly in [0.4, 2.5], linear density ρ_i ∈ [8, 20] kg/m and a motor and housing
      μ_i ∈ [0.2, 0.8] kg (UR5: 8.4 kg on its 0.425 m upper arm, 1.2 kg per wrist link);
      cylinder radius (0.03–0.07 m) × √s, centre of mass at 0.3–0.7 of the link.
    - **Axes**: z (vertical), then y, then y, z or x at random (0.45, 0.35, 0.2).
    - **Gear boxes**: joint i needs τ_i = (k_i G_i + α_i I_i) / (1 − k_i φ_i), k_i ∈ [1.5, 3]
      the margin over gravity (G_i of :func:`gravity_bound`, 0 for the vertical first axis),
      α_i the acceleration it gives at its largest inertia I_i = max_q M_ii(q) (log-uniform,
      [8, 60] rad/s^2 on the first three joints, [20, 300] on the wrist), φ_i below; it gets the next size of :data:`GEAR_SIZES` as its
      effort limit τ_i^max. Friction scales with the gear's rated torque: Coulomb
      f_Ci = φ_i τ_i^max, φ_i ∈ [0.02, 0.08], viscous b_i = β_i τ_i^max / v_i, β_i ∈
      [0.02, 0.1] (at its top speed viscous friction takes 2–10 % of the rating). Assumption
      (3) holds everywhere: τ^max (1 − k φ) ≥ k G gives f_C + G < τ^max for k > 1.
    - **URDF-style limits**: velocity v_i ∈ [2, 3.2] rad/s on the first three joints, [3, 6.3]
      on the wrist; position [−U(1.6, 3.1), U(1.6, 3.1)] rad, or with probability 0.2 (not on
      the first joint) an elbow-like one-sided range [−U(2.5, 3.1), −U(0, 0.2)] (the Panda's
      joint 4: [−3.07, −0.07]).

    Args:
        n: number of joints, ≥ 1.
        seed: of the draw (the same arm for the same (n, seed)).
        gravity: the gravity magnitude the gear boxes are sized for [m/s^2].
    """
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise SettingsError("n", n, "the number of joints must be a positive integer")
    n = int(n)
    rng = np.random.default_rng([int(seed), n, 20])
    size = math.exp(rng.uniform(math.log(0.4), math.log(2.5)))
    long_link = (np.arange(n) >= 1) & (np.arange(n) <= 2)
    L = np.where(long_link, rng.uniform(0.25, 0.55, n), rng.uniform(0.06, 0.15, n))
    L[0] = rng.uniform(0.08, 0.2)
    m = size * (rng.uniform(8.0, 20.0, n) * L + rng.uniform(0.2, 0.8, n))
    r = rng.uniform(0.03, 0.07, n) * math.sqrt(size)
    c = rng.uniform(0.3, 0.7, n) * L
    axes = ["z"] + [str(a) for a in rng.choice(["y", "z", "x"], n - 1, p=[0.45, 0.35, 0.2])]
    if n >= 2:
        axes[1] = "y"
    k = rng.uniform(1.5, 3.0, n)
    low, high = np.where(np.arange(n) < 3, 8.0, 20.0), np.where(np.arange(n) < 3, 60.0, 300.0)
    alpha = np.exp(rng.uniform(np.log(low), np.log(high)))
    phi = rng.uniform(0.02, 0.08, n)
    beta = rng.uniform(0.02, 0.1, n)
    velocity = np.where(np.arange(n) < 3, rng.uniform(2.0, 3.2, n), rng.uniform(3.0, 6.3, n))
    lower = -rng.uniform(1.6, 3.1, n)
    upper = rng.uniform(1.6, 3.1, n)
    elbow = rng.uniform(size=n) < 0.2
    elbow[0] = False
    lower = np.where(elbow, -rng.uniform(2.5, 3.1, n), lower)
    upper = np.where(elbow, -rng.uniform(0.0, 0.2, n), upper)
    g_bound = gravity_bound(L, m, c, gravity)
    g_bound[0] = 0.0  # the first axis is the world's z: gravity never loads it
    _, i_max = _inertia_range(L, m, r, c, tuple(axes))
    need = (k * g_bound + alpha * i_max) / (1.0 - k * phi)
    effort = np.array([_gear_size(float(x)) for x in need])
    fc = phi * effort
    b = beta * effort / velocity
    return ChainParameters(L, m, r, c, b, fc, effort, g_bound, velocity, lower, upper, tuple(axes))


def gearbox_chain(n: int, seed: int, gravity: float = GRAVITY, geometry: bool = False) -> Robot:
    """The arm of :func:`gearbox_chain_parameters` (n, seed), named ``gearbox_chain_<n>_seed<seed>``."""
    params = gearbox_chain_parameters(n, seed, gravity)
    return chain_robot(params, f"gearbox_chain_{n}_seed{seed}", gravity, geometry)
