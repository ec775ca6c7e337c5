"""The path acceleration's interval within the coupled arm bound's acceleration box
(:func:`timescale.control.kernels.arm_path_interval`, Dahl–Nielsen's σ̈ and time scaling's c̈
along a path), against the box itself: q̈ = M̂⁻¹ (k x + B − ĥ) evaluated with NumPy's own
solver at the returned ends and just past them. Where the box's interval meets the torque
interval the rule returns their intersection; where it does not, the torque interval's end
nearest to it; and it is continuous: a sweep of the torque interval across the box moves the
returned ends by no more than the sweep's step (clip is 1-Lipschitz)."""

from __future__ import annotations

import numpy as np
import pytest

from timescale.control import kernels as K

N = 4


def _arm(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PJ with an SPD M̂ in its last n rows, an acceleration box (ALO, AHI) and ĥ (HF);
    k, B of a command τ = k x + B whose q̈ = M̂⁻¹ (τ − ĥ) = g x + r has every g_i ≠ 0."""
    rng = np.random.default_rng(seed)
    L = rng.normal(size=(N, N))
    M = L @ L.T + N * np.eye(N)
    PJ = np.zeros((K.J_ROWS + 3 * N, N))
    PJ[-N:] = M
    PJ[K.J_MON] = 1.0
    PJ[K.J_ALO] = -rng.uniform(1.0, 3.0, N)
    PJ[K.J_AHI] = rng.uniform(1.0, 3.0, N)
    PJ[K.J_HF] = rng.normal(size=N)
    g = rng.choice([-1.0, 1.0], N) * rng.uniform(0.5, 2.0, N)
    r = rng.uniform(-0.3, 0.3, N)
    return PJ, M @ g, M @ r + PJ[K.J_HF]


def _qdd(PJ: np.ndarray, k: np.ndarray, B: np.ndarray, x: float) -> np.ndarray:
    return np.linalg.solve(PJ[-N:], k * x + B - PJ[K.J_HF])


def _in_box(PJ: np.ndarray, qdd: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.all(qdd >= PJ[K.J_ALO] - tol) and np.all(qdd <= PJ[K.J_AHI] + tol))


@pytest.mark.parametrize("seed", range(5))
def test_where_the_box_meets_the_torque_interval_the_rule_is_their_intersection(
    seed: int,
) -> None:
    """With [lo, hi] overlapping the box's interval (one end inside it, or it inside [lo, hi]),
    the returned [x, z] ⊂ [lo, hi] has q̈ in the box at both ends (to 1e-9), and 1e-6 past an
    end that is not lo or hi the box is left: the intersection, no wider and no narrower."""
    PJ, k, B = _arm(seed)
    x_all, z_all = K.arm_path_interval(PJ, k, B, -1e9, 1e9)  # the box's own interval
    assert -1e9 < x_all < z_all < 1e9
    w = z_all - x_all
    for lo, hi in (
        (x_all - w, x_all + 0.5 * w),
        (x_all + 0.3 * w, z_all + w),
        (x_all - w, z_all + w),
        (x_all + 0.2 * w, z_all - 0.2 * w),
    ):
        x, z = K.arm_path_interval(PJ, k, B, lo, hi)
        assert lo <= x <= z <= hi
        assert x == max(lo, x_all) and z == min(hi, z_all)
        for end, step in ((x, -1e-6), (z, 1e-6)):
            assert _in_box(PJ, _qdd(PJ, k, B, end))
            if end not in (lo, hi):
                assert not _in_box(PJ, _qdd(PJ, k, B, end + step), tol=0.0)


@pytest.mark.parametrize("seed", range(5))
def test_a_sweep_of_the_torque_interval_across_the_box_moves_the_interval_continuously(
    seed: int,
) -> None:
    """[lo, hi] = [l0 + d, l0 + d + w] swept in steps δ from wholly below the box's interval
    to wholly above it: each returned end moves by at most δ (1 + 1e-9) per step (the
    rule's Lipschitz constant is 1), the ends are the torque interval's nearest end while the
    two miss each other ((hi, hi) below the box, (lo, lo) above it), and the interval is never
    empty. The rule it replaced returned (lo, hi) unchanged once they missed: a jump of w."""
    PJ, k, B = _arm(seed)
    a, b = K.arm_path_interval(PJ, k, B, -1e9, 1e9)
    width = 0.4 * (b - a)
    step = 1e-3 * (b - a)
    sweep = np.arange(a - 2.0 * width, b + width, step)
    prev = None
    for lo in sweep:
        hi = lo + width
        x, z = K.arm_path_interval(PJ, k, B, lo, hi)
        assert lo <= x <= z <= hi
        if hi < a:
            assert x == z == hi
        if lo > b:
            assert x == z == lo
        if prev is not None:
            assert abs(x - prev[0]) <= step * (1 + 1e-9) + 1e-12
            assert abs(z - prev[1]) <= step * (1 + 1e-9) + 1e-12
        prev = (x, z)


def test_a_box_that_admits_no_acceleration_gives_its_least_violation_point_continuously() -> None:
    """Two joints that ask opposite x (the box's own interval empty, a > b): as one joint's
    box end closes past the other's, the returned ends move continuously (at most the change
    of the box's ends) into the single point m that leaves the box least in the larger
    violation, where both joints' excess over their box is equal (to 1e-9)."""
    PJ, k, B = _arm(0)
    PJ[K.J_HF] = 0.0
    M = PJ[-N:]
    g = np.array([1.0, 1.0, 0.0, 0.0])  # q̈_0 = x, q̈_1 = x (+ r), joints 2, 3 at r
    r = np.array([0.0, 0.0, 0.1, -0.1])
    k, B = M @ g, M @ r
    PJ[K.J_ALO] = [-2.0, 0.5, -1.0, -1.0]  # joint 1 asks x ≥ 0.5
    lo, hi = -5.0, 5.0
    prev = None
    for ahi0 in np.linspace(2.0, -1.0, 3001):  # joint 0 asks x ≤ ahi0: empty below 0.5
        PJ[K.J_AHI] = [ahi0, 3.0, 1.0, 1.0]
        x, z = K.arm_path_interval(PJ, k, B, lo, hi)
        if ahi0 >= 0.5:
            assert (x, z) == pytest.approx((0.5, ahi0), abs=1e-12)
        else:
            assert x == z
            assert abs((x - ahi0) - (0.5 - x)) <= 1e-9  # equal excess on both joints
        if prev is not None:
            assert abs(x - prev[0]) <= 1e-3 * (1 + 1e-9) and abs(z - prev[1]) <= 1e-3 * (1 + 1e-9)
        prev = (x, z)
