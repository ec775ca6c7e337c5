"""timescale.plan.path_kernel: the packed path and its compiled evaluation, against independent
references: the line's a s + b (bit for bit), the circular blend's closed form and its
geometric invariants, scipy's CubicSpline (the spline's own coefficients' polynomial), and the
same kernel run as plain Python (TIMESCALE_NUMBA=0)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from timescale.plan import path_kernel as pk
from timescale.plan.path import BlendedPath, LinePath, SplinePath

WAYPOINTS = np.array(
    [[0.0, 0.0, 0.0], [0.6, -0.2, 0.3], [0.9, 0.5, 0.1], [0.4, 0.9, -0.4], [1.2, 1.0, 0.2]]
)


def _points(P: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = int(P[pk.H_N])
    q, dq, ddq = (np.empty((s.size, n)) for _ in range(3))
    for j, x in enumerate(s):
        pk.path_point(P, float(x), q[j], dq[j], ddq[j])
    return q, dq, ddq


def test_line_kernel_is_the_lines_arithmetic_bit_for_bit() -> None:
    """LINE: q = s a + b, q′ = a, q″ = 0, the same bits as LinePath (eq. (5))."""
    path = LinePath.between(np.array([0.1, -0.3, 2.0]), np.array([0.7, 0.3 + 1e-9, -1.0]))
    s = np.linspace(path.s0 - 0.1, path.sf + 0.1, 101)
    q, dq, ddq = _points(path.packed(), s)
    assert np.array_equal(q, np.multiply.outer(s, path.a) + path.b)
    assert np.array_equal(dq, np.broadcast_to(path.a, q.shape))
    assert np.array_equal(ddq, np.zeros_like(q))


def _blend_reference(path: BlendedPath, s: np.ndarray, order: int) -> np.ndarray:
    """The blend's closed form, segment by segment in NumPy (searchsorted for the segment)."""
    out = np.empty((s.size, path.n))
    for j, x in enumerate(s):
        k = int(np.clip(np.searchsorted(path.bounds, x, "right") - 1, path.first, path.last - 1))
        sig, r = x - path.bounds[k], path.radius[k]
        C, X, Y = path.origin[k], path.ux[k], path.uy[k]
        if np.isinf(r):
            out[j] = (C + Y * sig, Y, 0 * Y)[order]
        else:
            th = sig / r
            u = X * np.cos(th) + Y * np.sin(th)
            out[j] = (C + r * u, -X * np.sin(th) + Y * np.cos(th), -u / r)[order]
    return out


@pytest.mark.parametrize("deviation", [0.05, 0.3, [0.1, 0.0, 0.2]])
def test_blend_kernel_is_the_circular_blend(deviation: object) -> None:
    """ARCS: equal to the blend's closed form to 1e-12; on each arc |q − c| = r, |q′| = 1,
    q″ ⊥ q′ and |q″| = 1/r; C¹ across every segment end; and a second-order Taylor step
    q(s + h) − q(s) − h q′ − h²/2 q″ is O(h³) (the three orders belong together)."""
    path = BlendedPath.through(WAYPOINTS, max_deviation=deviation)
    s = np.linspace(path.s0, path.sf, 997)
    for order in (0, 1, 2):
        assert np.max(np.abs(path(s, order) - _blend_reference(path, s, order))) < 1e-12
    q, dq, ddq = _points(path.packed(), s)
    assert np.max(np.abs(q - path(s))) == 0.0  # path(s) is this kernel
    for k in np.flatnonzero(np.isfinite(path.radius)):
        inside = s[(s > path.bounds[k]) & (s < path.bounds[k + 1])]
        qa, da, dda = _points(path.packed(), inside)
        r = path.radius[k]
        assert np.allclose(np.linalg.norm(qa - path.origin[k], axis=1), r, atol=1e-12)
        assert np.allclose(np.linalg.norm(da, axis=1), 1.0, atol=1e-12)
        assert np.allclose(np.sum(da * dda, axis=1), 0.0, atol=1e-12 / r)
        assert np.allclose(np.linalg.norm(dda, axis=1), 1.0 / r, rtol=1e-12)
    rests = set(path.rests)
    for b in path.bounds[1:-1]:
        if b in rests:
            continue
        ql, dl, _ = _points(path.packed(), np.array([np.nextafter(b, -np.inf)]))
        qr, dr, _ = _points(path.packed(), np.array([b]))
        assert np.max(np.abs(ql - qr)) < 1e-12 and np.max(np.abs(dl - dr)) < 1e-9
    x = 0.5 * (path.s0 + path.sf)
    errs = []
    for h in (1e-2, 5e-3):
        q0, d0, dd0 = (path(x, o) for o in (0, 1, 2))
        errs.append(np.max(np.abs(path(x + h) - q0 - h * d0 - 0.5 * h * h * dd0)))
    assert errs[1] <= errs[0] / 6 + 1e-15  # ≈ 1/8 for an O(h³) remainder


