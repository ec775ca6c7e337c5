"""The control laws, written once: scalar loops that Numba compiles (plain Python without it).

Every law of :mod:`timescale.control` is here and only here: plain tracking (22), Dahl and
Nielsen's scheme (38)–(42), the time scaling (25)–(35), their torque and velocity bounds, the
arrival parts' terms (friction compensation, damping after t_f, integral action, the braking
law) and the arm's viability bound; the controller classes are thin wrappers that pack their
numbers into two arrays and call :func:`law`, :func:`advance` or :func:`tick`. Compiled with
:func:`timescale.jit.njit` (no fastmath, no fused multiply-add, NumPy's error model), and run
as the same Python code with ``TIMESCALE_NUMBA=0``. The module imports nothing of
:mod:`timescale.control` (a leaf).

A controller's numbers live in two arrays (built by :class:`FastLaw`):

- ``PJ`` (rows × n): per-joint rows, see the ``J_*`` indices: a, b of eq. (5), k_p, k_v,
  τ^min, τ^max, the nominal model's k and h (constant for ``diagonal``; written before each
  evaluation for the other models), the parts' and the arm bound's numbers, and work rows
  (τ_cmd, τ, A, B, the held measurement …);
- ``PS``: scalars, see the ``S_*`` indices: k_pc, k_vc, α, the bang-bang plan (s_0, s_f, t_s,
  t_f, s̈^max, s̈^min, s_s, ṡ_s), a sample (s, ṡ, s̈) of any other plan, the time-scaling mode,
  the parts' settings.

Each arrival part writes its own rows and slots (:meth:`ArrivalPart.pack
<timescale.control.arrival.ArrivalPart.pack>`); the laws add the parts' terms in the order
friction (h), damping, integral action (feedback), braking law (u of eq. 35).

One call of :func:`tick` is one :meth:`Controller.torque
<timescale.control.base.Controller.torque>`: advance the internal state over the period, then
evaluate the law and saturate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from timescale.jit import njit
from timescale.plan.path_kernel import path_point

#: scheme codes
TRACKING, DAHL_NIELSEN, TIME_SCALING = 0, 1, 2

# rows of PJ
J_A, J_B, J_KP, J_KV, J_TMIN, J_TMAX, J_K, J_H = 0, 1, 2, 3, 4, 5, 6, 7
J_TC, J_TA, J_AA, J_BB, J_QH, J_VH, J_QX, J_KO, J_HO = 8, 9, 10, 11, 12, 13, 14, 15, 16
# the arrival parts (timescale.control.arrival): friction compensation b̂, f̂_C, ε_f, v_ε; the
# extra damping k_v,a − k_v; a work row for h plus the friction term
J_FV, J_FC, J_FBAND, J_FREST, J_DX, J_HF = 17, 18, 19, 20, 21, 22
# the arm's viability bound (base.ArmBound): m̂, v_max, β, q_lower, q_upper; work rows: the
# torque box of the bound (VLO, VHI) and that box within the torque limits (ELO, EHI)
J_VG, J_VMX, J_KQ, J_QLO, J_QHI, J_VLO, J_VHI, J_ELO, J_EHI = 23, 24, 25, 26, 27, 28, 29, 30, 31
# and its coupling ρ_i ≥ 1 (the bound's rate on joint i is λ / ρ_i)
J_VRHO = 32
# integral action: k_I, ξ_max, the goal
J_KI, J_XIMAX, J_GOAL = 33, 34, 35
# the coupling-aware part of the bound (base.ArmBound.mass): the acceleration box (ALO, AHI)
# [rad/s^2], the line's ends (MFROM, MTO) the mass table's nodes lie on, and MON (1.0: the
# table is there). Rows J_ROWS … J_ROWS + ARM_NODES n − 1 hold the table, M̂ at node k in rows
# J_ROWS + k n + r; the n rows after it, M̂ interpolated at the last measured q (work rows).
J_ALO, J_AHI, J_MFROM, J_MTO, J_MON = 36, 37, 38, 39, 40
# the command before the projection (work row of arm_command)
J_TKEEP = 41
# along a path (PS[S_PATH] = 1.0, timescale.plan.path_kernel): work rows q_d(σ), q_d′(σ), q_d″(σ)
# at the reference's path point, the nominal model's K = M̂ q_d′ and K_c = M̂ q_d″, the joints'
# velocity and acceleration limits (inf: none), and q_d, q_d′, q_d″ one period ahead (sampled)
J_QD, J_Q1, J_Q2, J_PK, J_PC, J_VLIM, J_ALIM, J_QDA, J_Q1A, J_Q2A = (
    42,
    43,
    44,
    45,
    46,
    47,
    48,
    49,
    50,
    51,
)
# rows J_ROWS … J_ROWS + n − 1: M̂ of the nominal model at the measurement (along a path; the
# diagonal of m̂ for the decoupled models), the n rows after it: that of the held measurement;
# from J_ROWS + 2 n on the arm bound's mass table (see J_MON) and its n work rows last
J_ROWS = 52
# slots of PS
S_KPC, S_KVC, S_ALPHA = 0, 1, 2
S_S0, S_SF, S_TS, S_TF, S_SDDMAX, S_SDDMIN, S_SS, S_SDS = 3, 4, 5, 6, 7, 8, 9, 10
S_BB, S_S, S_SD, S_SDD = 11, 12, 13, 14
S_CDD, S_KIND, S_EMPTY, S_MAXSTEP = 15, 16, 17, 18
S_TB, S_SB, S_SDMAX, S_SDDCAP, S_VRATE, S_PERIOD, S_S1, S_SD1 = 19, 20, 21, 22, 23, 24, 25, 26
S_SCHEME, S_T0 = 27, 28
# the arrival parts: flags (1.0: the part is there), the damping's t_f, the braking law's
# s_f, t_f, ω_0, β, from_start, RK4 substep; the (A, c̈^min, c̈^max) of the last ts_law
S_FRIC, S_DAMP, S_DTF = 29, 30, 31
S_BRAKE, S_BSF, S_BTF, S_BW0, S_BBETA, S_BFROM, S_BSTEP = 32, 33, 34, 35, 36, 37, 38
S_HBRK, S_HLO, S_HHI = 39, 40, 41
# Dahl–Nielsen on a phase-plane plan (timescale.plan.optimum.Optimum: the defaults' LinePlan, the
# exact-model optimum of --plan optimum): its M nodes; PS then
# holds s at the nodes, ṡ at the nodes and s̈ per segment from S_SIZE on (0: a bang-bang plan)
S_NPROF = 42
# the arm's viability bound: 1.0 when the controller has one
S_ARM = 43
# the law evaluations whose path acceleration the velocity bound clipped (a counter; time
# scaling's c̈ set by the arm box's end along a path counts too: ts_law)
S_VCLIPS = 44
# integral action (arrival.IntegralAction): flag, its t_f, band and speed; its state ξ is
# z[2 : 2 + n] and its rows J_KI (k_I), J_XIMAX (ξ_max), J_GOAL (q_goal)
S_INT, S_ITF, S_IBAND, S_ISPEED = 45, 46, 47, 48
# along a path: 1.0 when the reference follows a packed path (q_d(σ) of
# timescale.plan.path_kernel) instead of the line q_d = a σ + b, and where P starts in PS
S_PATH, S_POFF = 49, 50
# the plan clock of an external speed factor f (loop.LoopController.set_speed_factor;
# plan_clock): 1.0 when the plan is sampled on it (0: at t itself, as without the factor), the
# ramp's start t_w [s] with τ(t_w) [s] and f(t_w), the set point f*, the rate limit r [1/s]
S_WARP, S_WT, S_WTAU, S_WF, S_WFT, S_WRATE = 51, 52, 53, 54, 55, 56
# … and (clock_update) τ and f at the last update, the parts' t_f as packed (damping, braking
# law, integral action: S_DTF, S_BTF, S_ITF then hold them shifted onto the wall clock)
S_WNOW, S_WFNOW, S_WDTF, S_WBTF, S_WITF = 57, 58, 59, 60, 61
# time scaling on the line with the braking law: where the plan's last braking starts, s_b
# (goal_bound; inf: none)
S_BGOAL = 62
# 1: the scheme's nominal model is coupled (M̂(q)): its σ̈ / c̈ interval along a path is narrowed
# towards the arm bound's acceleration box (arm_path_interval); 0: a decoupled model
S_BOX = 63
S_SIZE = 64
#: mode codes of ts_law (PS[S_KIND]): the linear flow of eq. (35), c̈ held, the braking law
FREE, HELD, BRAKING = 0.0, 1.0, 2.0

#: |A_i| below this fraction of max_j |A_j| counts as A_i = 0 in the c̈ bounds: a joint whose
#: A_i is a rounding error next to the others' (a_i ~ 1e-250) cannot be moved by c̈ either, it
#: bounds nothing (else its ±1e250 bound empties the interval)
NEGLIGIBLE = 1e-12
#: the braking law's acceleration A is clamped into this range [1/s^2] before use
A_MIN = 1e-9
A_MAX = 1e9


@njit
def sample(PS: Any, t: float) -> tuple[float, float, float]:
    """(s, ṡ, s̈) at t: BangBangPlan.sample (:func:`bang_bang_sample`), or the sample written
    into PS by the caller. On the plan clock of an external speed factor (PS[S_WARP] ≠ 0) a
    bang-bang plan is sampled at τ(t) of :func:`plan_clock` and composed by
    :func:`warp_sample` (another plan's sample is written so by the caller,
    ``FastLaw.put_sample`` through the plan's warped ``sample``)."""
    if PS[S_BB] == 0.0:
        return PS[S_S], PS[S_SD], PS[S_SDD]
    if PS[S_WARP] != 0.0:
        tau, f, fd = plan_clock(PS, t)
        s, sd, sdd = bang_bang_sample(PS, tau)
        return warp_sample(s, sd, sdd, f, fd)
    return bang_bang_sample(PS, t)


@njit
def sample_ahead(PS: Any, t: float) -> tuple[float, float]:
    """(s, ṡ) one period ahead, at t + T: for a bang-bang plan computed, else given in PS."""
    if PS[S_BB] == 0.0:
        return PS[S_S1], PS[S_SD1]
    s, sd, _ = sample(PS, t + PS[S_PERIOD])
    return s, sd


@njit
def clip_into(x: float, lo: float, hi: float) -> float:
    """x clipped into [lo, hi] (a non-empty interval)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit
def clip_rows(x: Any, lo: Any, hi: Any) -> None:
    """x_i clipped into [lo_i, hi_i] in place, as :func:`clip_into` (NaN stays NaN)."""
    for i in range(x.size):
        x[i] = clip_into(x[i], lo[i], hi[i])


# ---- along a path (PS[S_PATH] = 1.0) --------------------------------------------------------
# With q_d(σ) any path (timescale.plan.path), q̇_d = q_d′ σ̇ and q̈_d = q_d′ σ̈ + q_d″ σ̇²; the laws
# take the nominal model's feedforward M̂ q̈_d = K σ̈ + K_c σ̇² with K = M̂ q_d′(σ) and
# K_c = M̂ q_d″(σ) (on the line K_c = 0 and K is the k of eq. (5)'s a, so A_i and B_i of
# eqs. (31)–(32) gain the curvature term K_c,i σ̇² in B_i alone; README, "The laws along a path").


@njit
def path_at(PJ: Any, PS: Any, sigma: float, held: bool) -> None:
    """q_d(σ), q_d′(σ), q_d″(σ) into rows J_QD, J_Q1, J_Q2 (the path packed in PS from
    PS[S_POFF] on) and K = M̂ q_d′, K_c = M̂ q_d″ into rows J_PK, J_PC, with M̂ of the
    measurement (rows J_ROWS …) or, ``held``, of the held one (the n rows after it); of M̂
    only the upper triangle is read (CRBA fills that one)."""
    n = PJ.shape[1]
    path_point(PS[int(PS[S_POFF]) :], sigma, PJ[J_QD], PJ[J_Q1], PJ[J_Q2])
    r0 = J_ROWS + n if held else J_ROWS
    for i in range(n):
        k = 0.0
        kc = 0.0
        for j in range(n):
            m = PJ[r0 + i, j] if i <= j else PJ[r0 + j, i]  # M̂'s upper triangle (CRBA's)
            k += m * PJ[J_Q1, j]
            kc += m * PJ[J_Q2, j]
        PJ[J_PK, i] = k
        PJ[J_PC, i] = kc


@njit
def profile_bound(PS: Any, sigma: float, sigma_d: float, rate: float) -> float:
    """The largest σ̈ [1/s^2] that keeps the reference no faster than the plan's own speed at
    the path point it is at: σ̇ ≤ v(σ), v(σ) = ṡ of the plan's profile at s = σ (its nodes in PS,
    :func:`line_profile`; time scaling along a path).

    Why: σ = c s puts the reference at σ with the plan's speed at s = σ/c, another point. On
    the line that is harmless (the limits vary slowly along it); along a path the speed a
    corner allows falls within a few hundredths of a radian (the curvature term K_c σ̇² of the
    torque, which c̈ cannot change: a state constraint), and a reference that lags the plan
    (c < 1) carries the plan's speed past the corner into it: on the paper's arm through one
    via point the c̈ interval was empty for 0.14 s and the command 340 N m past a 45 N m limit.
    The viability condition of :func:`velocity_interval` on y = v(σ) − σ̇ ≥ 0,
    ẏ = v′(σ) σ̇ − σ̈ ≥ −λ y, is

        σ̈ ≤ λ (v(σ) − σ̇) + v′(σ) σ̇,   v′ σ̇ = s̈_p(σ) σ̇ / v(σ)   (d(ṡ²)/ds = 2 s̈),

    with s̈_p the plan's s̈ at σ; σ̇/v ≤ 1 inside the bound, and where v = 0 (the start, a rest
    point) its limit along the plan, s̈_p, is taken. On the plan itself (c = 1, ċ = 0) it is
    σ̈ ≤ s̈, i.e. c̈ ≤ 0: c may fall but never carries the reference beyond the plan's speed at
    its own point; a lagging reference follows the plan's speed profile shifted in time."""
    x, u = line_profile(PS, sigma)
    return speed_bound(x, u, sigma_d, rate)


