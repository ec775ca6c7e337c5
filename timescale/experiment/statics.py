"""The statics along a path: the holding torque, the friction speed, the gravity margin (the
paper's assumption (3)), and the step checks (the loop rate, RK4's stability bound).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from timescale.control import Gains

if TYPE_CHECKING:
    pass
from timescale.exceptions import (
    InfeasibleError,
    SettingsError,
)
from timescale.model.robot import Robot
from timescale.plan.path import JointPath, LinePath


def _gravity_at(robot: Robot, path: JointPath, s: np.ndarray) -> np.ndarray:
    """g(q_d(s)) [N m], shape (m, n), at the path points ``s`` (shape (m,)): the path evaluated
    in one call (its kernel's loop; the same points as one call per s, bit for bit), then one
    Pinocchio call per point."""
    return np.array([robot.gravity_torque(q) for q in path(s)]).reshape(-1, robot.n)


def _gravity_range(
    robot: Robot, path: JointPath, samples: int = 21
) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) over ``samples`` points of the path of g(q) [N m], shape (n,) each."""
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else np.array([path.s0])
    g = _gravity_at(robot, path, ss)
    return g.min(axis=0), g.max(axis=0)


def holding_torque(robot: Robot, path: JointPath) -> np.ndarray:
    """τ^hold [N m], shape (n,): what is left of each joint's torque range for acceleration and
    feedback once gravity and Coulomb friction are held anywhere on the path,
    min(τ^max − max g − f_C, −τ^min + min g − f_C); positive iff assumption (3) holds."""
    g_lo, g_hi = _gravity_range(robot, path)
    return np.minimum(
        robot.torque_max - g_hi - robot.coulomb, -robot.torque_min + g_lo - robot.coulomb
    )


def friction_speed(robot: Robot, path: LinePath, samples: int = 21) -> np.ndarray:
    """v_f [rad/s or m/s], shape (n,): per joint, the least over ``samples`` points of the line
    of the speed at which viscous friction takes all the torque left in the direction the joint
    moves: (τ_i^max − g_i(q) − f_Ci)/b_i for a_i > 0, (−τ_i^min + g_i(q) − f_Ci)/b_i for
    a_i < 0 (steady motion of joint i in eq. (1): τ_i = g_i + b_i q̇_i + f_Ci sgn q̇_i, its own
    velocity adding no Coriolis torque on a serial chain); inf where b_i = 0 or the joint does
    not move. :func:`friction_speed_along` gives it at each point of the line.

    The direction matters: :func:`holding_torque` takes the worse of both sides, which is the
    right margin for feedback but not for a speed: talos' arm_left_5_joint, moving up, can
    hold 1.5 rad/s where the two-sided margin said 1.16.
    """
    g_lo, g_hi = _gravity_range(robot, path, samples)  # the least over the line, per side
    return _friction_speed(robot, path, g_hi, g_lo)


def friction_speed_along(robot: Robot, path: LinePath, s: np.ndarray) -> np.ndarray:
    """v_f,i(s) [rad/s or m/s], shape (m, n): the friction speed of :func:`friction_speed` at
    each point q(s) of the line (s shape (m,)), not the least along it: the velocity cap of
    the nominal plan (:func:`timescale.plan.line_plan.plan_line`), which follows the line.

    A constant cap had to be the least along the line: a plan faster than the arm where it is
    weak makes time scaling's c̈ interval empty there (the torque for friction, gravity and
    feedback alone exceeds the limit, whatever σ̈), the arm falls behind and then catches up
    beyond its velocity limit (talos, with the median: 1.41 × its URDF limit). A cap that
    follows the line is nowhere faster than the arm and nowhere slower than it needs to be."""
    g = _gravity_at(robot, path, np.asarray(s, dtype=float))
    return _friction_speed(robot, path, g, g)


def _friction_speed(
    robot: Robot, path: LinePath, g_up: np.ndarray, g_down: np.ndarray
) -> np.ndarray:
    """The friction speed law: max(torque left, 0)/b_i in the direction of motion, with the
    gravity g_up [N m] a joint moving up holds against and g_down one moving down (shape (n,)
    or (m, n)); inf where b_i = 0 or the joint does not move."""
    up = robot.torque_max - g_up - robot.coulomb
    down = -robot.torque_min + g_down - robot.coulomb
    left = np.where(path.a >= 0.0, up, down)
    b = np.asarray(robot.viscous, dtype=float)
    moves = (b > 0) & (path.a != 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(moves, np.maximum(left, 0.0) / np.where(moves, b, 1.0), np.inf)


def check_gravity_margin(robot: Robot, path: JointPath, samples: int = 21) -> None:
    """The paper's assumption (3), f_Ci + |g_i(q)| < τ_i^max, checked along the path.

    Raises :class:`InfeasibleError` naming the joint that cannot hold the arm (and move it
    against Coulomb friction) somewhere on the line. The τ^min side is checked alike.
    """
    g_lo, g_hi = _gravity_range(robot, path, samples)
    need_hi = g_hi + robot.coulomb
    need_lo = g_lo - robot.coulomb
    for i, name in enumerate(robot.joint_names):
        if need_hi[i] >= robot.torque_max[i]:
            raise InfeasibleError(
                name,
                float(robot.torque_max[i]),
                f"torque_max cannot hold the arm on the path: gravity + Coulomb friction need "
                f"{need_hi[i]:.4g} N m (assumption (3))",
            )
        if need_lo[i] <= robot.torque_min[i]:
            raise InfeasibleError(
                name,
                float(robot.torque_min[i]),
                f"torque_min cannot hold the arm on the path: gravity + Coulomb friction need "
                f"{need_lo[i]:.4g} N m (assumption (3))",
            )


#: RK4's stability limit on the negative real axis is |λ dt| ≈ 2.785; past it a run is wrong
RK4_STABILITY = 2.785


#: :func:`loop_rate` checks the path at this many points
LOOP_RATE_SAMPLES = 65


def loop_rate(
    robot: Robot, path: JointPath, gains: Gains, samples: int = LOOP_RATE_SAMPLES
) -> float:
    """The fastest rate ρ [1/s] of the PD loop M(q) ë + K_v ė + K_p e = 0 along the path.

    ρ is the largest eigenvalue modulus of the state matrix [[0, I], [−M⁻¹K_p, −M⁻¹K_v]],
    checked at ``samples`` points of the path. A joint's inertia can collapse over a short
    stretch of the line (a base axis while the arm folds onto it: gearbox_chain_5_seed2's
    M_00 falls to 0.016 kg m² from 4.2 within a tenth of its line); 5 points missed it there
    (ρ 3.9e3 against 1.2e5 1/s), the default step was 12 × beyond RK4's stability and joint 0
    chattered between its torque limits, throwing joint 2 to 1.32 × its velocity limit.
    """
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else [path.s0]
    n = path.n
    rho = 0.0
    for s in ss:
        Minv = np.linalg.inv(robot.mass_matrix(path(s)))
        state = np.zeros((2 * n, 2 * n))
        state[:n, n:] = np.eye(n)
        state[n:, :n] = -Minv * gains.kp[None, :]
        state[n:, n:] = -Minv * gains.kv[None, :]
        rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(state)))))
    return rho


def check_step(robot: Robot, path: JointPath, gains: Gains, dt: float) -> None:
    """Refuse a step dt [s] that RK4 cannot integrate stably for this arm and these gains.

    If ρ dt (:func:`loop_rate`) exceeds RK4's stability limit, the simulated motion would be
    numerical garbage: raise :class:`SettingsError` with the largest safe dt.
    """
    rho = loop_rate(robot, path, gains)
    if rho * dt > RK4_STABILITY:
        raise SettingsError(
            "dt",
            dt,
            f"too large for this arm and gains: the closed loop's fastest mode is {rho:.3g} 1/s, "
            f"so RK4 needs dt <= {RK4_STABILITY / rho:.2g} s",
        )