def test_blend_pieces_evaluate_their_own_segments() -> None:
    """A piece (between rest points) packs first/last: beyond its ends it extrapolates its own
    end segments, not the neighbour's (the one-sided derivatives at a rest point)."""
    path = BlendedPath.through(WAYPOINTS, max_deviation=[0.1, 0.0, 0.2])
    first, second = path.pieces()
    rest = path.rests[0]
    assert first.sf == rest == second.s0
    y_in = (WAYPOINTS[2] - WAYPOINTS[1]) / np.linalg.norm(WAYPOINTS[2] - WAYPOINTS[1])
    y_out = (WAYPOINTS[3] - WAYPOINTS[2]) / np.linalg.norm(WAYPOINTS[3] - WAYPOINTS[2])
    assert np.allclose(first(rest, 1), y_in, atol=1e-14)
    assert np.allclose(second(rest, 1), y_out, atol=1e-14)
    assert np.allclose(first(rest), WAYPOINTS[2], atol=1e-14)


@pytest.mark.parametrize("bc_type", ["not-a-knot", "natural"])
def test_spline_kernel_is_scipys_cubic_spline(bc_type: str) -> None:
    """CUBIC: the kernel's Horner evaluation equals scipy's CubicSpline (built independently
    on the same knots) to 1e-12 for orders 0, 1, 2, at the knots and between, and passes the
    waypoints."""
    path = SplinePath.through(WAYPOINTS, bc_type=bc_type)
    ref = CubicSpline(path.knots, WAYPOINTS, axis=0, bc_type=bc_type)
    s = np.concatenate([np.linspace(path.s0, path.sf, 1001), path.knots])
    for order in (0, 1, 2):
        scale = 1.0 + np.max(np.abs(ref(s, order)))
        assert np.max(np.abs(path(s, order) - ref(s, order))) < 1e-12 * scale
    assert np.max(np.abs(path(path.knots) - WAYPOINTS)) < 1e-12
    assert path(path.s0).shape == (3,) and path(s).shape == (s.size, 3)


def test_kernel_as_plain_python_gives_the_same_numbers() -> None:
    """TIMESCALE_NUMBA=0 runs the same kernel as Python: the same values (to 1e-15) as the
    compiled one, for a blend and a spline."""
    code = (
        "import numpy as np\n"
        "from timescale.plan.path import BlendedPath, SplinePath\n"
        f"W = np.array({WAYPOINTS.tolist()})\n"
        "for p in (BlendedPath.through(W, 0.2), SplinePath.through(W)):\n"
        "    s = np.linspace(p.s0, p.sf, 41)\n"
        "    print(' '.join(repr(float(x)) for o in (0, 1, 2) for x in p(s, o).ravel()))\n"
    )

    def run(flag: str) -> np.ndarray:
        env = {**__import__("os").environ, "TIMESCALE_NUMBA": flag}
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
        )
        return np.array([float(x) for x in out.stdout.split()])

    compiled, python = run("1"), run("0")
    assert compiled.size == python.size == 2 * 3 * 41 * 3
    assert np.max(np.abs(compiled - python)) < 1e-15 * (1 + np.max(np.abs(compiled)))