@njit
def speed_bound(x: float, u: float, sigma_d: float, rate: float) -> float:
    """σ̈ ≤ λ (v − σ̇) + s̈_p σ̇/v of :func:`profile_bound` (derived there) from x = v² and
    u = s̈_p of the plan at the reference's point (σ̇/v ≤ 1; s̈_p where v = 0)."""
    v = math.sqrt(x)
    if v > 0.0:
        ratio = sigma_d / v
        if ratio > 1.0:
            ratio = 1.0
        return rate * (v - sigma_d) + u * ratio
    return rate * (v - sigma_d) + u


@njit
def goal_bound(PS: Any, sigma: float, sigma_d: float, rate: float) -> float:
    """The largest σ̈ [1/s^2] that keeps the reference on the line no faster than the plan's
    last braking at the point it is at, once past where it starts (σ ≥ s_b, PS[S_BGOAL]); inf
    before. With the braking law (arrival, **terminal**), before t_f.

    Why: eq. (35) pulls c back to 1 whatever the plan's phase. While the plan brakes and the
    torque interval (31)–(32) holds c̈ above the c̈ that would brake as hard (the feedback
    takes some of the torque the plan's bang gave to braking), c rises above 1, and σ = c s
    runs past s_f as s reaches it: the paper's arm on a 6 % motion whose goal needs 35 of
    joint 1's 45 N m to hold rose to c = 1.107, σ 0.15 rad past the goal, and was not back in
    the 1e-3 band 0.65 s after t_f. :func:`profile_bound` (the bound along a path) on the
    braking stretch alone, v(σ) = ṡ of the plan at s = σ, which falls to 0 at s_f: σ̇ ≤ v(σ)
    keeps σ ≤ s_f, and a reference that lags keeps the plan's braking curve (the plan's own
    deceleration, the nominal torque's bang) instead of the plan's clock. Before s_b it bounds
    nothing, so a lagging reference still catches up by eq. (35) where the plan accelerates
    or coasts. The plan's (ṡ², s̈) at σ are :func:`dn_profile`'s, the profile (42) reads them
    from (a bang-bang plan's braking v² = 2 |s̈_min| (s_f − σ), a phase-plane plan's nodes)."""
    if not sigma >= PS[S_BGOAL]:
        return math.inf
    x, u = dn_profile(PS, sigma)
    return speed_bound(x, u, sigma_d, rate)


@njit
def tracking_errors(
    PJ: Any, i: int, along: bool, sigma: float, sigma_d: float, q: Any, v: Any
) -> tuple[float, float]:
    """(e_p,i, ė_p,i) of eqs. (29)–(30) at path point σ with path velocity σ̇ [rad, rad/s]:
    q_d(σ) − q_i and q_d′(σ) σ̇ − q̇_i from this evaluation's :func:`path_at` along a path,
    a_i σ + b_i − q_i and a_i σ̇ − q̇_i on the line (eq. 5)."""
    if along:
        return PJ[J_QD, i] - q[i], PJ[J_Q1, i] * sigma_d - v[i]
    a = PJ[J_A, i]
    return a * sigma + PJ[J_B, i] - q[i], a * sigma_d - v[i]


@njit
def row_max_abs(PJ: Any, row: int) -> float:
    """max_i |PJ[row, i]| (0 for no joints)."""
    big = 0.0
    for i in range(PJ.shape[1]):
        x = abs(PJ[row, i])
        if x > big:
            big = x
    return big


@njit
def path_speed_cap(PJ: Any, row: int) -> float:
    """σ̇_max(σ) = min_i v_i / |q_d,i′(σ)| [1/s] with q_d′ in row ``row`` (J_Q1, or J_Q1A one
    period ahead) and v in row J_VLIM; joints with |q_d,i′| ≤ NEGLIGIBLE max_j |q_d,j′| bound
    nothing (as in the c̈ bounds); inf where no joint binds."""
    n = PJ.shape[1]
    cap = math.inf
    thr = NEGLIGIBLE * row_max_abs(PJ, row)
    for i in range(n):
        d = abs(PJ[row, i])
        if d > thr and d > 0.0:
            x = PJ[J_VLIM, i] / d
            if x < cap:
                cap = x
    return cap


@njit
def path_bounds(PJ: Any, sigma_d: float, rate: float) -> tuple[float, float, float, float]:
    """The path accelerations σ̈ [1/s^2] the joints' acceleration and velocity limits allow at
    (σ, σ̇), q_d′, q_d″ of σ in rows J_Q1, J_Q2: (a_lo, a_hi, v_lo, v_hi).

    Joint i's reference velocity is w_i = q_d,i′ σ̇ and its acceleration ẇ_i = q_d,i′ σ̈ +
    q_d,i″ σ̇². The acceleration limit |ẇ_i| ≤ α_i and the viability condition of
    :func:`velocity_interval` written for w_i instead of σ̇ (the velocity limit is a state
    constraint of each joint, not of σ̇, once q_d′ varies),

        −λ (v_i + w_i) ≤ ẇ_i ≤ λ (v_i − w_i),

    are each one linear inequality in σ̈ with coefficient q_d,i′, moved across by q_d,i″ σ̇²:
    for q_d,i′ > 0, (−α_i − q_d,i″ σ̇²)/q_d,i′ ≤ σ̈ ≤ (α_i − q_d,i″ σ̇²)/q_d,i′ and
    (−λ (v_i + w_i) − q_d,i″ σ̇²)/q_d,i′ ≤ σ̈ ≤ (λ (v_i − w_i) − q_d,i″ σ̇²)/q_d,i′; for
    q_d,i′ < 0 the ends swap; a joint with q_d,i′ ≈ 0 (NEGLIGIBLE, as the c̈ bounds) cannot be
    helped by σ̈ and bounds nothing (its ẇ_i = q_d,i″ σ̇² is the plan's: the plan's
    maximum-velocity curve keeps it). Intersected over the joints. On the line (q_d″ = 0,
    q_d′ = a) these are ±min_i α_i/|a_i| and :func:`velocity_interval` with σ̇_max =
    min_i v_i/|a_i| joint by joint. By the argument of :func:`velocity_interval` each w_i that
    starts within ±v_i stays there while σ̈ is in the interval. Where the joints' velocity
    intervals do not meet (the curvature asks opposite σ̈ of two joints at their limits) the
    midpoint of the two crossed ends is both ends (the least violation of the two)."""
    n = PJ.shape[1]
    thr = NEGLIGIBLE * row_max_abs(PJ, J_Q1)
    sd2 = sigma_d * sigma_d
    a_lo = -math.inf
    a_hi = math.inf
    v_lo = -math.inf
    v_hi = math.inf
    for i in range(n):
        d1 = PJ[J_Q1, i]
        if not abs(d1) > thr or d1 == 0.0:
            continue
        curv = PJ[J_Q2, i] * sd2
        am = PJ[J_ALIM, i]
        if am < math.inf:
            lo = (-am - curv) / d1
            hi = (am - curv) / d1
            if d1 < 0.0:
                lo, hi = hi, lo
            a_lo = lo if lo > a_lo else a_lo
            a_hi = hi if hi < a_hi else a_hi
        vm = PJ[J_VLIM, i]
        if vm < math.inf:
            w = d1 * sigma_d
            lo = (-rate * (vm + w) - curv) / d1
            hi = (rate * (vm - w) - curv) / d1
            if d1 < 0.0:
                lo, hi = hi, lo
            v_lo = lo if lo > v_lo else v_lo
            v_hi = hi if hi < v_hi else v_hi
    if a_lo > a_hi:
        mid = 0.5 * (a_lo + a_hi)
        a_lo = mid
        a_hi = mid
    if v_lo > v_hi:
        mid = 0.5 * (v_lo + v_hi)
        v_lo = mid
        v_hi = mid
    return a_lo, a_hi, v_lo, v_hi


#: the sampled loop's bound keeps λ T ≤ this (base.ArmBound; T the control period)
ARM_SAMPLED_RATE = 0.5


#: the arm's bound runs this many times faster than the reference's (base.ArmBound)
ARM_RATE_FACTOR = 5.0


@njit
def arm_rate(velocity_rate: float, period: float) -> float:
    """λ [1/s] of the arm's viability bound (base.ArmBound): ``ARM_RATE_FACTOR`` × the
    reference bound's λ, and at most ``ARM_SAMPLED_RATE`` / T when sampled with period T [s]
    (``period`` 0: continuous)."""
    x = ARM_RATE_FACTOR * velocity_rate
    if period > 0.0:
        y = ARM_SAMPLED_RATE / period
        if y < x:
            return y
    return x


@njit
def braking_cap(d: float, beta: float, kappa: float) -> float:
    """The speed [rad/s] toward a position limit d ≥ 0 [rad] away that can still stop at it with
    deceleration β [rad/s^2]: min(sqrt(2 β d), κ d) (κ d near the limit, where the square root's
    slope is unbounded); κ d < 0 beyond it (d < 0: back inside)."""
    if d <= 0.0:
        return kappa * d
    x = kappa * d
    y = math.sqrt(2.0 * beta * d)
    return x if x < y else y


#: the position rows' margin δ = this × β / (2 κ²) (base.ArmBound): a model acceleration error
#: up to 2 β with the approach's overshoot (≤ 0.4 β / (2 κ²)) stays inside the range
ARM_MARGIN_ERROR = 3.0
#: and is at most this [rad] (a tenth of the default goal band: a goal at a limit is reached)
ARM_MARGIN_MAX = 1e-4


@njit
def position_margin(beta: float, kappa: float, span: float) -> float:
    """δ [rad] the position rows brake short of a limit (base.ArmBound, where it is derived):
    δ = ``ARM_MARGIN_ERROR`` β / (2 κ²), β [rad/s^2], κ [1/s]: a model acceleration error e
    holds a joint e / (λ κ) = e / (2 κ²) beyond the point the cap aims at; at most
    ``ARM_MARGIN_MAX`` and a quarter of the joint's range ``span`` [rad] (the box stays
    non-empty)."""
    if not (beta > 0.0 and kappa > 0.0):
        return 0.0
    x = ARM_MARGIN_ERROR * beta / (2.0 * kappa * kappa)
    if x > ARM_MARGIN_MAX:
        x = ARM_MARGIN_MAX
    y = 0.25 * span
    return y if y < x else x


@njit
def viable_speeds(
    vmax: float, beta: float, qlo: float, qhi: float, q: float, kappa: float
) -> tuple[float, float]:
    """(v̲, v̄) [rad/s] of one joint at position q [rad] (base.ArmBound):
    v̄ = min(v, braking_cap(q^upper − δ − q)), v̲ = max(−v, −braking_cap(q − q^lower − δ)),
    δ = :func:`position_margin`; β = 0: ±v."""
    up = vmax
    dn = -up
    if beta > 0.0:
        delta = position_margin(beta, kappa, qhi - qlo)
        x = braking_cap(qhi - delta - q, beta, kappa)
        if x < up:
            up = x
        x = -braking_cap(q - qlo - delta, beta, kappa)
        if x > dn:
            dn = x
    return dn, up


@njit
def arm_limits(
    m: Any,
    rho: Any,
    vmax: Any,
    beta: Any,
    qlo: Any,
    qhi: Any,
    tmin: Any,
    tmax: Any,
    h: Any,
    q: Any,
    v: Any,
    rate: float,
    vlo: Any,
    vhi: Any,
    elo: Any,
    ehi: Any,
) -> None:
    """The torque box of the arm's viability bound (:class:`timescale.control.base.ArmBound`,
    where it is derived) at the measured (q, q̇), per joint i, λ_i = ``rate`` / ρ_i, κ_i = λ_i/2:

        (v̲_i, v̄_i) = viable_speeds(…, κ_i),
        [vlo_i, vhi_i] = [ĥ_i + m̂_i λ_i (v̲_i − q̇_i), ĥ_i + m̂_i λ_i (v̄_i − q̇_i)],

    with ĥ = ``h`` the nominal model's h plus the arrival parts' feedforward, and that box
    clipped into the torque limits, [elo_i, ehi_i] (torque limits win where the two conflict).
    β_i = 0: no position term. Written into ``vlo``, ``vhi``, ``elo``, ``ehi``."""
    for i in range(m.size):
        lam = rate / rho[i]
        dn, up = viable_speeds(vmax[i], beta[i], qlo[i], qhi[i], q[i], 0.5 * lam)
        g = m[i] * lam
        lo = h[i] + g * (dn - v[i])
        hi = h[i] + g * (up - v[i])
        vlo[i] = lo
        vhi[i] = hi
        elo[i] = clip_into(lo, tmin[i], tmax[i])
        ehi[i] = clip_into(hi, tmin[i], tmax[i])


@njit
def arm_accelerations(
    vmax: Any, beta: Any, qlo: Any, qhi: Any, q: Any, v: Any, rate: float, alo: Any, ahi: Any
) -> None:
    """The acceleration box [rad/s^2] of the coupling-aware bound (base.ArmBound.mass), per
    joint: q̈_i ∈ [λ (v̲_i − q̇_i), λ (v̄_i − q̇_i)], (v̲, v̄) = viable_speeds(…, λ/2), λ = ``rate``
    (no ρ: the mass matrix carries the coupling). Written into ``alo``, ``ahi``."""
    for i in range(vmax.size):
        dn, up = viable_speeds(vmax[i], beta[i], qlo[i], qhi[i], q[i], 0.5 * rate)
        alo[i] = rate * (dn - v[i])
        ahi[i] = rate * (up - v[i])


#: nodes of the bound's mass table along the line (base.ArmBound.mass)
ARM_NODES = 9


@njit
def mass_at(table: Any, qfrom: Any, qto: Any, q: Any, out: Any) -> None:
    """M̂ [kg m^2] at the measured q: the table's (rows k n … k n + n − 1: node k, nodes evenly
    spaced from ``qfrom`` to ``qto`` on the line) interpolated linearly at q's orthogonal
    projection onto the line, clipped to its ends. Written into ``out`` (n × n)."""
    n = q.size
    nodes = table.shape[0] // n
    num = 0.0
    den = 0.0
    for i in range(n):
        d = qto[i] - qfrom[i]
        num += d * (q[i] - qfrom[i])
        den += d * d
    u = num / den if den > 0.0 else 0.0
    if not u > 0.0:
        u = 0.0
    if u > 1.0:
        u = 1.0
    x = u * (nodes - 1)
    k = int(math.floor(x))
    if k > nodes - 2:
        k = nodes - 2
    if k < 0:
        k = 0
    w = x - k
    if nodes < 2:
        w = 0.0
    k1 = k + 1 if nodes > 1 else k
    for r in range(n):
        for c in range(n):
            out[r, c] = (1.0 - w) * table[k * n + r, c] + w * table[k1 * n + r, c]


