"""Frenet and planar frames: exact helix values, orthonormality, S' = upsilon S W (eq. 5)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _paths import PAPER_POINTS, paper_path
from hypothesis import given, settings
from hypothesis import strategies as st

from _compiles import CompileCounter
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.frames import (
    frenet_frame,
    make_framed_path,
    planar_frame,
    sample_frames,
)

_frenet = jax.jit(frenet_frame)
_planar = jax.jit(planar_frame)


def _helix_derivatives(a, c, u):
    s, co = np.sin(u), np.cos(u)
    r1 = np.array([-a * s, a * co, c])
    r2 = np.array([-a * co, -a * s, 0.0])
    r3 = np.array([a * s, -a * co, 0.0])
    return r1, r2, r3


@settings(max_examples=60, deadline=None)
@given(
    a=st.floats(0.1, 5.0),
    c=st.floats(-3.0, 3.0).filter(lambda x: abs(x) > 1e-3),
    u=st.floats(-10.0, 10.0),
)
def test_helix_curvature_torsion_and_axes(a, c, u):
    # r(u) = (a cos u, a sin u, c u): kappa = a/(a^2+c^2), tau = c/(a^2+c^2).
    fv = _frenet(*map(jnp.asarray, _helix_derivatives(a, c, u)))
    h = a * a + c * c
    kappa, tau = np.asarray(fv.rates)
    assert abs(kappa - a / h) <= 1e-12 * (a / h)
    assert abs(tau - c / h) <= 1e-12 * (abs(c) / h)
    w = np.sqrt(h)
    T = np.array([-a * np.sin(u), a * np.cos(u), c]) / w
    N = np.array([-np.cos(u), -np.sin(u), 0.0])
    B = np.array([c * np.sin(u), -c * np.cos(u), a]) / w
    np.testing.assert_allclose(np.asarray(fv.S), np.stack([T, N, B], axis=1), atol=1e-13)
    assert float(fv.speed) == pytest.approx(w, rel=1e-14)
    W = np.asarray(fv.W)
    np.testing.assert_allclose(W, -W.T, atol=0)
    assert W[1, 0] == pytest.approx(a / h, rel=1e-12) and W[2, 1] == pytest.approx(c / h, rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(radius=st.floats(0.2, 10.0), u=st.floats(-7.0, 7.0), ccw=st.booleans())
def test_planar_frame_on_a_circle(radius, u, ccw):
    sgn = 1.0 if ccw else -1.0
    r1 = jnp.array([-radius * np.sin(sgn * u) * sgn, radius * np.cos(sgn * u) * sgn])
    r2 = jnp.array([-radius * np.cos(sgn * u), -radius * np.sin(sgn * u)])
    fv = _planar(r1, r2)
    kappa, tau = np.asarray(fv.rates)
    assert kappa == pytest.approx(sgn / radius, rel=1e-12)
    assert tau == 0.0
    S = np.asarray(fv.S)
    np.testing.assert_allclose(S[:, 2], [0, 0, 1], atol=0)
    # N = e_z x T points to the centre on a counter-clockwise circle.
    to_centre = -np.array([np.cos(sgn * u), np.sin(sgn * u), 0.0])
    np.testing.assert_allclose(S[:, 1], sgn * to_centre, atol=1e-13)


def _check_rotations(S):
    eye = np.broadcast_to(np.eye(3), S.shape)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", S, S), eye, atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(S), 1.0, atol=1e-13)


@pytest.mark.parametrize("degree", [3, 4])
def test_frenet_frames_on_the_paper_path_are_rotations(degree):
    path = paper_path(degree)
    u = np.linspace(0, 20, 801)
    fr = sample_frames(make_framed_path(path, "frenet"), u)
    _check_rotations(fr["S"])
    r1 = path.evaluate(u, 1)
    np.testing.assert_allclose(fr["speed"], np.linalg.norm(r1, axis=1), rtol=1e-14)
    np.testing.assert_allclose(fr["S"][:, :, 0], r1 / fr["speed"][:, None], atol=1e-14)


def test_planar_frames_are_rotations():
    pts = [[0, 0], [1, 2], [3, 3], [4, 1], [5, -1], [7, 0], [8, 2]]
    path = BSplinePath.from_control_points(pts, 3, (0.0, 1.0))
    fr = sample_frames(make_framed_path(path, "planar"), np.linspace(0, 1, 401))
    _check_rotations(fr["S"])
    # signed curvature changes sign along this S-shaped path and B never flips
    assert fr["rates"][:, 0].min() < 0 < fr["rates"][:, 0].max()
    np.testing.assert_allclose(fr["S"][:, :, 2], np.tile([0, 0, 1.0], (401, 1)), atol=0)


@pytest.mark.parametrize("degree", [3, 4])
def test_frame_equation_by_central_differences(degree):
    # S'(u) = upsilon S W (eq. 5), checked inside the knot spans.
    path = paper_path(degree)
    framed = make_framed_path(path, "frenet")
    knots, _ = path.interior_knots
    rng = np.random.default_rng(degree)
    u = rng.uniform(0.1, 19.9, 60)
    u = u[np.min(np.abs(u[:, None] - knots[None, :]), axis=1) > 1e-3]
    h = 1e-5
    n = u.size
    both = sample_frames(framed, np.concatenate([u, u + h, u - h]))  # one compilation
    at = {key: val[:n] for key, val in both.items()}
    plus, minus = both["S"][n : 2 * n], both["S"][2 * n :]
    fd = (plus - minus) / (2 * h)
    model = at["speed"][:, None, None] * np.einsum("nij,njk->nik", at["S"], at["W"])
    err = np.abs(fd - model).max()
    assert err < 1e-7, err


def test_frames_of_other_counts_and_paths_of_one_structure_share_a_compilation():
    """The framed path is an argument (not a closure) and the values are padded: another
    count, or another path with as many control points, runs the same program, with the
    frames of each value as if evaluated alone."""
    one = make_framed_path(paper_path(4), "frenet")
    shifted = np.add(PAPER_POINTS, [0.3, -0.2, 0.1])
    other = make_framed_path(BSplinePath.from_control_points(shifted, 4, (0.0, 20.0)), "frenet")
    first = sample_frames(one, np.linspace(0, 20, 100))
    counter = CompileCounter()
    again = sample_frames(one, np.linspace(0, 20, 120))
    moved = sample_frames(other, np.linspace(0, 20, 100))
    assert counter.count == 0
    np.testing.assert_array_equal(again["r"][0], first["r"][0])
    np.testing.assert_array_equal(again["S"][-1], first["S"][-1])
    single = sample_frames(one, np.array([20.0]))
    np.testing.assert_allclose(single["S"][0], first["S"][-1], atol=1e-15)
    assert not np.allclose(moved["r"], first["r"])
