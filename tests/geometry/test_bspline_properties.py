"""B-spline properties (method.md §1) as hypothesis properties of BSplinePath."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from pathfollow.geometry.bspline import BSplinePath

coord = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@st.composite
def paths(draw, min_degree=1, max_degree=5):
    degree = draw(st.integers(min_degree, max_degree))
    dim = draw(st.sampled_from([2, 3]))
    n = draw(st.integers(degree + 1, degree + 6))
    pts = np.array(
        draw(st.lists(st.lists(coord, min_size=dim, max_size=dim), min_size=n, max_size=n))
    )
    a = draw(st.floats(-5.0, 5.0))
    b = a + draw(st.floats(0.5, 10.0))
    n_inner = n - degree - 1
    # interior knots on a grid of 20 cells: repeats (multiplicity <= degree) happen naturally
    cells = sorted(draw(st.lists(st.integers(1, 19), min_size=n_inner, max_size=n_inner)))
    counts = {c: cells.count(c) for c in cells}
    if any(m > degree for m in counts.values()):
        cells = list(range(1, n_inner + 1))  # falls back to simple knots
    inner = [a + (b - a) * c / 20 for c in cells]
    knots = np.concatenate([np.full(degree + 1, a), inner, np.full(degree + 1, b)])
    return BSplinePath.from_control_points(pts, degree, knots=knots)


def _params(path, fractions):
    a, b = path.domain
    return a + (b - a) * np.asarray(fractions)


fractions = st.lists(st.floats(0.0, 1.0), min_size=1, max_size=8)


@settings(max_examples=80, deadline=None)
@given(path=paths(), c=st.lists(coord, min_size=3, max_size=3), f=fractions)
def test_partition_of_unity(path, c, f):
    # sum_i N_i(u) = 1  <=>  equal control points give a constant curve.
    point = np.array(c[: path.dim])
    const = BSplinePath.from_control_points(
        np.tile(point, (len(path.control_points), 1)), path.degree, knots=path.knots
    )
    u = _params(path, f)
    for side in ("left", "right"):
        np.testing.assert_allclose(
            const.evaluate(u, side=side),
            np.broadcast_to(point, (u.size, path.dim)),
            rtol=0,
            atol=1e-12 * max(1.0, np.abs(point).max()),
        )
        # rounding in the nu-th derivative grows like (k / shortest span)^nu
        spans = np.diff(path.breaks)
        for nu in range(1, path.degree + 1):
            tol = 1e-12 * max(1.0, np.abs(point).max()) * (path.degree / spans.min()) ** nu
            np.testing.assert_allclose(const.evaluate(u, nu, side=side), 0.0, rtol=0, atol=tol)


@settings(max_examples=80, deadline=None)
@given(path=paths(), seed=st.integers(0, 2**32 - 1), f=fractions)
def test_affine_invariance(path, seed, f):
    rng = np.random.default_rng(seed)
    A = rng.uniform(-2, 2, (path.dim, path.dim))
    t = rng.uniform(-5, 5, path.dim)
    moved = BSplinePath.from_control_points(
        path.control_points @ A.T + t, path.degree, knots=path.knots
    )
    u = _params(path, f)
    expected = path.evaluate(u) @ A.T + t
    scale = max(
        1.0, np.abs(expected).max(), np.abs(path.control_points).max() * np.abs(A).sum(axis=1).max()
    )
    np.testing.assert_allclose(moved.evaluate(u), expected, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(moved(u), expected, rtol=0, atol=1e-12 * scale)


@settings(max_examples=80, deadline=None)
@given(path=paths())
def test_end_points_are_interpolated(path):
    a, b = path.domain
    P = path.control_points
    tol = 1e-12 * max(1.0, np.abs(P).max())
    np.testing.assert_allclose(path.evaluate(a), P[0], rtol=0, atol=tol)
    np.testing.assert_allclose(path.evaluate(b, side="left"), P[-1], rtol=0, atol=tol)
    np.testing.assert_allclose(path.evaluate(b), P[-1], rtol=0, atol=tol)
    np.testing.assert_allclose(path(np.array([a, b])), P[[0, -1]], rtol=0, atol=tol)


def _in_hull(point, vertices, tol):
    """Is ``point`` a convex combination of ``vertices`` (to ``tol``)? An LP feasibility test."""
    m = len(vertices)
    # minimise the total slack s in |V^T w - p| <= s, w >= 0, sum w = 1
    n_dim = len(point)
    c = np.zeros(m + 1)
    c[-1] = 1.0
    A_ub = np.block([[vertices.T, -np.ones((n_dim, 1))], [-vertices.T, -np.ones((n_dim, 1))]])
    b_ub = np.concatenate([point, -point])
    A_eq = np.concatenate([np.ones(m), [0.0]])[None, :]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=[(0, None)] * (m + 1))
    return res.status == 0 and res.fun <= tol


@settings(max_examples=50, deadline=None)
@given(path=paths(), f=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4))
def test_strong_convex_hull(path, f):
    # On the span t_j <= u < t_{j+1}, r(u) lies in the hull of P_{j-k}..P_j only.
    k = path.degree
    t = path.knots
    P = path.control_points
    tol = 1e-9 * max(1.0, np.abs(P).max())
    for u in _params(path, f):
        j = min(int(np.searchsorted(t, u, side="right")) - 1, len(P) - 1)
        assert _in_hull(path.evaluate(u), P[j - k : j + 1], tol)


def test_hull_check_can_fail():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert _in_hull(np.array([0.5, 0.5]), square, 1e-12)
    assert not _in_hull(np.array([1.2, 0.5]), square, 1e-12)
