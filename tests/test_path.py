"""Tests of the joint paths (timescale.plan.path). The straight path q_d(s) = a s + b of eq. (5):
the NOTES.md normalisation (exact on the paper's example), the toppra-style ``path(s, order)``
call checked against toppra's own spline interpolator, zero-length motions and bad input. The
paths through waypoints: the Kunz–Stilman blend against its closed forms (radius, centre,
deviation ℓ tan(α/4)), C¹ continuity and unit speed, rest points, reversals; the spline's
interpolation and its joint-limit refusal against a dense scan; bad waypoints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from timescale.exceptions import ConfigurationError, SettingsError
from timescale.plan.path import BlendedPath, JointPath, LinePath, SplinePath

joint_values = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)


def test_paper_example_normalisation_is_exact() -> None:
    """Section 6 / NOTES.md: (0, 0) → (π/4, π/4) gives exactly a = (1, 1), b = (−1, −1),
    s ∈ [1, 1 + π/4], i.e. q_d(s) = (s − 1, s − 1)."""
    path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
    np.testing.assert_array_equal(path.a, [1.0, 1.0])
    np.testing.assert_array_equal(path.b, [-1.0, -1.0])
    assert path.s0 == 1.0
    assert path.sf == 1.0 + math.pi / 4
    np.testing.assert_array_equal(path.path_interval, [1.0, 1.0 + math.pi / 4])
    s = np.linspace(1.0, 1.0 + math.pi / 4, 7)
    np.testing.assert_allclose(path(s), np.column_stack([s - 1.0, s - 1.0]), rtol=0, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(
    start=st.lists(joint_values, min_size=1, max_size=7),
    delta=st.lists(joint_values, min_size=7, max_size=7),
    s0=st.floats(min_value=1e-3, max_value=10.0),
)
def test_normalisation_hits_both_ends_with_unit_fastest_joint(
    start: list[float], delta: list[float], s0: float
) -> None:
    """For any move: q_d(s0) = start, q_d(sf) = goal, sf − s0 = max_i |Δq_i|, max_i |a_i| = 1
    and a ∝ Δq (every joint moves along the same straight line)."""
    qs = np.array(start)
    dq = np.array(delta[: qs.size])
    qg = qs + dq
    path = LinePath.between(qs, qg, s0=s0)
    span = float(np.max(np.abs(qg - qs)))
    assert path.s0 == s0
    assert path.length == pytest.approx(span, abs=1e-12)
    np.testing.assert_allclose(path(path.s0), qs, atol=1e-12)
    np.testing.assert_allclose(path(path.sf), qg, atol=1e-12)
    np.testing.assert_allclose(path.start, qs, atol=1e-12)
    np.testing.assert_allclose(path.goal, qg, atol=1e-12)
    if span > 0:
        assert np.max(np.abs(path.a)) == pytest.approx(1.0)
        np.testing.assert_allclose(path.a * span, qg - qs, atol=1e-12)
    else:
        np.testing.assert_array_equal(path.a, np.zeros(qs.size))


def _line(n: int = 3) -> LinePath:
    return LinePath.between(np.array([0.2, 0.5, -0.3])[:n], np.array([0.9, 0.1, -0.3])[:n])


def test_path_call_matches_toppra_spline_interpolator_values_and_shapes() -> None:
    """``path(s, order)`` follows toppra's path convention: toppra's SplineInterpolator through
    points of the same line (a cubic spline reproduces a line exactly) gives the same values
    and shapes for orders 0, 1, 2 with scalar s (shape (n,)) and array s (shape (m, n))."""
    ta = pytest.importorskip("toppra")
    path = _line()
    knots = np.linspace(path.s0, path.sf, 5)
    ref = ta.SplineInterpolator(knots, path.a[None, :] * knots[:, None] + path.b[None, :])
    for s in (1.3, np.array([1.0, 1.2, 1.65, path.sf]), np.array([1.4])):
        for order in (0, 1, 2):
            ours = path(s, order)
            theirs = np.asarray(ref(s, order))
            assert ours.shape == theirs.shape, (s, order)
            np.testing.assert_allclose(ours, theirs, atol=1e-10)


def test_path_shapes_and_derivatives_by_finite_differences() -> None:
    """Order 0 is a s + b; order 1 equals the central difference of order 0; order 2 is 0;
    a scalar s gives shape (n,), an array of m values gives (m, n)."""
    path = _line()
    s = np.linspace(path.s0, path.sf, 11)
    h = 1e-6
    assert path(1.2).shape == (3,)
    assert path(s).shape == (11, 3)
    assert path(s, 1).shape == (11, 3)
    assert path(s, 2).shape == (11, 3)
    np.testing.assert_allclose(path(s), np.outer(s, path.a) + path.b, atol=1e-15)
    fd = (path(s + h) - path(s - h)) / (2 * h)
    np.testing.assert_allclose(path(s, 1), fd, atol=1e-8)
    np.testing.assert_allclose(path(1.2, 1), path.a)
    np.testing.assert_array_equal(path(s, 2), np.zeros((11, 3)))


def test_derivatives_are_the_three_orders_bit_for_bit() -> None:
    """path.derivatives(s) (one pass of the path kernel for a blend or a spline) is
    (path(s), path(s, 1), path(s, 2)) byte for byte, for an array of s (at the blend's
    segment ends too) and a scalar, on the line, a blend and a spline; and q′ is the central
    difference of q (the orders are not mixed up)."""
    W = np.array([[0.0, 0.0, 0.0], [0.6, -0.3, 0.2], [0.9, 0.4, -0.1], [1.2, 0.1, 0.5]])
    for path in (_line(), BlendedPath.through(W, 0.1), SplinePath.through(W)):
        s = np.linspace(path.s0, path.sf, 37)
        if isinstance(path, BlendedPath):
            s = np.sort(np.concatenate([s, path.bounds[1:-1]]))
        for x in (s, float(s[5])):
            got = path.derivatives(x)
            for order, value in enumerate(got):
                assert value.shape == np.shape(path(x, order))
                assert value.tobytes() == path(x, order).tobytes()
        h = 1e-6
        inner = s[(s > path.s0 + h) & (s < path.sf - h)]
        fd = (path(inner + h) - path(inner - h)) / (2 * h)
        np.testing.assert_allclose(path.derivatives(inner)[1], fd, atol=1e-4)


def test_path_rejects_unknown_derivative_order() -> None:
    """Only orders 0, 1, 2 exist for a line."""
    with pytest.raises(ValueError, match="order"):
        _line()(1.2, 3)


def test_zero_length_motion_is_a_point() -> None:
    """start == goal: a = 0, sf = s0, length 0, and q_d(s) is the start everywhere."""
    q = np.array([0.3, -1.2, 2.0])
    path = LinePath.between(q, q)
    np.testing.assert_array_equal(path.a, np.zeros(3))
    assert path.sf == path.s0 == 1.0
    assert path.length == 0.0
    np.testing.assert_array_equal(path(path.s0), q)
    np.testing.assert_array_equal(path(np.array([0.5, 1.0, 2.0])), np.tile(q, (3, 1)))


def test_custom_s0_keeps_the_ends() -> None:
    """s0 = 2.5 shifts the parameter but not the motion: q_d(s0) = start, q_d(sf) = goal."""
    qs, qg = np.array([0.0, 1.0]), np.array([-0.5, 1.25])
    path = LinePath.between(qs, qg, s0=2.5)
    assert (path.s0, path.sf) == (2.5, 3.0)
    np.testing.assert_allclose(path(2.5), qs, atol=1e-15)
    np.testing.assert_allclose(path(3.0), qg, atol=1e-15)


@pytest.mark.parametrize("s0", [0.0, -1.0, math.nan, math.inf])
def test_non_positive_or_non_finite_s0_is_rejected(s0: float) -> None:
    """The c̈ bounds of eqs. (31)–(32) divide by s, so s0 ≤ 0 raises SettingsError naming s0."""
    with pytest.raises(SettingsError, match="s0"):
        LinePath.between(np.zeros(2), np.ones(2), s0=s0)


@pytest.mark.parametrize(
    ("start", "goal", "what"),
    [
        ([0.0, 0.0], [1.0, 1.0, 1.0], "goal"),
        ([0.0, math.nan], [1.0, 1.0], "start"),
        ([0.0, 0.0], [1.0, math.inf], "goal"),
    ],
)
def test_bad_configurations_are_rejected(start: list[float], goal: list[float], what: str) -> None:
    """Mismatched lengths and non-finite values raise ConfigurationError naming start/goal."""
    with pytest.raises(ConfigurationError, match=what):
        LinePath.between(np.array(start), np.array(goal))


# ---- the interface -------------------------------------------------------------------------
def test_every_path_is_a_joint_path_with_toppra_shapes() -> None:
    """LinePath, BlendedPath and SplinePath implement JointPath: path(s, order) of shape (n,)
    for a scalar and (m, n) for m values of s, path_interval [s0, sf], start and goal the
    first and last waypoint."""
    W = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [1.5, 1.0, -0.5]])
    paths = [
        LinePath.between(W[0], W[-1]),
        BlendedPath.through(W, 0.05),
        SplinePath.through(W),
    ]
    for p in paths:
        assert isinstance(p, JointPath)
        for order in (0, 1, 2):
            assert p(p.s0 + 0.1, order).shape == (3,)
            assert p(np.linspace(p.s0, p.sf, 5), order).shape == (5, 3)
        np.testing.assert_array_equal(p.path_interval, [p.s0, p.sf])
        np.testing.assert_allclose(p(p.s0), W[0], atol=1e-14)
        np.testing.assert_allclose(p(p.sf), W[-1], atol=1e-14)
        np.testing.assert_array_equal(p.start, W[0])
        np.testing.assert_array_equal(p.goal, W[-1])
        with pytest.raises(ValueError, match="order"):
            p(p.s0, 3)


# ---- the blended path ----------------------------------------------------------------------
def test_right_angle_blend_matches_its_closed_form() -> None:
    """(0, 0) → (1, 0) → (1, 1) at δ = 0.1: α = π/2, ℓ = δ/tan(π/8) = δ(1 + √2), r = ℓ, the
    centre at (1 − ℓ, ℓ), the arc's midpoint at distance δ from the corner, its length r π/2,
    the whole path 2 (1 − ℓ) + r π/2 long."""
    delta = 0.1
    p = BlendedPath.through([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], delta)
    ell = delta * (1.0 + math.sqrt(2.0))
    assert p.radius[1] == pytest.approx(ell, rel=1e-14)
    np.testing.assert_allclose(p.origin[1], [1.0 - ell, ell], rtol=0, atol=1e-15)
    assert p.corner_deviation[0] == pytest.approx(delta, rel=1e-14)
    mid = p(p.corner_s[1])
    assert np.linalg.norm(mid - [1.0, 0.0]) == pytest.approx(delta, rel=1e-12)
    assert p.length == pytest.approx(2.0 * (1.0 - ell) + ell * math.pi / 2, rel=1e-14)
    assert p.curvature_max == pytest.approx(1.0 / ell, rel=1e-14)
    # on the arc q″ = −(q − c)/r²: the centripetal acceleration of unit speed
    s = np.linspace(p.bounds[1], p.bounds[2], 7)[1:-1]
    np.testing.assert_allclose(p(s, 2), -(p(s) - p.origin[1]) / ell**2, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    points=st.lists(
        st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=3, max_size=3),
        min_size=3,
        max_size=6,
    ),
    delta=st.floats(1e-3, 0.5),
)
def test_blend_keeps_each_corner_within_max_deviation_and_is_c1(
    points: list[list[float]], delta: float
) -> None:
    """For any waypoints: the path passes within δ of every corner (the closest of 20001 points
    along it, and the analytic ℓ tan(α/4) ≤ δ); it is C¹ with unit speed |q′| = 1 (arc length)
    except at a reversal, where it stops;
    q′ and q″ are the finite-difference derivatives of q; it stays in the box of the waypoints
    (so inside any joint limits the waypoints are)."""
    W = np.array(points)
    gaps = np.linalg.norm(np.diff(W, axis=0), axis=1)
    if np.any(gaps < 1e-3):
        return  # duplicates are refused (tested below)
    p = BlendedPath.through(W, delta)
    assert np.all(p.corner_deviation <= delta * (1 + 1e-12))
    s = np.linspace(p.s0, p.sf, 20001)
    q = p(s)
    for k in range(1, W.shape[0] - 1):
        closest = float(np.min(np.linalg.norm(q - W[k], axis=1)))
        assert closest <= delta + 0.5 * (s[1] - s[0]) + 1e-12  # |q′| = 1: within half a step
        assert np.linalg.norm(p(p.corner_s[k]) - W[k]) == pytest.approx(
            p.corner_deviation[k - 1], abs=1e-9
        )
    np.testing.assert_allclose(np.linalg.norm(p(s, 1), axis=1), 1.0, atol=1e-12)
    eps = 1e-7
    for b in set(p.bounds[1:-1]) - set(p.rests):  # C¹ across segment ends but rest points
        np.testing.assert_allclose(p(b - eps), p(b + eps), atol=3 * eps)
        # q′ turns at rate |q″| ≤ 1/r: over 2 eps by at most 2 eps / r
        np.testing.assert_allclose(
            p(b - eps, 1), p(b + eps, 1), atol=2 * eps * p.curvature_max * (1 + 1e-6) + 1e-12
        )
    inner = s[1:-1:97]
    h = 1e-6
    fd1 = (p(inner + h) - p(inner - h)) / (2 * h)
    fd2 = (p(inner + h, 1) - p(inner - h, 1)) / (2 * h)
    near_break = np.any(np.abs(inner[:, None] - p.bounds[None, :]) < 2 * h, axis=1)
    kappa = p.curvature_max  # the central differences' error is h²/6 |q‴| = h² κ²/6, h² κ³/6
    ok = ~near_break
    np.testing.assert_allclose(fd1[ok], p(inner, 1)[ok], atol=1e-6 + h * h * kappa**2)
    np.testing.assert_allclose(fd2[ok], p(inner, 2)[ok], atol=1e-4 + h * h * kappa**3)
    assert np.all(q >= W.min(axis=0) - 1e-12) and np.all(q <= W.max(axis=0) + 1e-12)


def test_short_segments_cap_the_blend_at_half_their_length() -> None:
    """ℓ ≤ half of each neighbouring segment: a 0.2-long leg at a right angle gives ℓ = 0.1,
    a deviation ℓ tan(π/8) < δ, and the blends of neighbouring corners do not overlap."""
    W = [[0.0, 0.0], [0.2, 0.0], [0.2, 0.2], [0.0, 0.2]]
    p = BlendedPath.through(W, 1.0)
    np.testing.assert_allclose(p.corner_deviation, 0.1 * math.tan(math.pi / 8), rtol=1e-14)
    assert np.all(np.diff(p.bounds) > 0)


def test_zero_deviation_stops_at_the_waypoint() -> None:
    """max_deviation = 0 at a corner: the path goes through the waypoint, which is a rest point
    between two C¹ pieces; each piece has its own one-sided direction there. A per-corner
    deviation blends the others."""
    W = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    p = BlendedPath.through(W, [0.0, 0.1])
    assert len(p.rests) == 1
    np.testing.assert_allclose(p(p.rests[0]), W[1], atol=1e-15)
    first, second = p.pieces()
    assert first.sf == second.s0 == p.rests[0]
    np.testing.assert_allclose(first(first.sf, 1), [1.0, 0.0])  # arriving along +x
    np.testing.assert_allclose(second(second.s0, 1), [0.0, 1.0])  # leaving along +y
    assert p.corner_deviation[0] == 0.0 and p.corner_deviation[1] == pytest.approx(0.1)
    assert [c["stop"] for c in p.summary()["corners"]] == [True, False]


def test_reversal_stops_there_with_a_note_and_a_straight_corner_needs_nothing() -> None:
    """A 180° turn has no blend: the path stops at that waypoint and says so in ``notes``. A
    straight corner (collinear waypoints) is neither blended nor a stop."""
    p = BlendedPath.through([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]], 0.1)
    assert p.rests == (2.0,)
    assert len(p.notes) == 1 and "waypoint 2" in p.notes[0] and "180" in p.notes[0]
    assert p.length == pytest.approx(1.5)
    straight = BlendedPath.through([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], 0.1)
    assert straight.rests == () and np.all(np.isinf(straight.radius))
    assert straight.length == pytest.approx(2.0 * math.sqrt(2.0))


def test_two_waypoints_give_the_straight_line_by_arc_length() -> None:
    """With no corner the blended path is the straight segment parameterised by its Euclidean
    length: q(s) = q0 + (s − s0) (q1 − q0)/|q1 − q0|, the LinePath's q at the same point."""
    q0, q1 = np.array([0.1, -0.3, 0.7]), np.array([1.2, 0.4, -0.2])
    p = BlendedPath.through([q0, q1], 0.1)
    line = LinePath.between(q0, q1)
    L = float(np.linalg.norm(q1 - q0))
    assert p.length == pytest.approx(L, rel=1e-15)
    u = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(p(p.s0 + u * L), line(line.s0 + u * line.length), atol=1e-14)