@njit
def solve_small(M: Any, b: Any, x: Any) -> None:
    """x = M⁻¹ b for a small dense M (n × n): Gaussian elimination with partial pivoting on
    copies (M and b are left as they are)."""
    n = b.size
    A = np.empty((n, n + 1))
    for r in range(n):
        for c in range(n):
            A[r, c] = M[r, c]
        A[r, n] = b[r]
    for c in range(n):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                p = r
        if p != c:
            for k in range(c, n + 1):
                tmp = A[c, k]
                A[c, k] = A[p, k]
                A[p, k] = tmp
        piv = A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] / piv
            if f != 0.0:
                for k in range(c, n + 1):
                    A[r, k] -= f * A[c, k]
    for r in range(n - 1, -1, -1):
        acc = A[r, n]
        for k in range(r + 1, n):
            acc -= A[r, k] * x[k]
        x[r] = acc / A[r, r]


#: the projection's sweeps at most (Hildreth's method; :func:`arm_project`)
ARM_SWEEPS = 300
#: it stops once no constraint is violated by more than this share of its row's scale
ARM_TOL = 1e-9


@njit
def arm_project(M: Any, h: Any, tmin: Any, tmax: Any, alo: Any, ahi: Any, tau: Any) -> int:
    """The coupling-aware bound on a command τ [N m] (in place; base.ArmBound.mass).

    With the model q̈ = M̂⁻¹ (τ − ĥ): if the saturated command's q̈ = x₀ lies in the
    acceleration box [alo, ahi] (:func:`arm_accelerations`), τ is left as it is (False).
    Otherwise τ becomes M̂ x + ĥ with x the acceleration nearest to x₀ in the kinetic-energy
    metric, min (x − x₀)ᵀ M̂ (x − x₀) (Gauss's least constraint: a low-inertia mode, two aligned
    joints' difference, is cheap to change, the arm's heavy common motion is not; the Euclidean
    metric clipped both and slowed xarm7's tracking runs from 1.10 to 1.36 × the optimum), within the box and the torque limits
    τ^min ≤ M̂ x + ĥ ≤ τ^max: a quadratic programme solved by Hildreth's dual coordinate ascent,
    one row at a time (≤ ``ARM_SWEEPS`` sweeps; in this metric a torque row moves x_i alone and
    an acceleration row moves x along (M̂⁻¹)_{:,i}). Where the two sets do not meet, the sweeps
    end at a compromise (:func:`arm_command` then falls back on the per-joint box).
    NaN in τ: left as it is. Returns 0 when τ was left as it is, 1 when it was projected, 2 when
    the sweeps ended above ``ARM_TOL`` (the box and the torque limits do not meet)."""
    n = tau.size
    r = np.empty(n)
    for i in range(n):
        x = tau[i]
        if x != x:
            return 0
        r[i] = clip_into(x, tmin[i], tmax[i]) - h[i]
    x = np.empty(n)
    solve_small(M, r, x)
    inside = True
    for i in range(n):
        if not (alo[i] <= x[i] <= ahi[i]):
            inside = False
    if inside:
        return 0
    W = np.empty((n, n))  # M̂⁻¹, column by column
    e = np.zeros(n)
    col = np.empty(n)
    for c in range(n):
        e[c] = 1.0
        solve_small(M, e, col)
        e[c] = 0.0
        for k in range(n):
            W[k, c] = col[k]
    mu = np.zeros(4 * n)
    worst = 0.0
    for _ in range(ARM_SWEEPS):
        worst = 0.0
        for i in range(n):  # the acceleration box: x_i ≤ ahi_i, −x_i ≤ −alo_i
            wii = W[i, i]
            if not wii > 0.0:
                continue
            scale = abs(ahi[i] - alo[i]) + 1.0
            for side in range(2):
                d = x[i] - ahi[i] if side == 0 else alo[i] - x[i]
                if d / scale > worst:
                    worst = d / scale
                j = side * n + i
                m1 = mu[j] + d / wii
                if m1 < 0.0:
                    m1 = 0.0
                f = m1 - mu[j]
                mu[j] = m1
                if f != 0.0:
                    sg = 1.0 if side == 0 else -1.0
                    for k in range(n):
                        x[k] -= sg * f * W[k, i]
        for i in range(n):  # the torque limits: M̂_i x + ĥ_i ≤ τ^max_i, −(…) ≤ −τ^min_i
            mii = M[i, i]
            if not mii > 0.0:
                continue
            scale = abs(tmax[i] - tmin[i]) + 1.0
            for side in range(2):
                y = h[i]
                for k in range(n):
                    y += M[i, k] * x[k]
                d = y - tmax[i] if side == 0 else tmin[i] - y
                if d != d or abs(d) == math.inf:  # an unlimited side
                    continue
                if d / scale > worst:
                    worst = d / scale
                j = (2 + side) * n + i
                m1 = mu[j] + d / mii
                if m1 < 0.0:
                    m1 = 0.0
                f = m1 - mu[j]
                mu[j] = m1
                x[i] -= (1.0 if side == 0 else -1.0) * f
        if worst <= ARM_TOL:
            break
    for i in range(n):
        y = h[i]
        for k in range(n):
            y += M[i, k] * x[k]
        tau[i] = y
    return 1 if worst <= ARM_TOL else 2


@njit
def arm_rows(PJ: Any, PS: Any, q: Any, v: Any) -> None:
    """:func:`arm_limits` on the rows of PJ, ĥ from row J_HF; with the mass table (row J_MON),
    also the acceleration box (:func:`arm_accelerations`) and M̂ at q (:func:`mass_at`)."""
    n = PJ.shape[1]
    rate = arm_rate(PS[S_VRATE], PS[S_PERIOD])
    arm_limits(
        PJ[J_VG],
        PJ[J_VRHO],
        PJ[J_VMX],
        PJ[J_KQ],
        PJ[J_QLO],
        PJ[J_QHI],
        PJ[J_TMIN],
        PJ[J_TMAX],
        PJ[J_HF],
        q,
        v,
        rate,
        PJ[J_VLO],
        PJ[J_VHI],
        PJ[J_ELO],
        PJ[J_EHI],
    )
    if n > 0 and PJ[J_MON, 0] != 0.0:
        arm_accelerations(
            PJ[J_VMX], PJ[J_KQ], PJ[J_QLO], PJ[J_QHI], q, v, rate, PJ[J_ALO], PJ[J_AHI]
        )
        top = PJ.shape[0] - n
        if PS[S_PATH] == 0.0:
            mass_at(PJ[J_ROWS + 2 * n : top], PJ[J_MFROM], PJ[J_MTO], q, PJ[top:])
        else:  # along a path FastLaw.refresh wrote M̂(q)'s upper triangle (CRBA's): mirror it
            for r in range(n):
                for c in range(r):
                    PJ[top + r, c] = PJ[top + c, r]
        for i in range(n):  # the projection guards the arm: c̈, σ̈ only within the torque limits
            PJ[J_ELO, i] = PJ[J_TMIN, i]
            PJ[J_EHI, i] = PJ[J_TMAX, i]


@njit
def arm_path_interval(PJ: Any, k: Any, B: Any, lo: float, hi: float) -> tuple[float, float]:
    """(lo, hi) of a path acceleration x [1/s^2] (Dahl–Nielsen's σ̈ of eq. 40, time scaling's
    c̈ of eqs. 31–32) narrowed towards the x whose command τ = k x + B keeps the model's
    accelerations in the arm bound's box (:func:`arm_accelerations`, rows ALO, AHI), after
    :func:`arm_rows` with M̂(q) there (``J_MON``: the coupling-aware bound); k, B of shape (n,).

    Why: with the coupled bound the scheme's interval is taken within the torque limits alone
    and :func:`arm_project` then moves a command whose q̈ leaves the box to the nearest
    acceleration in the kinetic-energy metric, joint by joint in effect: along a path that
    takes the arm off it (a joint held at v_max while the others follow the curve). The box
    is linear in x: q̈ = M̂⁻¹ (τ − ĥ) = g x + r, g = M̂⁻¹ k, r = M̂⁻¹ (B − ĥ) (ĥ: row J_HF; with
    the full model k = M̂ q_d′ and g = q_d′, the path's own direction; time scaling's
    k = A = M̂ q_d′ s, g = q_d′ s), so alo_i ≤ g_i x + r_i ≤ ahi_i is :func:`interval` on
    (g, r), an interval [a, b] of x.

    The rule, with [lo, hi] the scheme's torque interval (lo ≤ hi, the callers' condition):

        x = clip(a′, lo, hi),   z = clip(b′, lo, hi),   (a′, b′) = (a, b) if a ≤ b, else (m, m),
        m = (a + b)/2,

    - where [a, b] meets [lo, hi] (a ≤ hi, b ≥ lo) this is their intersection [max(a, lo),
      min(b, hi)]: the projection has nothing to move, x scales the reference along the path;
    - where it does not, the point of [lo, hi] nearest to [a, b] (lo when b < lo, hi when
      a > hi): the torque limits win (they are physical, the box is the bound's choice) and,
      within them, the x that leaves the box least; the projection then guards the rest;
    - where the box alone admits no x (a > b: two joints ask opposite x), its point m that
      leaves it least in the larger of the two violations, max(a − x, x − b), clipped alike.

    It is continuous in (a, b, lo, hi), hence in the state wherever :func:`interval` is: clip
    is 1-Lipschitz in its argument and in each end, and (a′, b′) is continuous across a = b
    (both tend to m). Each returned end moves by at most the largest change of a, b, lo, hi,
    and it equals lo or hi where the box is far. The rule it replaces, the intersection where
    they meet and (lo, hi) unchanged where they do not, jumped by up to hi − lo when the box
    left the torque interval, inside a RK4 step. (Time scaling's reference on the small via
    run, 1 + 9.9e-8 past v_max with either rule, had another cause: :func:`ts_law`.)

    The same for both schemes (one copy): each saturates its internal feedback into the
    returned interval, (39)–(40) and (34), and the degenerate interval x = z leaves a single
    admissible value, which both handle as any saturation (sat(u; x, x) = x; no division by
    its width anywhere: time scaling's braking law takes its A from the interval's ends,
    :func:`braking_accel`, clamped into [A_MIN, A_MAX]). The torque interval's own empty case
    (lo > hi) is not narrowed: the callers keep its rule (:func:`saturate_in`), and at lo = hi
    both give the point lo, so the narrowing adds no jump there either."""
    n = k.size
    top = PJ.shape[0] - n
    M = PJ[top:]
    g = np.empty(n)
    r = np.empty(n)
    y = np.empty(n)
    solve_small(M, k, g)
    for i in range(n):
        y[i] = B[i] - PJ[J_HF, i]
    solve_small(M, y, r)
    a, b = interval(g, r, PJ[J_ALO], PJ[J_AHI])
    if a > b:  # the box alone is empty: its least-violation point (halves: no overflow)
        a = 0.5 * a + 0.5 * b
        b = a
    return clip_into(a, lo, hi), clip_into(b, lo, hi)


@njit
def arm_command(PJ: Any) -> None:
    """The arm bound on the command τ_cmd (row J_TC), after :func:`arm_rows` at this state:
    :func:`arm_project` with the mass table, else the clip into the torque box (VLO, VHI).
    Where the projection finds no command inside both the acceleration box and the torque limits
    (its sweeps end above ``ARM_TOL``), the per-joint box decides: its compromise can push a joint
    on past its velocity limit through the coupling (finger_edu, seed 3, pair 2, Dahl–Nielsen:
    14 × v_max), while the box brakes each joint with its own torque."""
    n = PJ.shape[1]
    if n > 0 and PJ[J_MON, 0] != 0.0:
        top = PJ.shape[0] - n
        for i in range(n):
            PJ[J_TKEEP, i] = PJ[J_TC, i]
        tc = PJ[J_TC]
        met = arm_project(PJ[top:], PJ[J_HF], PJ[J_TMIN], PJ[J_TMAX], PJ[J_ALO], PJ[J_AHI], tc)
        if met == 2:
            for i in range(n):
                tc[i] = PJ[J_TKEEP, i]
            clip_rows(tc, PJ[J_VLO], PJ[J_VHI])
    else:
        clip_rows(PJ[J_TC], PJ[J_VLO], PJ[J_VHI])


@njit
def velocity_interval(sigma_d: float, sd_max: float, rate: float) -> tuple[float, float]:
    """The path accelerations σ̈ that keep |σ̇| ≤ σ̇_max viable in continuous time [1/s^2].

    The reference velocity of joint i is q̇_d,i = a_i σ̇, so |q̇_d,i| ≤ v_i for every joint is
    |σ̇| ≤ σ̇_max = min_i v_i/|a_i| (``sd_max``; the plan's ṡ_max). σ̇ is driven by σ̈ alone,
    so the velocity bound is a state constraint of a single integrator. A bound that acts only
    on the boundary (σ̈ ≤ 0 once σ̇ = σ̇_max) is discontinuous and an integrator steps over it;
    the viability (control-barrier) condition

        σ̈ ≤ λ (σ̇_max − σ̇),     σ̈ ≥ −λ (σ̇_max + σ̇),     λ = ``rate`` > 0,

    is Lipschitz in the state, holds at every point of the set, and along any solution gives
    d/dt (σ̇_max − σ̇) ≥ −λ (σ̇_max − σ̇), hence σ̇_max − σ̇(t) ≥ (σ̇_max − σ̇(t_0)) e^{−λ(t−t_0)}
    ≥ 0 (and alike for −σ̇_max): a reference that starts within the bound never leaves it. It is
    the one-step braking condition σ̇ + h σ̈ ≤ σ̇_max with horizon h = 1/λ. On a RK4 step h
    where the bound holds with equality at every stage, the margin y = σ̇_max − σ̇ is multiplied
    by R(−λh) = Σ_{k≤4} (−λh)^k/k!, which is positive for every h (the degree-4 Taylor
    polynomial of e^x has no real root), so the step keeps y ≥ 0 too. The interval is never
    empty when |σ̇| ≤ σ̇_max (its width is 2 λ σ̇_max). Returns (lo, hi); (−inf, inf) without a
    velocity limit. Where the bound is active the reference approaches its cap exponentially
    (over about 1/λ) instead of hitting it. The R(−λh) argument holds for a state the bound
    acts on directly (Dahl–Nielsen's σ̇); for time scaling σ̇ = ċ s + c ṡ is not a state and RK4
    adds an error that grows as (λ h)^4, which is why the simulator uses
    λ = :func:`~timescale.control.base.velocity_rate_for` (dt), and a step across a jump of the plan's s̈ is only
    first-order accurate, which is why the simulator splits such steps while the bound acts.
    """
    if not math.isfinite(sd_max):
        return -math.inf, math.inf
    return -rate * (sd_max + sigma_d), rate * (sd_max - sigma_d)