def test_pack_refuses_a_block_of_the_wrong_size() -> None:
    """pack: blocks that do not fit the kind and the bounds are refused."""
    with pytest.raises(ValueError, match="segment blocks"):
        pk.pack(pk.ARCS, [1.0, 2.0, 3.0], np.zeros((1, 7)))
    with pytest.raises(ValueError, match="does not fit"):
        pk.pack(pk.ARCS, [1.0, 2.0], np.zeros((1, 6)))


def test_closest_point_is_the_geometric_distance() -> None:
    """JointPath.closest (the summary's max_path_deviation): a point moved by d along a
    normal of the path, off a straight segment or radially off an arc (d < r), is at distance
    d from the path with s* its foot; a point beyond the end is at its distance from the
    end; on the line the distance to the segment in closed form; on the spline never above the
    least over 200001 path points (brute force) and below it by no more than that sampling's
    own error, h²/(2 d) for spacing h |q′|."""
    rng = np.random.default_rng(3)
    blend = BlendedPath.through(WAYPOINTS, max_deviation=0.2)
    feet, points, want = [], [], []
    for k in range(blend.radius.size):
        a, b = blend.bounds[k], blend.bounds[k + 1]
        s = a + (b - a) * rng.uniform(0.1, 0.9)
        q, d1, d2 = blend(s), blend(s, 1), blend(s, 2)
        r = blend.radius[k]
        if np.isfinite(r):
            normal = -d2 / np.linalg.norm(d2)  # outward, away from the centre
            d = 0.3 * r
        else:
            normal = rng.normal(size=3)
            normal -= normal.dot(d1) * d1
            normal /= np.linalg.norm(normal)
            d = 0.01
        feet.append(s)
        points.append(q + d * normal)
        want.append(d)
    s_star, dist = blend.closest(np.array(points))
    assert np.max(np.abs(dist - np.array(want))) < 1e-12
    assert np.max(np.abs(s_star - np.array(feet))) < 1e-9
    beyond = WAYPOINTS[-1] + 0.3 * (WAYPOINTS[-1] - WAYPOINTS[-2]) / np.linalg.norm(
        WAYPOINTS[-1] - WAYPOINTS[-2]
    )
    s_end, d_end = blend.closest(beyond)
    assert s_end[0] == blend.sf and abs(d_end[0] - 0.3) < 1e-12

    line = LinePath.between(WAYPOINTS[0], WAYPOINTS[1])
    Q = rng.normal(scale=0.5, size=(50, 3)) + 0.5 * (WAYPOINTS[0] + WAYPOINTS[1])
    u = WAYPOINTS[1] - WAYPOINTS[0]
    lam = np.clip((Q - WAYPOINTS[0]) @ u / u.dot(u), 0.0, 1.0)
    exact = np.linalg.norm(Q - (WAYPOINTS[0] + lam[:, None] * u), axis=1)
    assert np.max(np.abs(line.closest(Q)[1] - exact)) < 1e-12

    spline = SplinePath.through(WAYPOINTS)
    Q = spline(np.linspace(spline.s0, spline.sf, 40)) + rng.normal(scale=0.02, size=(40, 3))
    ss = np.linspace(spline.s0, spline.sf, 200001)
    dense = spline(ss)
    brute = np.min(np.linalg.norm(Q[:, None, :] - dense[None, :, :], axis=2), axis=1)
    h = (ss[1] - ss[0]) * np.max(np.linalg.norm(spline(ss, 1), axis=1))
    got = spline.closest(Q)[1]
    assert np.all(got <= brute + 1e-12)
    assert np.all(brute - got <= h * h / (2.0 * brute))
