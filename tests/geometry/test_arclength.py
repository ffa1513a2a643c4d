"""Arc length s(u) (eq. 1), its inverse and the parametric speed."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from _paths import paper_path, random_path
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.interpolate import PPoly

from pathfollow.errors import InputError
from pathfollow.geometry.arclength import ArcLength, arc_length, parametric_speed
from pathfollow.geometry.bspline import BSplinePath


def _sqrt_quadratic_integral(A, B, C, x0, x1):
    """Closed form of int_x0^x1 sqrt(A x^2 + B x + C) dx for A > 0 (a parabola's length)."""

    def F(x):
        q = A * x * x + B * x + C
        sq = np.sqrt(q)
        disc = 4 * A * C - B * B
        return (2 * A * x + B) * sq / (4 * A) + disc / (8 * A**1.5) * np.log(
            2 * np.sqrt(A) * sq + 2 * A * x + B
        )

    return F(x1) - F(x0)


def test_degree_one_is_the_polyline():
    pts = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 12], [0, 0, 12.0]])
    path = BSplinePath.from_control_points(pts, 1, (0.0, 3.0))
    arc = ArcLength(path)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)  # 5, 12, 5
    assert arc.length == pytest.approx(22.0, rel=1e-15)
    np.testing.assert_allclose(
        arc(np.array([0, 1, 2, 3.0])), np.concatenate([[0], np.cumsum(seg)]), rtol=1e-15
    )
    np.testing.assert_allclose(arc(np.array([0.5, 1.25])), [2.5, 8.0], rtol=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_quadratic_spline_against_the_parabola_closed_form(seed):
    rng = np.random.default_rng(seed)
    path = random_path(rng, 2, dim=int(rng.integers(2, 4)), extra=4)
    # per-coordinate piecewise polynomials from scipy, independent of our power basis
    pps = [PPoly.from_spline((path.knots, path.control_points[:, d], 2)) for d in range(path.dim)]
    x = pps[0].x
    total = 0.0
    for j in range(len(x) - 1):
        if x[j + 1] <= x[j]:
            continue
        c2 = np.array([pp.c[0, j] for pp in pps])  # r = c2 (x-x_j)^2 + c1 (x-x_j) + c0
        c1 = np.array([pp.c[1, j] for pp in pps])
        # |r'|^2 = 4|c2|^2 t^2 + 4 c2.c1 t + |c1|^2 with t = x - x_j
        total += _sqrt_quadratic_integral(4 * c2 @ c2, 4 * c2 @ c1, c1 @ c1, 0.0, x[j + 1] - x[j])
    assert ArcLength(path).length == pytest.approx(total, rel=1e-12)


@pytest.mark.parametrize("degree", [3, 4])
def test_paper_path_against_adaptive_quadrature(degree):
    path = paper_path(degree)
    arc = ArcLength(path)
    br = path.breaks
    pieces = [
        quad(lambda x: float(parametric_speed(path, x)), lo, hi, epsabs=0, epsrel=2e-14, limit=200)[
            0
        ]
        for lo, hi in itertools.pairwise(br)
    ]
    np.testing.assert_allclose(arc(br), np.concatenate([[0], np.cumsum(pieces)]), rtol=1e-12)
    u = 13.37
    j = int(np.searchsorted(br, u)) - 1  # the span holding u
    ref = (
        sum(pieces[:j])
        + quad(lambda x: float(parametric_speed(path, x)), br[j], u, epsabs=0, epsrel=2e-14)[0]
    )
    assert float(arc(u)) == pytest.approx(ref, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 5))
def test_inverse_and_monotonicity(seed, k):
    rng = np.random.default_rng(seed)
    path = random_path(rng, k, dim=int(rng.integers(2, 4)))
    arc = ArcLength(path)
    a, b = path.domain
    u = np.sort(np.concatenate([rng.uniform(a, b, 40), path.interior_knots[0], [a, b]]))
    s = arc(u)
    assert np.all(np.diff(s) >= -1e-13 * arc.length)
    assert s[0] == pytest.approx(0.0, abs=1e-14) and s[-1] == pytest.approx(arc.length, rel=1e-14)
    np.testing.assert_allclose(arc.inverse(s), u, rtol=0, atol=1e-11 * (b - a))
    targets = rng.uniform(0, arc.length, 20)
    np.testing.assert_allclose(arc(arc.inverse(targets)), targets, rtol=0, atol=1e-12 * arc.length)


def test_speed_is_the_derivative_of_arc_length():
    path = paper_path(3)
    arc = ArcLength(path)
    u = np.linspace(0.5, 19.5, 39) + 0.013
    h = 1e-4
    fd = (arc(u + h) - arc(u - h)) / (2 * h)
    np.testing.assert_allclose(fd, arc.speed(u), rtol=1e-8)
    np.testing.assert_allclose(arc.speed(u), np.linalg.norm(path(u, 1), axis=1), rtol=1e-14)


def test_vectorised_shapes_and_helpers():
    path = paper_path(4)
    arc = ArcLength(path)
    u = np.linspace(0, 20, 12).reshape(3, 4)
    assert arc(u).shape == (3, 4)
    assert arc.inverse(arc(u)).shape == (3, 4)
    np.testing.assert_allclose(arc_length(path, u), arc(u), rtol=1e-15)


def test_inverse_rejects_lengths_outside_the_path():
    arc = ArcLength(paper_path(3))
    with pytest.raises(InputError):
        arc.inverse(arc.length * 1.01)
    with pytest.raises(InputError):
        arc.inverse(np.nan)