@njit
def scale_velocity_interval(
    c: float, cd: float, s: float, sd: float, gamma: float, sd_max: float, rate: float
) -> tuple[float, float]:
    """The c̈ [1/s^2] of time scaling that keep |σ̇| ≤ σ̇_max viable in continuous time.

    σ̈ = c̈ s + γ (27) in :func:`velocity_interval`, c = ``c``, ċ = ``cd``, s, ṡ = ``s``,
    ``sd`` of the plan (s > 0), γ = 2 ċ ṡ + c s̈; and one relaxation the barrier does not need:
    behind the plan (c ≤ 1, ċ ≤ 0, ṡ ≥ 0), σ̇ = ċ s + c ṡ ≤ ṡ ≤ σ̇_max, and c̈ ≤ 0 keeps
    ċ ≤ 0 and c ≤ 1, so that set is invariant under any c̈ ≤ 0: there c̈^max is raised to 0
    where the barrier asks less (if that leaves the interval non-empty). The bound there is the
    plan's own ṡ ≤ σ̇_max at each instant, not a rate the integrator must resolve; with it the
    arm matrix measured |σ̇| ≤ (1 + 4.9e-11) σ̇_max, and tests/test_properties.py holds random
    arms to 1 + 1e-9.

    Why: a plan that reaches σ̇_max at full acceleration (the exact-model optimum, where its
    profile meets the velocity-limit curve) closes the margin σ̇_max − ṡ at the rate s̈, faster
    than λ (σ̇_max − ṡ) in its last 1/λ. On the plan itself (c = 1, ċ = 0) the barrier then
    forced c̈ < 0, and the velocity it took, about s̈/λ, was given back only at the pace of
    c's loop (35): on finger_edu's 1.4 ms optimum c fell to 0.991 by t_f and the arm reached
    the goal band at 1.14 × the optimum; with the relaxation, at 0.98 ×.
    Returns (lo, hi); (−inf, inf) without a velocity limit.
    """
    lo, hi = velocity_interval(cd * s + c * sd, sd_max, rate)
    if not math.isfinite(sd_max):
        return lo, hi
    lo = (lo - gamma) / s
    hi = (hi - gamma) / s
    if hi < 0.0 and lo <= 0.0 and c <= 1.0 and cd <= 0.0 and sd >= 0.0:
        hi = 0.0
    return lo, hi


@njit
def interval(A: Any, B: Any, tmin: Any, tmax: Any) -> tuple[float, float]:
    """The interval of x for which τ = A x + B lies inside [τ^min, τ^max] for every joint.

    Generalises the bounds before eqs. (31)–(32) and of eq. (40): for A_i > 0,
    (τ_i^min − B_i)/A_i ≤ x ≤ (τ_i^max − B_i)/A_i; for A_i < 0 the roles of τ^min and τ^max
    swap; a joint with A_i = 0 cannot be helped by x and bounds nothing. Returns (lo, hi),
    possibly with lo > hi (empty) or infinite ends.
    """
    lo = -math.inf
    hi = math.inf
    for i in range(A.size):
        ai = A[i]
        bi = B[i]
        if ai > 0.0:
            x = (tmin[i] - bi) / ai
            if x > lo:
                lo = x
            x = (tmax[i] - bi) / ai
            if x < hi:
                hi = x
        elif ai < 0.0:
            x = (tmax[i] - bi) / ai
            if x > lo:
                lo = x
            x = (tmin[i] - bi) / ai
            if x < hi:
                hi = x
    return lo, hi


@njit
def saturate_in(u: float, lo: float, hi: float, midpoint: bool) -> tuple[float, bool]:
    """sat(u; lo, hi) of eq. (34)/(40), and whether the interval was empty.

    The rule for an empty interval (lo > hi: feedback alone already saturates a joint, a case
    the paper leaves open) — no value keeps every torque inside its limits; the actuator
    saturation clips the torque sent in any case:

    - time scaling (default): c̈ = u of eq. (35): the internal feedback does not chase the
      crossed bounds. We first took the midpoint; on random arms (tests/test_properties.py) it
      kept driving c̈ down while the interval stayed empty during braking, and c(t) went
      through zero (the reference ran backwards) on about half of them; u does not.
    - Dahl–Nielsen (``midpoint=True``): σ̈ = (lo + hi)/2, the value that minimises the larger
      violation. Its u of eq. (41) is a stiff velocity-profile tracker (α = 5000): falling back
      to it made the sampled scheme run away (1 kHz paper example: peak error 0.2 rad against
      0.0125 rad with the midpoint).
    """
    if lo > hi:
        return (0.5 * (lo + hi) if midpoint else u), True
    if u < lo:
        return lo, False
    if u > hi:
        return hi, False
    return u, False


@njit
def saturate(PJ: Any) -> None:
    """τ = min(max(τ_cmd, τ^min), τ^max) of eq. (2), row J_TC into row J_TA (NaN stays NaN)."""
    for i in range(PJ.shape[1]):
        x = PJ[J_TC, i]
        lo = PJ[J_TMIN, i]
        hi = PJ[J_TMAX, i]
        if x != x:
            PJ[J_TA, i] = x
        else:
            y = x if x > lo else lo
            PJ[J_TA, i] = y if y < hi else hi


@njit
def friction_term(PJ: Any, i: int, vi: float, e: float) -> float:
    """Friction compensation (arrival, **friction**) of joint i at velocity q̇_i, error e_pi: b̂ q̇ + f̂_C φ,
    φ = sgn(q̇) moving (|q̇| > v_ε), sat(e_p/ε_f; −1, 1) at standstill (NaN stays NaN)."""
    if abs(vi) > PJ[J_FREST, i]:
        phi = 1.0 if vi > 0.0 else (-1.0 if vi < 0.0 else 0.0)
    else:
        x = e / PJ[J_FBAND, i]
        phi = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    return PJ[J_FV, i] * vi + PJ[J_FC, i] * phi


@njit
def damping_on(PS: Any, t: float) -> bool:
    """The extra damping (arrival, **damping**) acts at t (the part is there and t ≥ t_f)."""
    return PS[S_DAMP] != 0.0 and t >= PS[S_DTF]


@njit
def with_parts(
    PJ: Any, i: int, fb: float, h: float, ed: float, vi: float, e: float, damp: bool, fric: bool
) -> tuple[float, float]:
    """(feedback, h) of joint i with the parts' terms: + (k_v,a − k_v) ė_p while damping acts,
    + the friction term with compensation."""
    if damp:
        fb = fb + PJ[J_DX, i] * ed
    if fric:
        h = h + friction_term(PJ, i, vi, e)
    return fb, h


@njit
def tracking_law(PJ: Any, PS: Any, t: float, q: Any, v: Any) -> bool:
    """Eq. (22): τ_cmd into row J_TC; TrackingController.law, with the arrival parts' damping
    (feedback) and then friction (feedforward) added."""
    s, sd, sdd = sample(PS, t)
    fric = PS[S_FRIC] != 0.0
    damp = damping_on(PS, t)
    arm = PS[S_ARM] != 0.0
    along = PS[S_PATH] != 0.0
    if along:  # q_d(s), q_d′ ṡ, and M̂ q̈_d = K s̈ + K_c ṡ²
        path_at(PJ, PS, s, False)
    for i in range(PJ.shape[1]):
        e, ed = tracking_errors(PJ, i, along, s, sd, q, v)
        if along:
            ff = PJ[J_PK, i] * sdd + PJ[J_PC, i] * (sd * sd)
            tc = ff + PJ[J_H, i] + PJ[J_KV, i] * ed + PJ[J_KP, i] * e
        else:
            tc = PJ[J_K, i] * sdd + PJ[J_H, i] + PJ[J_KV, i] * ed + PJ[J_KP, i] * e
        if damp:
            tc = tc + PJ[J_DX, i] * ed
        hh = PJ[J_H, i]
        if fric:
            f = friction_term(PJ, i, v[i], e)
            tc = tc + f
            hh = hh + f
        PJ[J_TC, i] = tc
        PJ[J_HF, i] = hh
    if arm:  # the arm's viability bound (base.ArmBound)
        arm_rows(PJ, PS, q, v)
        arm_command(PJ)
    return False


@njit
def line_profile(PS: Any, sigma: float) -> tuple[float, float]:
    """(ṡ², s̈) of a phase-plane plan at path point σ from its nodes in PS; LinePlan.profile_at."""
    m = int(PS[S_NPROF])
    base = S_SIZE
    if m < 2 or sigma < PS[base] or sigma > PS[base + m - 1]:
        return 0.0, 0.0
    lo, hi = 0, m  # bisect.bisect_right over the node s
    while lo < hi:
        mid = (lo + hi) // 2
        if sigma < PS[base + mid]:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    if k > m - 2:
        k = m - 2
    sdk = PS[base + m + k]
    u = PS[base + 2 * m + k]
    x = sdk * sdk + 2.0 * u * (sigma - PS[base + k])
    return (0.0 if 0.0 > x else x), u  # max(x, 0.0) as Python takes it


@njit
def dn_profile(PS: Any, sigma: float) -> tuple[float, float]:
    """(v_1², v_2) of eq. (42) (the plan's coast at ṡ_max included; module docstring of
    :mod:`timescale.control.dahl_nielsen`)."""
    if PS[S_NPROF] > 0.0:
        return line_profile(PS, sigma)
    s0 = PS[S_S0]
    sf = PS[S_SF]
    if PS[S_TF] <= 0.0 or sigma < s0 or sigma > sf:
        return 0.0, 0.0
    if sigma <= PS[S_SS]:
        return 2.0 * PS[S_SDDMAX] * (sigma - s0), PS[S_SDDMAX]
    if sigma < PS[S_SB]:  # the coast at ṡ_max
        return PS[S_SDS] * PS[S_SDS], 0.0
    return 2.0 * PS[S_SDDMIN] * (sigma - sf), PS[S_SDDMIN]


@njit
def dn_acceleration(
    PJ: Any,
    PS: Any,
    t: float,
    q: Any,
    v: Any,
    sigma: float,
    sigma_d: float,
    k: Any,
    h: Any,
    fb: Any,
    held: bool,
) -> tuple[float, bool]:
    """σ̈ of eqs. (39)–(41) for σ < s_f, the feedback into ``fb`` and h with the friction term
    into row J_HF, at time t; the interval (40) into PS[S_HLO], PS[S_HHI]. Along a path, K and
    K_c of :func:`path_at` (M̂ of the held measurement with ``held``) replace k, and B_i gains
    K_c,i σ̇²: τ = K σ̈ + K_c σ̇² + h + feedback."""
    n = PJ.shape[1]
    fric = PS[S_FRIC] != 0.0
    # damping_on written out: this runs 40 × per sampled tick, and the call measured 7.5 → 11.6
    # µs a tick on UR5
    damp = PS[S_DAMP] != 0.0 and t >= PS[S_DTF]
    along = PS[S_PATH] != 0.0
    if along:
        path_at(PJ, PS, sigma, held)
        k = PJ[J_PK]
    for i in range(n):
        e, ed = tracking_errors(PJ, i, along, sigma, sigma_d, q, v)
        f = PJ[J_KV, i] * ed + PJ[J_KP, i] * e
        f, hh = with_parts(PJ, i, f, h[i], ed, v[i], e, damp, fric)
        fb[i] = f
        PJ[J_HF, i] = hh
        if along:
            PJ[J_BB, i] = PJ[J_PC, i] * (sigma_d * sigma_d) + hh + f
        else:
            PJ[J_BB, i] = hh + f
    B = PJ[J_BB]
    if PS[S_ARM] != 0.0:  # eq. (40) within the arm's viability bound (base.ArmBound)
        arm_rows(PJ, PS, q, v)
        lo, hi = interval(k, B, PJ[J_ELO], PJ[J_EHI])
        if along and PJ[J_MON, 0] != 0.0 and PS[S_BOX] != 0.0 and lo <= hi:  # towards the box
            lo, hi = arm_path_interval(PJ, k, B, lo, hi)
    else:
        lo, hi = interval(k, B, PJ[J_TMIN], PJ[J_TMAX])  # eq. (40)
    PS[S_HLO] = lo
    PS[S_HHI] = hi
    v1_sq, v2 = dn_profile(PS, sigma)
    u = v2 + 0.5 * PS[S_ALPHA] * (v1_sq - sigma_d * sigma_d)  # eq. (41)
    sdd, empty = saturate_in(u, lo, hi, True)
    sd_max = PS[S_SDMAX]
    cap = PS[S_SDDCAP]
    if sd_max < math.inf or cap < math.inf:  # the acceleration cap, then the velocity bound
        torque_dd = sdd
        if along:  # the joints' own rows (path_bounds)
            a_lo, a_hi, v_lo, v_hi = path_bounds(PJ, sigma_d, PS[S_VRATE])
            sdd = clip_into(sdd, a_lo, a_hi)
        else:
            sdd = clip_into(sdd, -cap, cap)
            v_lo, v_hi = velocity_interval(sigma_d, sd_max, PS[S_VRATE])
        before = sdd
        sdd = clip_into(sdd, v_lo, v_hi)
        if sdd != before:
            PS[S_VCLIPS] += 1.0
        if sdd != torque_dd and not lo <= sdd <= hi:
            empty = True  # the combined interval (40) ∩ acceleration ∩ velocity is empty
    if sigma_d <= 0.0 and sdd < 0.0:  # forward only
        sdd = 0.0
    return sdd, empty