# ---- the spline ----------------------------------------------------------------------------
def test_spline_interpolates_its_waypoints_and_is_c2() -> None:
    """q_d(s_k) = q_k at the chord-length knots; q_d′ and q_d″ are continuous across them; three
    equally spaced collinear waypoints give the straight line at unit speed."""
    W = np.array([[0.0, 0.0, 0.0], [0.5, 1.0, -0.3], [1.5, 0.8, 0.2], [2.0, -0.2, 0.4]])
    p = SplinePath.through(W)
    np.testing.assert_allclose(p(p.knots), W, atol=1e-14)
    chords = np.linalg.norm(np.diff(W, axis=0), axis=1)
    np.testing.assert_allclose(np.diff(p.knots), chords, rtol=1e-15)
    eps = 1e-9
    for k in p.knots[1:-1]:
        np.testing.assert_allclose(p(k - eps, 1), p(k + eps, 1), atol=1e-7)
        np.testing.assert_allclose(p(k - eps, 2), p(k + eps, 2), atol=1e-6)
    line = SplinePath.through([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]])
    s = np.linspace(line.s0, line.sf, 9)
    np.testing.assert_allclose(line(s, 1), np.full((9, 2), 1 / math.sqrt(2)), atol=1e-12)
    np.testing.assert_allclose(line(s, 2), 0.0, atol=1e-12)


