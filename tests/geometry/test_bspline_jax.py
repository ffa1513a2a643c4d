"""JAX evaluation (power basis, autodiff) against scipy, away from and at the knots."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _paths import paper_path, random_path
from scipy.interpolate import BSpline

from pathfollow.geometry.bspline import path_derivatives

ORDER = 4


def _jax_derivs(path, u, side):
    data = path.jax_data()
    fn = jax.jit(jax.vmap(lambda v: path_derivatives(data, v, ORDER, side)))
    return np.asarray(fn(jnp.asarray(u)))[..., : path.dim]  # (N, ORDER + 1, dim)


def _scipy_left(path, u, nu):
    """Left limit by scipy alone: the B-spline of the span ending at u, evaluated at its end.

    scipy treats the right end of the base interval as part of the last interval, so this
    is the exact polynomial of the left span, independent of our power-basis coefficients.
    """
    t, c, k = path.knots, path.control_points, path.degree
    out = []
    for x in np.atleast_1d(u):
        j = int(np.searchsorted(t, x, side="left")) - 1  # t[j] < x <= t[j+1]
        j = max(j, k)
        local = BSpline.construct_fast(t[j - k : j + k + 2], c[j - k : j + 1], k, extrapolate=True)
        out.append(local(x, nu))
    return np.array(out)


def _cases():
    rng = np.random.default_rng(7)
    paths = [paper_path(3), paper_path(4)]
    paths += [random_path(rng, k, dim=int(rng.integers(2, 4))) for k in (1, 2, 3, 4, 5, 5)]
    return paths


@pytest.mark.parametrize("path", _cases(), ids=lambda p: f"k{p.degree}-n{len(p.control_points)}")
def test_jax_matches_scipy_right_and_left(path):
    rng = np.random.default_rng(len(path.knots))
    a, b = path.domain
    knots, _ = path.interior_knots
    u_in = rng.uniform(a, b, 25)
    right = _jax_derivs(path, np.concatenate([u_in, knots, [a]]), "right")
    left = _jax_derivs(path, np.concatenate([knots, [b]]), "left")
    for nu in range(ORDER + 1):
        ref_r = path(np.concatenate([u_in, knots, [a]]), nu)  # scipy: right limits
        ref_l = _scipy_left(path, np.concatenate([knots, [b]]), nu)
        scale = max(1.0, np.abs(ref_r).max(), np.abs(ref_l).max())
        np.testing.assert_allclose(right[:, nu], ref_r, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(left[:, nu], ref_l, rtol=0, atol=1e-12 * scale)
        # the numpy evaluation uses the same side convention
        np.testing.assert_allclose(
            path.evaluate(np.concatenate([knots, [b]]), nu, side="left"),
            ref_l,
            rtol=0,
            atol=1e-12 * scale,
        )


def test_left_limit_is_the_limit_from_below():
    # At a knot of the paper's cubic the JAX left value of r''' must be the value just
    # below the knot, not the (different) right value.
    path = paper_path(3)
    at = _jax_derivs(path, np.array([8.0]), "left")[0, 3]
    below = path(np.array([8.0 - 1e-9]), 3)[0]
    above = path(np.array([8.0]), 3)[0]
    assert np.linalg.norm(at - below) < 1e-12
    assert np.linalg.norm(at - above) > 1e-3


def test_planar_path_is_embedded_at_its_height():
    path = random_path(np.random.default_rng(3), 3, dim=2)
    from pathfollow.geometry.bspline import BSplinePath

    lifted = BSplinePath.from_control_points(path.control_points, 3, knots=path.knots, height=1.25)
    d = np.asarray(path_derivatives(lifted.jax_data(), jnp.asarray(np.mean(path.domain)), 2))
    assert d[0, 2] == 1.25
    assert d[1, 2] == 0.0 and d[2, 2] == 0.0