@njit
def dn_law(PJ: Any, PS: Any, t: float, q: Any, v: Any, z: Any, zd: Any) -> bool:
    """Eqs. (38)–(42): τ_cmd into row J_TC, ż into ``zd``; the goal held once σ ≥ s_f."""
    sigma = z[0]
    sigma_d = z[1]
    sf = PS[S_SF]
    n = PJ.shape[1]
    if sigma >= sf:  # the end of the path: hold the goal
        fric = PS[S_FRIC] != 0.0
        damp = damping_on(PS, t)
        along = PS[S_PATH] != 0.0
        if along:
            path_at(PJ, PS, sf, False)
        for i in range(n):
            e, _ = tracking_errors(PJ, i, along, sf, 0.0, q, v)
            ed = -v[i]  # the goal held at rest
            fb = PJ[J_KV, i] * ed + PJ[J_KP, i] * e
            fb, hh = with_parts(PJ, i, fb, PJ[J_H, i], ed, v[i], e, damp, fric)
            PJ[J_TC, i] = hh + fb
            PJ[J_HF, i] = hh
        if PS[S_ARM] != 0.0:
            arm_rows(PJ, PS, q, v)
            arm_command(PJ)
        zd[0] = 0.0
        zd[1] = 0.0
        return False
    fb = PJ[J_AA]
    sdd, empty = dn_acceleration(PJ, PS, t, q, v, sigma, sigma_d, PJ[J_K], PJ[J_H], fb, False)
    if PS[S_PATH] != 0.0:  # τ = K σ̈ + (K_c σ̇² + h + feedback), B of dn_acceleration
        for i in range(n):
            PJ[J_TC, i] = PJ[J_PK, i] * sdd + PJ[J_BB, i]
    else:
        for i in range(n):
            PJ[J_TC, i] = PJ[J_K, i] * sdd + PJ[J_HF, i] + fb[i]  # eq. (38)
    if PS[S_ARM] != 0.0:  # the box of this (q, q̇), written by dn_acceleration
        arm_command(PJ)
    zd[0] = sigma_d
    zd[1] = sdd
    return empty


@njit
def dn_rate(
    PJ: Any, PS: Any, q: Any, v: Any, t0: float, dt: float, sigma: float, sigma_d: float
) -> tuple[float, float, bool]:
    """(σ̇, σ̈) at (σ, σ̇) a time dt into a period that starts at t0, the measurement (q, q̇) of
    its start carried forward to q + q̇ dt (DahlNielsenController.advance); k, h of the
    measurement; zero once σ ≥ s_f."""
    if sigma >= PS[S_SF]:
        return 0.0, 0.0, False
    qx = PJ[J_QX]
    for i in range(q.size):
        qx[i] = q[i] + v[i] * dt
    sdd, empty = dn_acceleration(
        PJ, PS, t0 + dt, qx, v, sigma, sigma_d, PJ[J_KO], PJ[J_HO], PJ[J_AA], True
    )
    return sigma_d, sdd, empty


@njit
def dn_advance(PJ: Any, PS: Any, t0: float, t1: float, q: Any, v: Any, z: Any) -> bool:
    """z(t1) from z(t0) in place: RK4 substeps of at most PS[S_MAXSTEP] of eqs. (39)–(41)
    with the measurement carried forward (DahlNielsenController.advance says why)."""
    max_step = PS[S_MAXSTEP]
    steps = max(1, math.ceil((t1 - t0) / max_step - 1e-9))
    h = (t1 - t0) / steps
    s = z[0]
    sd = z[1]
    tau = 0.0  # time into the period
    empty = False
    for _ in range(steps):
        k1s, k1v, empty = dn_rate(PJ, PS, q, v, t0, tau, s, sd)
        k2s, k2v, empty = dn_rate(PJ, PS, q, v, t0, tau + h / 2, s + h / 2 * k1s, sd + h / 2 * k1v)
        k3s, k3v, empty = dn_rate(PJ, PS, q, v, t0, tau + h / 2, s + h / 2 * k2s, sd + h / 2 * k2v)
        k4s, k4v, empty = dn_rate(PJ, PS, q, v, t0, tau + h, s + h * k3s, sd + h * k3v)
        s = s + h / 6 * (k1s + 2 * k2s + 2 * k3s + k4s)
        sd = sd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        tau += h
    z[0] = s
    z[1] = sd
    return empty


@njit
def ts_law(PJ: Any, PS: Any, t: float, q: Any, v: Any, z: Any, zd: Any) -> bool:
    """Eqs. (25)–(35): τ_cmd into row J_TC, ż into ``zd``, the mode into PS;
    with the arrival parts' friction, damping, integral action and braking law; the kinematic
    bounds of :func:`ts_kinematic`."""
    c = z[0]
    cd = z[1]
    s, sd, sdd = sample(PS, t)
    sigma = c * s  # eq. (25)
    sigma_d = cd * s + c * sd
    gamma = 2.0 * cd * sd + c * sdd  # eq. (27)
    n = PJ.shape[1]
    A = PJ[J_AA]
    B = PJ[J_BB]
    big = 0.0
    nan = False
    fric = PS[S_FRIC] != 0.0
    damp = damping_on(PS, t)
    integ = PS[S_INT] != 0.0
    along = PS[S_PATH] != 0.0
    if along:  # q_d(σ), and τ = K σ̈ + K_c σ̇² + …: A_i = K_i s, B_i = K_i γ + K_c,i σ̇² + …
        path_at(PJ, PS, sigma, False)
    for i in range(n):
        e, ed = tracking_errors(PJ, i, along, sigma, sigma_d, q, v)  # eqs. (29)–(30)
        fb = PJ[J_KV, i] * ed + PJ[J_KP, i] * e
        fb, hh = with_parts(PJ, i, fb, PJ[J_H, i], ed, v[i], e, damp, fric)
        if integ:  # integral action's τ_I = k_I ξ (arrival.IntegralAction)
            fb = fb + PJ[J_KI, i] * z[2 + i]
        PJ[J_HF, i] = hh
        if along:
            k = PJ[J_PK, i]
            B[i] = k * gamma + PJ[J_PC, i] * (sigma_d * sigma_d) + hh + fb
        else:
            k = PJ[J_K, i]
            B[i] = k * gamma + hh + fb
        x = k * s
        A[i] = x
        ax = abs(x)
        if ax != ax:
            nan = True
        elif ax > big:
            big = ax
    if n > 0 and not nan and big > 0.0:
        thr = NEGLIGIBLE * big
        for i in range(n):
            if not abs(A[i]) > thr:
                A[i] = 0.0
    arm = PS[S_ARM] != 0.0
    if arm:  # eqs. (31)–(32) within the arm's viability bound (base.ArmBound)
        arm_rows(PJ, PS, q, v)
        lo, hi = interval(A, B, PJ[J_ELO], PJ[J_EHI])
    else:
        lo, hi = interval(A, B, PJ[J_TMIN], PJ[J_TMAX])  # eqs. (31)–(32)
    t_lo = lo
    t_hi = hi
    if arm and along and PJ[J_MON, 0] != 0.0 and PS[S_BOX] != 0.0 and lo <= hi:  # towards the box
        lo, hi = arm_path_interval(PJ, A, B, lo, hi)
    steer = PS[S_BRAKE] != 0.0 and (PS[S_BFROM] != 0.0 or t >= PS[S_BTF])
    brake = 0.0
    if steer:  # the braking law replaces eq. (35) (BrakingLaw.braking, .u)
        brake = braking_accel(PS, sigma, s, gamma, lo, hi)
        u = braking_u(PS, c, cd, s, sd, sdd, brake)
    else:
        u = -PS[S_KVC] * cd + PS[S_KPC] * (1.0 - c)  # eq. (35)
    cdd, empty = saturate_in(u, lo, hi, False)  # eq. (34)
    if (cdd == lo and lo != t_lo) or (cdd == hi and hi != t_hi):
        # the box's velocity viability bound (its rows are λ (v̲ − q̇), λ (v̄ − q̇)) set c̈: a
        # velocity clip, so that the simulator splits a step across the plan's s̈ jumps while
        # it acts (sim.plant.advance_across; first-order otherwise: the small via run's
        # reference, held just inside its cap by the box, went 1 + 9.9e-8 past v_max)
        PS[S_VCLIPS] += 1.0
    if steer:
        kind = BRAKING  # saturated or not: its flow saturates (TimeScalingController.law)
    else:
        kind = FREE if cdd == u else HELD
    PS[S_HBRK] = brake
    PS[S_HLO] = lo
    PS[S_HHI] = hi
    if PS[S_SDMAX] < math.inf or PS[S_SDDCAP] < math.inf:
        x = ts_kinematic(PJ, PS, t, c, cd, s, sd, sdd, cdd, kind)
        if x != cdd:
            # the kinematic bounds took c̈ out of the torque interval: the combined interval
            # was empty (TimeScalingController.law)
            if not lo <= x <= hi:
                empty = True
            cdd = x
            kind = HELD
    if not along and PS[S_BRAKE] != 0.0:  # σ ≤ s_f (goal_bound)
        x = (goal_bound(PS, sigma, sigma_d, PS[S_VRATE]) - gamma) / s
        if cdd > x:
            if not lo <= x:
                empty = True
            cdd = x
            kind = HELD
            PS[S_VCLIPS] += 1.0
    for i in range(n):
        PJ[J_TC, i] = A[i] * cdd + B[i]  # eq. (28)
    if arm:
        arm_command(PJ)
    zd[0] = cd  # eq. (33)
    zd[1] = cdd
    if integ:
        integral_rate(PJ, PS, t, q, v, sigma, z, zd)
    PS[S_CDD] = cdd
    PS[S_KIND] = kind
    return empty


@njit
def integral_rate(
    PJ: Any, PS: Any, t: float, q: Any, v: Any, sigma: float, z: Any, zd: Any
) -> None:
    """ξ̇ of integral action (arrival.IntegralAction) into zd[2:]: e_p once settled near the
    goal after t_f (t ≥ t_f, every |q_goal,i − q_i| ≤ band and |q̇_i| ≤ speed), else 0; a joint
    stops integrating while its command τ_cmd (row J_TC) is at the torque limit in the direction
    e_p pushes, or its ξ at ±ξ_max in that direction (anti-windup)."""
    n = PJ.shape[1]
    along = PS[S_PATH] != 0.0
    settled = t >= PS[S_ITF]
    if settled:
        for i in range(n):
            if abs(PJ[J_GOAL, i] - q[i]) > PS[S_IBAND] or abs(v[i]) > PS[S_ISPEED]:
                settled = False
                break
    for i in range(n):
        if not settled:
            zd[2 + i] = 0.0
            continue
        e, _ = tracking_errors(PJ, i, along, sigma, 0.0, q, v)  # eq. (29), this ts_law's path_at
        x = z[2 + i]
        tc = PJ[J_TC, i]
        if e > 0.0:
            blocked = tc >= PJ[J_TMAX, i] or x >= PJ[J_XIMAX, i]
        else:
            blocked = tc <= PJ[J_TMIN, i] or x <= -PJ[J_XIMAX, i]
        zd[2 + i] = 0.0 if blocked else e


@njit
def next_sample_interval(
    c: float, cd: float, s1: float, sd1: float, period: float, sd_max: float
) -> tuple[float, float]:
    """The held time-scaling accelerations c̈ [1/s^2] that put σ̇ of the next sample within ±σ̇_max.

    Sampled mode (zero-order hold, period T): over [t, t + T] a held c̈ = C gives
    ċ(t+T) = ċ + C T and c(t+T) = c + ċ T + C T²/2, so with the plan's (s_1, ṡ_1) at t + T,

        σ̇(t+T) = ċ(t+T) s_1 + c(t+T) ṡ_1 = P + C Q,
        P = ċ s_1 + (c + ċ T) ṡ_1,   Q = T s_1 + T² ṡ_1 / 2 > 0   (s_1 ≥ s_0 > 0, ṡ_1 ≥ 0),

    and |σ̇(t+T)| ≤ σ̇_max is (−σ̇_max − P)/Q ≤ C ≤ (σ̇_max − P)/Q: the exact condition of the next
    instant the loop sees (never empty: its width is 2 σ̇_max / Q). Returns (lo, hi).
    """
    if not math.isfinite(sd_max):
        return -math.inf, math.inf
    p = cd * s1 + (c + cd * period) * sd1
    q = period * s1 + 0.5 * period * period * sd1
    return (-sd_max - p) / q, (sd_max - p) / q


#: the fixed-point iterations of :func:`path_next_sample_interval` at most (each one a path point;
#: the contraction factor was 4.5e-3 on the UR5's blend at 500 Hz, so three or four are enough)
AHEAD_ITERATIONS = 8


@njit
def ahead_speed_cap(PJ: Any, PS: Any, sigma: float, cap_now: float) -> float:
    """min(``cap_now``, σ̇_max(σ)) [1/s]: q_d, q_d′, q_d″ at path point ``sigma`` into rows J_QDA,
    J_Q1A, J_Q2A and :func:`path_speed_cap` of them (the sampled bound's cap a period on)."""
    path_point(PS[int(PS[S_POFF]) :], sigma, PJ[J_QDA], PJ[J_Q1A], PJ[J_Q2A])
    return min(cap_now, path_speed_cap(PJ, J_Q1A))