def test_spline_leaving_the_joint_limits_is_refused_with_joint_and_amount() -> None:
    """A spline that overshoots its upper limit between waypoints is refused naming the joint,
    the waypoints and the amount, which is the overshoot a dense scan of the spline finds."""
    W = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.5]])
    free = SplinePath.through(W)
    q = free(np.linspace(free.s0, free.sf, 200001))
    overshoot = float(np.max(q[:, 1]) - 1.5)
    assert overshoot > 0.01
    with pytest.raises(ConfigurationError) as info:
        SplinePath.through(W, lower=[-1.0, -1.0], upper=[2.0, 1.5], joint_names=("a", "b"))
    assert info.value.joint == "b"
    assert "between waypoints 3 and 4" in str(info.value)
    assert info.value.value == pytest.approx(1.5 + overshoot, abs=1e-6)
    amount = float(str(info.value).split("goes ")[1].split(" ")[0])
    assert amount == pytest.approx(overshoot, rel=1e-3)
    # inside wider limits it is accepted
    SplinePath.through(W, lower=[-1.0, -1.0], upper=[2.0, 1.6])


# ---- bad waypoints -------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["blend", "spline"])
def test_bad_waypoints_are_refused_with_one_line(kind: str) -> None:
    """Fewer than two waypoints, consecutive duplicates (refused, not dropped), a value outside
    the joint limits (the waypoint, 1 = the start, and the joint named), a non-finite value,
    a wrong shape: ConfigurationError with a one-line message."""
    make = BlendedPath.through if kind == "blend" else SplinePath.through
    args = (0.1,) if kind == "blend" else ()
    limits = {"lower": [-1.0, -1.0], "upper": [1.0, 1.0], "joint_names": ("shoulder", "elbow")}
    cases = [
        ([[0.0, 0.0]], "at least two"),
        ([[0.0, 0.0], [0.5, 0.5], [0.5, 0.5], [1.0, 0.0]], "waypoints 2 and 3"),
        ([[0.0, 0.0], [0.5, 1.5], [1.0, 0.0]], "waypoint 2 joint 'elbow'"),
        ([[0.0, 0.0], [math.nan, 0.5], [1.0, 0.0]], "waypoint 2 joint 'shoulder'"),
        ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], "expected 2 values"),
        ([0.0, 1.0], "shape"),
    ]
    for W, match in cases:
        with pytest.raises(ConfigurationError, match=match) as info:
            make(W, *args, **limits)
        assert "\n" not in str(info.value)


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, [0.1, -1.0], [0.1, 0.1, 0.1]])
def test_bad_max_deviation_is_refused(bad) -> None:
    """A negative or non-finite deviation (naming the corner and its waypoint), or one value
    per corner of the wrong count, is a SettingsError."""
    W = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]]
    with pytest.raises(SettingsError, match="max_deviation"):
        BlendedPath.through(W, bad)


