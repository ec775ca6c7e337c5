"""Tests of the straight joint path q_d(s) = a s + b of eq. (5) (timescale.plan.path): the NOTES.md
normalisation (exact on the paper's example), the toppra-style ``path(s, order)`` call checked
against toppra's own spline interpolator, zero-length motions and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from timescale.exceptions import ConfigurationError, SettingsError
from timescale.plan.path import LinePath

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