@njit
def path_next_sample_interval(
    PJ: Any, PS: Any, c: float, cd: float, s1: float, sd1: float, period: float, cap_now: float
) -> tuple[float, float]:
    """The held c̈ [1/s^2] that put the reference of the next sample within its joints'
    velocity limits along a path: |q_d,i′(σ(t+T))| |σ̇(t+T)| ≤ v_i for every i.

    Over the hold [t, t + T] with c̈ = C held (as :func:`next_sample_interval`),

        σ̇(t+T) = P + C Q,                    P = ċ s_1 + (c + ċ T) ṡ_1,  Q = T s_1 + T² ṡ_1/2,
        σ(t+T) = c(t+T) s_1 = σ_a + C R,     σ_a = (c + ċ T) s_1,         R = T² s_1/2,

    so the cap the next sample meets, σ̇_max(σ(t+T)) = min_i v_i/|q_d,i′(σ(t+T))|, moves with C
    too. Taken at σ_a alone (C = 0) it missed by σ̇_max′ C R: on the UR5's blend at 500 Hz,
    C R = 1.8e-6 where σ̇_max falls at 4.5 /s along σ (joint 1 turning into the arc), and the
    next sample's |q̇_d| came out 1 + 3.7e-6 above v. The exact condition, with the cap of the
    sample's own point and, as before, not above the cap at the reference's σ now
    (``cap_now``), is

        −m(σ_a + C R) ≤ P + C Q ≤ m(σ_a + C R),   m(σ) = min(cap_now, σ̇_max(σ)).

    Its upper end C* solves C = F(C) = (m(σ_a + C R) − P)/Q. F is a contraction: where joint i
    binds, m′ = −m q_d,i″/q_d,i′ (m is Lipschitz where it switches joint), so
    |F′| = R |m′|/Q ≤ (T/2) m |q_d,i″/q_d,i′| = half of the angle (in rad) that joint i's
    direction q_d,i′ turns through in one period at σ̇ = m (4.5e-3 on the UR5's blend at 500 Hz).
    So g(C) = m(σ_a + C R) − P − C Q falls strictly (g′ ≤ R |m′| − Q < 0): the feasible C are
    exactly C ≤ C*, and the iteration C_{k+1} = F(C_k) from C_0 = (m(σ_a) − P)/Q (the old,
    C = 0 bound) converges to C* with the error shrinking by |F′| per step. It stops when a
    step moves σ̇(t+T) by at most 1e-13 m, or after :data:`AHEAD_ITERATIONS`; then the next
    sample's |q̇_d| is within m (1 + 1e-13 + rounding). The lower end is the same with −m.
    On a straight segment q_d′ is constant, F is constant and C_1 = C_0: the old numbers bit
    for bit (the line does not come here: :func:`next_sample_interval`). Returns (lo, hi)."""
    p = cd * s1 + (c + cd * period) * sd1
    q = period * s1 + 0.5 * period * period * sd1
    r = 0.5 * period * period * s1
    base = (c + cd * period) * s1
    ends = (1.0, -1.0)
    out_hi = 0.0
    out_lo = 0.0
    for side in ends:
        m = ahead_speed_cap(PJ, PS, base, cap_now)
        x = (side * m - p) / q
        for _ in range(AHEAD_ITERATIONS):
            m = ahead_speed_cap(PJ, PS, base + x * r, cap_now)
            y = (side * m - p) / q
            moved = abs(y - x) * q
            x = y
            if not moved > 1e-13 * m:
                break
        if side > 0.0:
            out_hi = x
        else:
            out_lo = x
    return out_lo, out_hi


@njit
def ts_kinematic(
    PJ: Any,
    PS: Any,
    t: float,
    c: float,
    cd: float,
    s: float,
    sd: float,
    sdd: float,
    cdd: float,
    kind: float,
) -> float:
    """c̈ after the acceleration and velocity bounds on the reference:
    clipped into the σ̈ cap, then into the velocity bound (continuous: the viability bound;
    sampled: σ̇ at the next sample under the mode the period will run in), which wins over
    both the torque interval and the σ̈ cap (the braking law's held A, c̈^min, c̈^max in PS).
    Along a path the σ̈ bounds are the joints' own (:func:`path_bounds`, q_d′ and q_d″ of this
    ts_law's :func:`path_at`), mapped to c̈ = (σ̈ − γ)/s, and the sampled bound is
    :func:`path_next_sample_interval`: σ̇_max at the path point the next sample is at under the
    held c̈ itself (not above the one at the reference's σ now)."""
    gamma = 2.0 * cd * sd + c * sdd  # eq. (27)
    x = cdd
    cap = PS[S_SDDCAP]
    sd_max = PS[S_SDMAX]
    along = PS[S_PATH] != 0.0
    period = PS[S_PERIOD]
    if along:
        sigma_d = cd * s + c * sd
        a_lo, a_hi, v_lo, v_hi = path_bounds(PJ, sigma_d, PS[S_VRATE])
        x = clip_into(x, (a_lo - gamma) / s, (a_hi - gamma) / s)
        if PS[S_NPROF] > 0.0:  # never faster than the plan's own speed where the reference is
            hi = (profile_bound(PS, c * s, sigma_d, PS[S_VRATE]) - gamma) / s
            if x > hi:
                x = hi
                PS[S_VCLIPS] += 1.0
        if sd_max < math.inf and period == 0.0:
            before = x
            x = clip_into(x, (v_lo - gamma) / s, (v_hi - gamma) / s)
            if x != before:
                PS[S_VCLIPS] += 1.0
            return x
        if sd_max < math.inf:  # sampled: σ̇_max at the next sample's own path point
            s1, sd1 = sample_ahead(PS, t)
            cap_now = path_speed_cap(PJ, J_Q1)
            n_lo, n_hi = path_next_sample_interval(PJ, PS, c, cd, s1, sd1, period, cap_now)
            if x != cdd or kind == HELD:
                return clip_into(x, n_lo, n_hi)
            if kind == FREE:  # where would the flow put σ and σ̇ at t + T?
                x1, cd1 = linear_flow(PS[S_KPC], PS[S_KVC], c - 1.0, cd, period)
                c1 = 1.0 + x1
            else:
                c1, cd1 = braking_flow(PS, t, c, cd, period)
            sigma_d1 = cd1 * s1 + c1 * sd1
            m = ahead_speed_cap(PJ, PS, c1 * s1, cap_now)
            if sigma_d1 > m:
                x = n_hi
            elif sigma_d1 < -m:
                x = n_lo
            return x
    elif cap < math.inf:
        x = clip_into(x, (-cap - gamma) / s, (cap - gamma) / s)
    if sd_max < math.inf:
        if period == 0.0:  # continuous: the viability bound
            v_lo, v_hi = scale_velocity_interval(c, cd, s, sd, gamma, sd_max, PS[S_VRATE])
            before = x
            x = clip_into(x, v_lo, v_hi)
            if x != before:
                PS[S_VCLIPS] += 1.0
        else:  # sampled: σ̇ at the next sample (next_sample_interval)
            s1, sd1 = sample_ahead(PS, t)
            n_lo, n_hi = next_sample_interval(c, cd, s1, sd1, period, sd_max)
            if x != cdd or kind == HELD:
                x = clip_into(x, n_lo, n_hi)
            else:  # free or braking: where would its flow put σ̇ at t + T?
                if kind == FREE:
                    x1, cd1 = linear_flow(PS[S_KPC], PS[S_KVC], c - 1.0, cd, period)
                    c1 = 1.0 + x1
                else:
                    c1, cd1 = braking_flow(PS, t, c, cd, period)
                sigma_d1 = cd1 * s1 + c1 * sd1
                if sigma_d1 > sd_max:
                    x = n_hi
                elif sigma_d1 < -sd_max:
                    x = n_lo
    return x


@njit
def linear_flow(kpc: float, kvc: float, x: float, y: float, dt: float) -> tuple[float, float]:
    """Exact solution of ẍ = −k_pc x − k_vc ẋ over dt [s] from (x, ẋ) = (x, y): with x = c − 1,
    y = ċ the free mode of eqs. (34)–(35) (closed form in :mod:`timescale.control.time_scaling`;
    a series in δ² dt² near 0)."""
    mu = -0.5 * kvc
    delta2 = 0.25 * kvc * kvc - kpc
    w = delta2 * dt * dt
    if abs(w) < 1e-6:
        cc = 1.0 + w / 2.0 + w * w / 24.0
        ss = dt * (1.0 + w / 6.0 + w * w / 120.0)
    elif delta2 > 0:
        dl = math.sqrt(delta2)
        cc = math.cosh(dl * dt)
        ss = math.sinh(dl * dt) / dl
    else:
        om = math.sqrt(-delta2)
        cc = math.cos(om * dt)
        ss = math.sin(om * dt) / om
    ex = math.exp(mu * dt)
    x1 = ex * (cc * x + ss * (0.5 * kvc * x + y))
    y1 = ex * (cc * y + ss * (-kpc * x - 0.5 * kvc * y))
    return x1, y1


@njit
def braking_accel(PS: Any, sigma: float, s: float, gamma: float, lo: float, hi: float) -> float:
    """The braking law's A, the braking σ̈ available now from c̈ ∈ [lo, hi] (31)–(32),
    clamped into [A_MIN, A_MAX] (as Python's min(max(a, A_MIN), A_MAX))."""
    if sigma <= PS[S_BSF]:
        a = -(lo * s + gamma)
    else:
        a = hi * s + gamma
    if not math.isfinite(a):
        return A_MAX
    a = A_MIN if A_MIN > a else a
    return A_MAX if A_MAX < a else a


@njit
def braking_path_accel(PS: Any, sigma: float, sigma_d: float, brake: float) -> float:
    """σ̈* of the braking law (arrival, **terminal**) at (σ, σ̇) with braking acceleration
    A = ``brake``: −g(D) σ̇*(D) + 2 ω_0 (σ̇*(D) − σ̇), D = s_f − σ."""
    w0 = PS[S_BW0]
    ba = PS[S_BBETA] * brake
    left = PS[S_BSF] - sigma  # D
    d = ba / w0
    root = math.sqrt(2.0 * ba * abs(left) + d * d)
    target = math.copysign(root - d, left)  # σ̇*(D)
    slope = ba / root  # g(D)
    return -slope * target + 2.0 * w0 * (target - sigma_d)


@njit
def braking_u(PS: Any, c: float, cd: float, s: float, sd: float, sdd: float, brake: float) -> float:
    """u = (σ̈* − γ)/s [1/s^2] of the braking law at (c, ċ), plan sample (s, ṡ, s̈), A = ``brake``."""
    gamma = 2.0 * cd * sd + c * sdd
    return (braking_path_accel(PS, c * s, cd * s + c * sd, brake) - gamma) / s


@njit
def braking_rate(PS: Any, t: float, c: float, cd: float) -> float:
    """c̈ = sat(u; c̈^min, c̈^max) of the braking law at time t, with the A and the bounds held
    in PS (u itself if the interval is empty)."""
    s, sd, sdd = sample(PS, t)
    u = braking_u(PS, c, cd, s, sd, sdd, PS[S_HBRK])
    lo = PS[S_HLO]
    hi = PS[S_HHI]
    if lo > hi:
        return u
    x = lo if lo > u else u  # min(max(u, lo), hi) as Python takes it
    return hi if hi < x else x


@njit
def braking_flow(PS: Any, t: float, c: float, cd: float, dt: float) -> tuple[float, float]:
    """(c, ċ) after dt [s] from time t under the braking law (the bounds and A of the period's
    start held), RK4 substeps of
    at most PS[S_BSTEP] (a bang-bang plan: its sample at every substep)."""
    steps = max(1, math.ceil(dt / PS[S_BSTEP] - 1e-9))
    h = dt / steps
    for _ in range(steps):
        k1c = cd
        k1v = braking_rate(PS, t, c, cd)
        k2c = cd + 0.5 * h * k1v
        k2v = braking_rate(PS, t + 0.5 * h, c + 0.5 * h * k1c, k2c)
        k3c = cd + 0.5 * h * k2v
        k3v = braking_rate(PS, t + 0.5 * h, c + 0.5 * h * k2c, k3c)
        k4c = cd + h * k3v
        k4v = braking_rate(PS, t + h, c + h * k3c, k4c)
        c += h / 6.0 * (k1c + 2.0 * k2c + 2.0 * k3c + k4c)
        cd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        t += h
    return c, cd


@njit
def ts_advance(PJ: Any, PS: Any, t0: float, dt: float, z: Any, zd: Any) -> None:
    """z over dt [s] from t0 in place with the measurement held, in the mode of the last ts_law
    (the exact zero-order-hold update of :mod:`timescale.control.time_scaling`): the linear flow
    of eq. (35), the braking law's RK4 substeps, or c̈ held; integral action's ξ += dt ξ̇ (ξ̇ of
    that ts_law, in ``zd``), clipped into [−ξ_max, ξ_max]."""
    if not dt > 0:
        return
    for i in range(z.size - 2):
        x = z[2 + i] + dt * zd[2 + i]
        lim = PJ[J_XIMAX, i]
        if x < -lim:
            x = -lim
        if x > lim:
            x = lim
        z[2 + i] = x
    c = z[0]
    cd = z[1]
    kind = PS[S_KIND]
    if kind == FREE:
        x1, cd1 = linear_flow(PS[S_KPC], PS[S_KVC], c - 1.0, cd, dt)
        c1 = 1.0 + x1
    elif kind == BRAKING:
        c1, cd1 = braking_flow(PS, t0, c, cd, dt)
    else:
        cdd = PS[S_CDD]
        c1 = c + cd * dt + 0.5 * cdd * dt * dt
        cd1 = cd + cdd * dt
    z[0] = c1
    z[1] = cd1


@njit
def law(scheme: int, PJ: Any, PS: Any, t: float, q: Any, v: Any, z: Any, zd: Any) -> bool:
    """The law of ``scheme`` at (t, q, q̇, z): τ_cmd into J_TC, τ into J_TA, ż into ``zd``."""
    if scheme == TRACKING:
        empty = tracking_law(PJ, PS, t, q, v)
    elif scheme == DAHL_NIELSEN:
        empty = dn_law(PJ, PS, t, q, v, z, zd)
    else:
        empty = ts_law(PJ, PS, t, q, v, z, zd)
    saturate(PJ)
    return empty


@njit
def advance(
    scheme: int, PJ: Any, PS: Any, t0: float, t1: float, q: Any, v: Any, z: Any, zd: Any
) -> bool:
    """z(t1) from z(t0) in place with the measurement (q, q̇) of t0 held: Dahl–Nielsen's RK4
    substeps (k, h of the measurement in rows J_KO, J_HO), time scaling's exact update in the
    mode of the last ts_law at t0 (ξ̇ in ``zd``); nothing for tracking. Returns the empty flag
    of the last evaluation (Dahl–Nielsen)."""
    if scheme == DAHL_NIELSEN:
        return dn_advance(PJ, PS, t0, t1, q, v, z)
    if scheme == TIME_SCALING:
        ts_advance(PJ, PS, t0, t1 - t0, z, zd)
    return False