def test_paths_come_from_the_public_face_without_heavy_imports() -> None:
    """``from timescale import BlendedPath, SplinePath, JointPath``: a blended path is built
    without loading Pinocchio, SciPy or Numba (a fresh interpreter); evaluating it loads the
    compiled path kernel (Numba, which itself imports SciPy) but never Pinocchio; the spline
    needs SciPy to be built."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from timescale import BlendedPath, JointPath, SplinePath\n"
        "p = BlendedPath.through([[0, 0], [1, 0], [1, 1]], 0.1)\n"
        "print('pinocchio' in sys.modules, 'scipy' in sys.modules, 'numba' in sys.modules)\n"
        "assert isinstance(p, JointPath) and p(1.5).shape == (2,)\n"
        "print('pinocchio' in sys.modules)\n"
        "SplinePath.through([[0, 0], [1, 0], [1, 1]])\n"
        "print('pinocchio' in sys.modules, 'scipy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"] * 4 + ["False", "True"]


def test_speed_bound_is_the_largest_joint_speed_between_two_points() -> None:
    """``speed_bound(lo, hi)`` is max |q_i′| over [lo, hi] for every path family, checked
    against a dense scan of q′ (20001 points per interval): never below it (to rounding) and,
    being exact, not above it by more than the scan can miss between two of its points (κ Δs
    where an arc meets a segment or another arc and |q_i′| peaks there, κ the curvature, Δs
    the scan's step; 1e-6 on the spline), where the end values alone are up to 1e-1 low; on
    the line it is |a|. ``derivative_bounds`` gives no more than the least |q_i′| and no less
    than the largest |q_i″| of a scan. ``interval_bounds``, the velocity cap's one call, is
    the two at once, the same arrays. The intervals are random, some inside one arc or spline
    piece, some across several."""
    rng = np.random.default_rng(3)
    W = np.array([[0.0, 0.0, 0.0], [0.5, 1.0, -0.3], [1.5, 0.8, 0.2], [2.0, -0.2, 0.4]])
    paths = {
        "line": LinePath.between(W[0], W[-1]),
        "blend": BlendedPath.through(W, 0.3),
        "spline": SplinePath.through(W),
    }
    for name, p in paths.items():
        a = p.s0 + p.length * rng.random(40)
        width = p.length * np.where(rng.random(40) < 0.5, 0.02, 0.5) * rng.random(40)
        lo, hi = a, np.minimum(a + width, p.sf)
        bound = p.speed_bound(lo, hi)
        assert bound.shape == (40, 3)
        both, derivatives = p.interval_bounds(lo, hi)
        assert np.array_equal(both, bound)
        assert derivatives is not None
        for x, y in zip(derivatives, p.derivative_bounds(lo, hi), strict=True):
            assert np.array_equal(x, y)
        for j in range(40):
            scan = np.abs(p(np.linspace(lo[j], hi[j], 20001), 1)).max(axis=0)
            kappa = p.curvature_max if isinstance(p, BlendedPath) else 0.0
            miss = kappa * (hi[j] - lo[j]) / 20000 + 1e-6
            assert np.all(bound[j] >= scan - 1e-15), (name, j)
            assert np.all(bound[j] <= scan + miss), (name, j)
            low, d2, _ = p.derivative_bounds(lo[j : j + 1], hi[j : j + 1])
            fine = np.linspace(lo[j], hi[j], 2001)
            assert np.all(low[0] <= np.abs(p(fine, 1)).min(axis=0) + 1e-15), (name, j)
            assert np.all(d2[0] >= np.abs(p(fine, 2)).max(axis=0) - 1e-12), (name, j)
        ends = np.maximum(np.abs(p(lo, 1)), np.abs(p(hi, 1)))
        gap = float(np.max(bound - ends))
        assert gap > 1e-2 if name != "line" else gap == 0.0, (name, gap)
    line = paths["line"]
    assert np.array_equal(line.speed_bound(lo, hi), np.abs(np.broadcast_to(line.a, (40, 3))))