@njit
def tick(PJ: Any, PS: Any, z: Any, zd: Any, t: float, q: Any, v: Any) -> bool:
    """Controller.torque: advance z from the previous call's time PS[S_T0] (NaN: none) to t
    with the held measurement, hold (q, q̇), evaluate the law; τ_cmd in J_TC, τ in J_TA;
    returns the empty flag. The scheme is PS[S_SCHEME]."""
    n = PJ.shape[1]
    scheme = int(PS[S_SCHEME])
    t0 = PS[S_T0]
    if t0 == t0 and t > t0 and z.size > 0:
        advance(scheme, PJ, PS, t0, t, PJ[J_QH], PJ[J_VH], z, zd)
    PS[S_T0] = t
    for i in range(n):
        PJ[J_QH, i] = q[i]
        PJ[J_VH, i] = v[i]
    return law(scheme, PJ, PS, t, PJ[J_QH], PJ[J_VH], z, zd)


# ---- the simulator's RK4 stages (driven by timescale.sim.lean) ---------------------------------
# They live in this module, with the laws they call (Numba's on-disk cache is keyed by a digest
# of every kernel source, timescale.jit.cache_dir, so they could live in a file of their own).
#
# The stages of :class:`timescale.sim.plant.PinocchioPlant` with the control law, the friction
# and the logging in one call per stage; the arithmetic is the plant's, operation for operation
# (x + h/2 k₁, …, then x + (h/6)(k₁ + 2 k₂ + 2 k₃ + k₄) in that order). Friction as the plant has
# it: the ``sign`` model (f_C sgn(q̇) of each stage's velocity), or stick–slip while every joint
# with Coulomb friction slips (its sign fixed over the step, the step's end checked against the
# guard s_j q̇_j > 0). A step that starts with such a joint exactly at rest (STUCK) or whose guard
# fails (GUARD) is handed back, and the plant's own code takes it from the saved start of the step.
# The work array W (rows × N, N = 2n + n_z) holds x = (q, q̇, z) in continuous mode, (q, q̇) in
# sampled mode.

# rows of W
W_X, W_XS, W_S, W_K, W_ZD, W_TF, W_NQ, W_NV, W_QM, W_VM = range(10)
W_FB, W_FC, W_TA, W_X0, W_SG, W_TA0, W_ZD0 = range(10, 17)
W_ROWS = 17
# flags of cont_stage
PREP, LAW, NOISY = 1, 2, 4
#: friction codes (flags >> FR_SHIFT): 0 none, 1 viscous, 2 Coulomb sgn, 3 both; STICK_SLIP: b q̇ +
#: f_C s with s fixed over the step
FR_SHIFT = 4
STICK_SLIP = 4
# status bits returned
EMPTY, NONFINITE, BAD_TORQUE, STUCK, GUARD = 1, 2, 4, 8, 16


@njit
def _friction(W: Any, n: int, fr: int, tau: Any) -> None:
    """τ − f(q̇) into row W_TF, q̇ the stage state's: the plant's friction of eq. (1)."""
    XS = W[W_XS]
    TF = W[W_TF]
    for i in range(n):
        vi = XS[n + i]
        if fr == STICK_SLIP:  # PinocchioPlant._flow, slipping: tau − (b v + f_C s)
            TF[i] = tau[i] - (W[W_FB, i] * vi + W[W_FC, i] * W[W_SG, i])
        elif fr == 3:  # plant_dynamics, both terms (few joints: the sign on floats)
            sg = 1.0 if vi > 0.0 else (-1.0 if vi < 0.0 else (vi if vi != vi else 0.0))
            TF[i] = tau[i] - (W[W_FB, i] * vi + W[W_FC, i] * sg)
        elif fr == 1:
            TF[i] = tau[i] - W[W_FB, i] * vi
        elif fr == 2:
            sg = 1.0 if vi > 0.0 else (-1.0 if vi < 0.0 else (vi if vi != vi else 0.0))
            TF[i] = tau[i] - W[W_FC, i] * sg
        else:
            TF[i] = tau[i]


@njit
def _start(W: Any, n: int, N: int, fr: int) -> int:
    """Stage 0: the step starts at x (saved in W_X0); under stick–slip the signs s_j of the
    step, and STUCK if a joint with Coulomb friction is exactly at rest."""
    X = W[W_X]
    for i in range(N):
        W[W_XS, i] = X[i]
        W[W_X0, i] = X[i]
    status = 0
    if fr == STICK_SLIP:
        for i in range(n):
            vi = X[n + i]
            if W[W_FC, i] > 0.0:
                if vi == 0.0:
                    status |= STUCK
                W[W_SG, i] = 1.0 if vi > 0.0 else (-1.0 if vi < 0.0 else vi)
            else:
                W[W_SG, i] = 0.0
    return status


@njit
def _rk4(W: Any, a: Any, j: int, h: float, n: int, N: int, fr: int) -> int:
    """Stage j = 1, 2, 3 from the ABA result ``a`` of the stage before: k_{j} = (q̇, a, ż), the
    sum, the stage state x + c k (c = h/2, h/2, h); j = 4 ends the step, x + (h/6) Σ, and
    checks the stick–slip guard (GUARD if a slipping joint's velocity reached zero)."""
    X = W[W_X]
    XS = W[W_XS]
    S = W[W_S]
    K = W[W_K]
    ZD = W[W_ZD]
    n2 = 2 * n
    for i in range(N):
        if i < n:
            K[i] = XS[n + i]
        elif i < n2:
            K[i] = a[i - n]
        else:
            K[i] = ZD[i - n2]
    if j == 4:
        h6 = h / 6.0
        for i in range(N):
            S[i] = S[i] + K[i]
            X[i] = X[i] + h6 * S[i]
        if fr == STICK_SLIP:
            for i in range(n):
                sg = W[W_SG, i]
                if sg != 0.0 and sg * X[n + i] <= 0.0:
                    return GUARD
        return 0
    c = 0.5 * h if j < 3 else h
    for i in range(N):
        if j == 1:
            S[i] = K[i]
        else:
            S[i] = S[i] + 2.0 * K[i]
        XS[i] = X[i] + c * K[i]
    return 0


@njit
def cont_stage(
    scheme: int,
    W: Any,
    PJ: Any,
    PS: Any,
    a: Any,
    log: Any,
    t: float,
    j: int,
    h: float,
    row: int,
    flags: int,
) -> int:
    """One stage of the continuous mode. PREP: the stage state (j = 0 starts the step, j = 4
    ends it and returns); LAW: the law at the (noisy) stage state, the friction, and at j = 0
    the logged row. Returns the status bits."""
    n = PJ.shape[1]
    N = W.shape[1]
    n2 = 2 * n
    XS = W[W_XS]
    noisy = (flags & NOISY) != 0
    fr = flags >> FR_SHIFT
    status = 0
    if flags & PREP:
        if j == 0:
            status = _start(W, n, N, fr)
        else:
            status = _rk4(W, a, j, h, n, N, fr)
            if j == 4:
                return status
        if noisy:
            for i in range(n):
                W[W_QM, i] = XS[i] + W[W_NQ, i]
                W[W_VM, i] = XS[n + i] + W[W_NV, i]
    if not flags & LAW:
        return status
    if noisy:
        q = W[W_QM, :n]
        v = W[W_VM, :n]
    else:
        q = XS[:n]
        v = XS[n:n2]
    zd = W[W_ZD, : N - n2]
    empty = law(scheme, PJ, PS, t, q, v, XS[n2:], zd)
    tau = PJ[J_TA]
    _friction(W, n, fr, tau)
    if empty:
        status |= EMPTY
    if j == 0:
        X = W[W_X]
        out = log[row]
        out[0] = t
        for i in range(N):
            out[1 + i] = X[i]
            if not (X[i] - X[i] == 0.0):  # inf or nan
                status |= NONFINITE
        for i in range(n):
            out[1 + N + i] = PJ[J_TC, i]
            out[1 + N + n + i] = tau[i]
            W[W_TA0, i] = tau[i]
            if not (tau[i] - tau[i] == 0.0):
                status |= BAD_TORQUE
        for i in range(N - n2):
            W[W_ZD0, i] = zd[i]
        out[1 + N + n2] = 1.0 if empty else 0.0
    return status


@njit
def held_stage(W: Any, a: Any, j: int, h: float, fr: int) -> int:
    """One stage of the sampled mode, x = (q, q̇), the torque in row W_TA held: j = 0 starts a
    step, 1–3 the inner stages, 4 ends it. Returns the status bits (STUCK, GUARD)."""
    N = W.shape[1]
    n = N // 2
    if j == 0:
        status = _start(W, n, N, fr)
    else:
        status = _rk4(W, a, j, h, n, N, fr)
        if j == 4:
            return status
    _friction(W, n, fr, W[W_TA])
    return status


@njit
def batch_cont(
    W3: Any,
    PJ3: Any,
    PS2: Any,
    Q: Any,
    V: Any,
    TF: Any,
    A: Any,
    log3: Any,
    live: Any,
    status: Any,
    t: float,
    j: int,
    h: float,
    row: int,
    flags: Any,
) -> int:
    """cont_stage on every live column b of a lockstep batch (W3[b], PJ3[b], PS2[b]; A[:, b]
    the ABA result of the stage before), then the stage's (q, q̇, τ − f) into the columns of
    Q, V, TF for the next ABA. Per-column flags; the status bits per column into ``status``,
    their union returned."""
    B = W3.shape[0]
    n = PJ3.shape[2]
    out = 0
    for b in range(B):
        if not live[b]:
            status[b] = 0
            continue
        W = W3[b]
        st = cont_stage(
            int(PS2[b, S_SCHEME]), W, PJ3[b], PS2[b], A[:, b], log3[b], t, j, h, row, flags[b]
        )
        status[b] = st
        out |= st
        for i in range(n):
            Q[i, b] = W[W_XS, i]
            V[i, b] = W[W_XS, n + i]
            TF[i, b] = W[W_TF, i]
    return out


@njit
def batch_held(
    W3: Any, Q: Any, V: Any, TF: Any, A: Any, live: Any, status: Any, j: int, h: float, fr: Any
) -> int:
    """held_stage on every live column of a lockstep batch; see :func:`batch_cont`."""
    B = W3.shape[0]
    n = Q.shape[0]
    out = 0
    for b in range(B):
        if not live[b]:
            status[b] = 0
            continue
        W = W3[b]
        st = held_stage(W, A[:, b], j, h, fr[b])
        status[b] = st
        out |= st
        for i in range(n):
            Q[i, b] = W[W_XS, i]
            V[i, b] = W[W_XS, n + i]
            TF[i, b] = W[W_TF, i]
    return out


def last_braking(plan: Any) -> float:
    """s_b: where ``plan``'s last braking starts, its s̈ < 0 from there to s_f (goal_bound):
    a bang-bang plan's s_brake, a phase-plane plan's first node of its last run of segments
    with s̈ < 0; inf for any other plan (no bound)."""
    from timescale.plan.bang_bang import BangBangPlan
    from timescale.plan.optimum import Optimum

    if isinstance(plan, BangBangPlan):
        return float(plan.s_brake)
    if isinstance(plan, Optimum):
        u = np.asarray(plan.sdd_segment)
        k = u.size
        while k > 0 and u[k - 1] < 0.0:
            k -= 1
        return float(plan.s[k]) if k < u.size else math.inf
    return math.inf


class FastLaw:
    """One controller's law as the kernels run it: its PJ, PS arrays and the scheme code.

    Built by :class:`~timescale.control.base.Controller` (one for its :meth:`law
    <timescale.control.base.Controller.law>` and :meth:`advance`, one for the ticks of
    :meth:`~timescale.control.base.Controller.torque` and the simulator's compiled stages).
    The nominal model, the arrival parts and the arm bound pack their own numbers
    (``model.coefficients`` once, :meth:`ArrivalPart.pack
    <timescale.control.arrival.ArrivalPart.pack>`); ``constant_model`` says that k, h are
    constants already in PJ (``diagonal``); otherwise :meth:`refresh` writes them (rows J_K,
    J_H) before each evaluation: ``gravity`` (``model.gravity_only()``, the default model) is
    the one Pinocchio call of h = ĝ(q) with k constant, else ``model.coefficients``.
    """

    def __init__(self, controller: Any, scheme: int) -> None:
        from timescale.exceptions import SettingsError
        from timescale.plan.bang_bang import BangBangPlan
        from timescale.plan.optimum import Optimum
        from timescale.plan.path import LinePath

        path = controller.path
        n = path.n
        self.scheme = scheme
        self.n = n
        self.n_states = controller.n_states
        #: the reference follows a packed path (q_d(σ) of timescale.plan.path_kernel), not
        #: the line's a σ + b
        self.along = not isinstance(path, LinePath)
        bound = controller.arm_bound
        table = None if bound is None else bound.mass
        nodes = ARM_NODES if table is None else table.shape[0] // max(n, 1)
        if self.along and table is None:
            nodes = 0  # the arm's M̂(q) comes from the bound's mass_of (refresh)
        # M̂ and the held M̂ (along a path), the mass table and its work rows
        PJ = np.zeros((J_ROWS + (nodes + 3) * n, n))
        if not self.along:
            PJ[J_A] = controller.a
            PJ[J_B] = controller.b
        PJ[J_KP] = controller.kp
        PJ[J_KV] = controller.kv
        PJ[J_TMIN] = controller.torque_min
        PJ[J_TMAX] = controller.torque_max
        model = controller.model
        self.coefficients = model.coefficients
        k, h = model.coefficients(PJ[J_QH], PJ[J_VH])  # at rest at q = 0
        PJ[J_K] = k
        PJ[J_H] = h
        PJ[J_KO] = k
        PJ[J_HO] = h
        self.constant_model = model.constant
        self.gravity: Any = model.gravity_only()
        plan = controller.plan
        self.bang_bang = type(plan) is BangBangPlan
        if scheme == DAHL_NIELSEN and not self.bang_bang and not isinstance(plan, Optimum):
            raise SettingsError(
                "plan",
                type(plan).__name__,
                "Dahl–Nielsen reads its profile (42) off a bang-bang or phase-plane (Optimum) plan",
            )
        # the nodes of line_profile: Dahl–Nielsen's profile (42) (the nominal LinePlan, or the
        # optimum of --plan optimum); time scaling's profile_bound along a path and its goal
        # bound on the line (any phase-plane plan, the optimum of --plan optimum too)
        if scheme in (DAHL_NIELSEN, TIME_SCALING) and isinstance(plan, Optimum):
            m = plan.s.size
            PS = np.zeros(S_SIZE + 3 * m - 1)
            PS[S_NPROF] = m
            PS[S_SIZE : S_SIZE + m] = plan.s
            PS[S_SIZE + m : S_SIZE + 2 * m] = plan.sd
            PS[S_SIZE + 2 * m :] = plan.sdd_segment
        else:
            PS = np.zeros(S_SIZE)
        #: q -> M̂(q) of the nominal model along a path where it is coupled (full), else None
        self.mass: Any = None
        #: q -> M̂(q) of the arm bound's projection along a path, else None
        self.arm_mass: Any = None
        if self.along:  # the path after everything else in PS, its M̂ rows, the joints' limits
            PS = np.concatenate([PS, path.packed()])
            PS[S_PATH] = 1.0
            PS[S_POFF] = PS.size - path.packed().size
            PJ[J_VLIM] = controller.limits.velocity_max
            PJ[J_ALIM] = controller.limits.accel_max
            inertia = model.inertia()
            if inertia is None:
                self.mass = model.mass
                M = self.mass(path.start)
            else:
                M = np.diag(np.asarray(inertia, dtype=float))
            PJ[J_ROWS : J_ROWS + n] = M
            PJ[J_ROWS + n : J_ROWS + 2 * n] = M
            if bound is not None and table is None and bound.mass_of is not None:
                self.arm_mass = bound.mass_of
        g = controller.gains
        PS[S_KPC], PS[S_KVC], PS[S_ALPHA] = g.kpc, g.kvc, g.alpha
        PS[S_S0], PS[S_SF] = controller.path.s0, controller.path.sf
        PS[S_TF] = plan.duration
        if isinstance(plan, BangBangPlan):
            PS[S_TS], PS[S_SDDMAX], PS[S_SDDMIN] = plan.t_switch, plan.sdd_max, plan.sdd_min
            PS[S_SS], PS[S_SDS] = plan.s_switch, plan.sd_switch
            PS[S_TB], PS[S_SB] = plan.t_brake, plan.s_brake
        PS[S_BB] = 1.0 if self.bang_bang else 0.0
        PS[S_MAXSTEP] = 1e-4
        PS[S_SDMAX] = controller.sd_max
        PS[S_SDDCAP] = controller.sdd_cap
        PS[S_VRATE] = controller.velocity_rate
        PS[S_SCHEME] = scheme
        PS[S_T0] = math.nan
        for part in controller.parts:
            part.pack(PJ, PS)
        PS[S_BGOAL] = math.inf
        # the box's narrowing needs the command's own model to predict q̈: a decoupled model's
        # feedback on one joint moves its neighbours as well, and with the narrowing on the
        # defaults lost 4 % on xarm7's via pair and a Dahl–Nielsen run from above the limits
        # went 1.02 × past v_max (the projection guards a decoupled model's command instead)
        PS[S_BOX] = 1.0 if model.inertia() is None else 0.0
        if scheme == TIME_SCALING and not self.along and PS[S_BRAKE] != 0.0 and PS[S_BFROM] == 0.0:
            PS[S_BGOAL] = last_braking(plan)
        if bound is not None:
            PS[S_ARM] = 1.0
            PJ[J_VG] = bound.inertia
            PJ[J_VRHO] = bound.coupling
            PJ[J_VMX] = bound.velocity_max
            PJ[J_KQ] = bound.braking
            PJ[J_QLO] = bound.lower
            PJ[J_QHI] = bound.upper
            if table is not None:
                PJ[J_MON] = 1.0
                PJ[J_MFROM] = bound.mass_from
                PJ[J_MTO] = bound.mass_to
                PJ[J_ROWS + 2 * n : J_ROWS + (2 + nodes) * n] = table
            elif self.arm_mass is not None:  # M̂(q) itself, written by refresh
                PJ[J_MON] = 1.0
                PJ[PJ.shape[0] - n :] = self.arm_mass(path.start)
        self.PJ = PJ
        self.PS = PS
        self.zd = np.zeros(controller.n_states)
        self.sample = plan.sample
        self.tc = PJ[J_TC]  # views of the outputs
        self.ta = PJ[J_TA]
        self.period: float | None = None
        self.velocity_rate = controller.velocity_rate
        self._tick: Any = None
        self._law: Any = None
        self._advance: Any = None

    @property
    def velocity_clips(self) -> int:
        """How many evaluations had their path acceleration clipped by the velocity bound."""
        return int(self.PS[S_VCLIPS])

    def _check_flow(self) -> None:
        """The online braking law's sampled flow samples the plan between ticks: the kernels
        compute that for a bang-bang plan only."""
        PS = self.PS
        if PS[S_BRAKE] != 0.0 and PS[S_BFROM] != 0.0 and not self.bang_bang:
            from timescale.exceptions import SettingsError

            raise SettingsError(
                "arrival",
                "online",
                "runs sampled (a control rate, advance) on a bang-bang plan only",
            )

    def set_velocity_rate(self, rate: float) -> None:
        """λ [1/s] of the velocity viability bound (:func:`velocity_interval`)."""
        self.velocity_rate = rate
        self.PS[S_VRATE] = rate

    def set_period(self, period: float | None) -> None:
        """The control period T [s] of the sampled loop (None: continuous)."""
        if period is not None:
            self._check_flow()
        self.period = period
        self.PS[S_PERIOD] = 0.0 if period is None else period

    def restart(self) -> None:
        """Forget the previous call's time (the controller was reset)."""
        self.PS[S_T0] = math.nan

    def refresh(
        self, q: np.ndarray, v: np.ndarray, hold: bool = False, PJ: np.ndarray | None = None
    ) -> None:
        """The nominal model's k, h at the measurement (q, q̇) into rows J_K, J_H of ``PJ``
        (default this law's own; a lockstep batch passes its copy); with ``hold`` the previous
        ones first into J_KO, J_HO (the held measurement a tick advances over). Along a path
        also M̂(q) of a coupled model and of the arm bound (held likewise)."""
        if PJ is None:
            PJ = self.PJ
        if not self.constant_model:
            if hold:
                PJ[J_HO] = PJ[J_H]
            if self.gravity is not None:  # k constant, h = ĝ(q)
                PJ[J_H] = self.gravity(q)
            else:  # (along a path k is not read: K = M̂ q_d′ comes from the M̂ rows below)
                if hold:
                    PJ[J_KO] = PJ[J_K]
                k, h = self.coefficients(q, v)
                PJ[J_K] = k
                PJ[J_H] = h
        if self.along:  # M̂(q) of a coupled model (rows J_ROWS …), the arm bound's (last n rows)
            n = self.n
            if self.mass is not None:
                if hold:
                    PJ[J_ROWS + n : J_ROWS + 2 * n] = PJ[J_ROWS : J_ROWS + n]
                PJ[J_ROWS : J_ROWS + n] = self.mass(q)
            if self.arm_mass is not None:
                PJ[PJ.shape[0] - n :] = self.arm_mass(q)

    def tick(self, z: np.ndarray, t: float, q: np.ndarray, v: np.ndarray) -> bool:
        """One Controller.torque (see :func:`tick`) through the kernel's entry point."""
        if self._tick is None:
            from timescale import jit

            scratch = np.zeros(self.n)
            self._tick = jit.entry(tick, self.PJ, self.PS, z, self.zd, 0.0, scratch, scratch)
        return bool(self._tick(self.PJ, self.PS, z, self.zd, t, q, v))

    def evaluate(self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray) -> bool:
        """The law at (t, q, q̇, z) (float64 C-contiguous arrays): k, h and the plan's sample
        written, then :func:`law`; τ_cmd in ``tc``, τ in ``ta``, ż in ``zd``. Returns the
        empty flag."""
        if self._law is None:
            from timescale import jit

            self._law = jit.entry(law, self.scheme, self.PJ, self.PS, 0.0, q, v, z, self.zd)
        self.refresh(q, v)
        self.put_sample(t)
        return bool(self._law(self.scheme, self.PJ, self.PS, t, q, v, z, self.zd))

    def advance(
        self, t0: float, t1: float, q: np.ndarray, v: np.ndarray, z: np.ndarray, max_step: float
    ) -> tuple[np.ndarray, bool]:
        """(z(t1), the empty flag) from z(t0) with (q, q̇) held (:func:`advance`): the law at
        t0 sets time scaling's mode; Dahl–Nielsen's substeps are at most ``max_step`` [s]."""
        out = z.copy()
        if self.scheme == TRACKING or not t1 - t0 > 0 and self.scheme == TIME_SCALING:
            return out, False
        self._check_flow()
        PJ, PS = self.PJ, self.PS
        if self.scheme == TIME_SCALING:
            self.evaluate(t0, q, v, z)
        else:
            self.refresh(q, v)
            PJ[J_KO] = PJ[J_K]
            PJ[J_HO] = PJ[J_H]
            n = self.n
            PJ[J_ROWS + n : J_ROWS + 2 * n] = PJ[J_ROWS : J_ROWS + n]
        if self._advance is None:
            from timescale import jit

            self._advance = jit.entry(advance, self.scheme, PJ, PS, 0.0, 0.0, q, v, out, self.zd)
        PS[S_MAXSTEP] = max_step
        try:
            empty = bool(self._advance(self.scheme, PJ, PS, t0, t1, q, v, out, self.zd))
        finally:
            PS[S_MAXSTEP] = 1e-4
        return out, empty

    def put_sample(self, t: float) -> None:
        """Write (s, ṡ, s̈) at t (and (s, ṡ) at t + T when sampled) of a plan that is not a
        bang-bang plan into PS."""
        if not self.bang_bang:
            s, sd, sdd = self.sample(t)
            PS = self.PS
            PS[S_S], PS[S_SD], PS[S_SDD] = s, sd, sdd
            if PS[S_PERIOD] > 0.0:
                s1, sd1, _ = self.sample(t + PS[S_PERIOD])
                PS[S_S1], PS[S_SD1] = s1, sd1


# ---- the plan clock of an external speed factor (control.loop.LoopController) -----------------


@njit
def bang_bang_sample(PS: Any, t: float) -> tuple[float, float, float]:
    """(s, ṡ, s̈) of the bang-bang plan packed in PS at its own time t [s]: BangBangPlan.sample,
    eqs. (12)–(20) (bang–coast–bang under velocity limits)."""
    ts = PS[S_TS]
    tf = PS[S_TF]
    if t <= 0.0 or tf <= 0.0:
        return PS[S_S0], 0.0, (PS[S_SDDMAX] if t == 0.0 and tf > 0.0 else 0.0)
    if t <= ts:
        return PS[S_S0] + 0.5 * PS[S_SDDMAX] * t * t, PS[S_SDDMAX] * t, PS[S_SDDMAX]
    if t <= tf:
        tb = PS[S_TB]
        if t <= tb:  # coast (never for a bang–bang plan: t_b = t_s)
            return PS[S_SS] + PS[S_SDS] * (t - ts), PS[S_SDS], 0.0
        d = t - tb
        return (
            PS[S_SB] + PS[S_SDS] * d + 0.5 * PS[S_SDDMIN] * d * d,
            PS[S_SDS] + PS[S_SDDMIN] * d,
            PS[S_SDDMIN],
        )
    return PS[S_SF], 0.0, 0.0


@njit
def plan_clock(PS: Any, t: float) -> tuple[float, float, float]:
    """(τ [s], f, ḟ [1/s]) at t [s]: the plan clock τ̇ = f of an external speed factor f
    (:class:`timescale.control.loop.LoopController`), f rate-limited toward its set point.

    From the ramp's start t_w (PS[S_WT]) with τ(t_w) = τ_w, f(t_w) = f_w, f moves toward the set
    point f* at the rate ±r [1/s] until it meets it, then stays there (r > 0, f_w, f* in [0, 1]):

        f(t) = f_w ± r d for d = t − t_w < D = |f* − f_w| / r,   f* after,
        τ(t) = τ_w + ∫_{t_w}^{t} f = τ_w + (f_w ± r d / 2) d,   τ_w + (f_w + f*) D / 2 + f* (d − D),

    so τ and f are continuous (the reference's velocity f ṡ(τ) does not jump) and ḟ is ±r or 0.
    Before t_w (d < 0: the one period a kernel advances over before the update that set a new
    set point) f is held at f_w."""
    d = t - PS[S_WT]
    f0 = PS[S_WF]
    ft = PS[S_WFT]
    if d < 0.0 or ft == f0:
        return PS[S_WTAU] + f0 * d, f0, 0.0
    r = PS[S_WRATE]
    dur = abs(ft - f0) / r
    rate = r if ft > f0 else -r
    if d < dur:
        return PS[S_WTAU] + (f0 + 0.5 * rate * d) * d, f0 + rate * d, rate
    return PS[S_WTAU] + 0.5 * (f0 + ft) * dur + ft * (d - dur), ft, 0.0


@njit
def warp_sample(s: float, sd: float, sdd: float, f: float, fd: float) -> tuple[float, float, float]:
    """The plan's sample (s, ṡ, s̈) at τ seen on the clock τ̇ = f, τ̈ = ḟ: (s, f ṡ, f² s̈ + ḟ ṡ)
    (ros2_controllers #1906: s₂(t) = s₁(τ), v₂ = v₁ τ̇, a₂ = a₁ τ̇² + v₁ τ̈)."""
    return s, f * sd, f * f * sdd + fd * sd


@njit
def clock_update(PS: Any, t: float) -> int:
    """The plan clock at an update at t [s] (:func:`plan_clock`): τ and f into PS[S_WNOW],
    PS[S_WFNOW], and the arrival parts' t_f put on the plan clock — the law compares its own
    t with them, so each becomes its packed value (S_WDTF, S_WBTF, S_WITF) + t − τ, and
    t ≥ t_f + t − τ is τ ≥ t_f at this update (damping and integral action after t_f, the
    braking law's switch). Returns 1 if τ ≥ t_f of the plan (PS[S_TF]), + 2 if f = 0 (an int:
    the caller decides its state without a new object)."""
    tau, f, _ = plan_clock(PS, t)
    PS[S_WNOW] = tau
    PS[S_WFNOW] = f
    lag = t - tau
    PS[S_DTF] = PS[S_WDTF] + lag
    PS[S_BTF] = PS[S_WBTF] + lag
    PS[S_ITF] = PS[S_WITF] + lag
    code = 1 if tau >= PS[S_TF] else 0
    if f == 0.0:
        code += 2
    return code
