"""scipy's and our power-basis evaluation against the paper's literal formulas (eq. 23-26)."""

from __future__ import annotations

import numpy as np
import pytest
from _bspline_oracle import basis, curve_derivative
from _paths import paper_path, random_path


def _oracle(path, nu, u, side):
    U = [float(x) for x in path.knots]
    P = [[float(c) for c in p] for p in path.control_points]
    return np.array([curve_derivative(U, P, path.degree, nu, float(x), side) for x in u])


def _test_points(path, rng):
    a, b = path.domain
    knots, _ = path.interior_knots
    return np.concatenate([rng.uniform(a, b, 12), knots, [a, b]])


def _scale(values):
    return max(1.0, float(np.max(np.linalg.norm(values, axis=-1))))


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_right_limits_match_cox_de_boor(degree, seed):
    rng = np.random.default_rng(100 * degree + seed)
    path = random_path(rng, degree, dim=int(rng.integers(2, 4)))
    u = _test_points(path, rng)
    for nu in range(degree + 1):
        ref = _oracle(path, nu, u, "right")
        tol = 1e-12 * _scale(ref)
        np.testing.assert_allclose(path(u, nu), ref, rtol=0, atol=tol, err_msg=f"scipy nu={nu}")
        np.testing.assert_allclose(
            path.evaluate(u, nu, side="right"), ref, rtol=0, atol=tol, err_msg=f"ours nu={nu}"
        )


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_left_limits_match_cox_de_boor(degree, seed):
    rng = np.random.default_rng(1000 + 100 * degree + seed)
    path = random_path(rng, degree)
    u = _test_points(path, rng)
    for nu in range(degree + 1):
        ref = _oracle(path, nu, u, "left")
        np.testing.assert_allclose(
            path.evaluate(u, nu, side="left"), ref, rtol=0, atol=1e-12 * _scale(ref)
        )


def test_the_two_sides_differ_where_the_derivative_jumps():
    # Guards the oracle itself: on the paper's cubic r''' jumps at u = 4, so the literal
    # left and right limits must differ there and agree with evaluate's sides.
    path = paper_path(3)
    left = _oracle(path, 3, [4.0], "left")
    right = _oracle(path, 3, [4.0], "right")
    assert np.linalg.norm(left - right) > 1e-3
    np.testing.assert_allclose(path.evaluate(4.0, 3, side="left"), left[0], atol=1e-14)
    np.testing.assert_allclose(path.evaluate(4.0, 3, side="right"), right[0], atol=1e-14)


def test_oracle_basis_is_a_partition_of_unity_with_zero_denominators():
    # Repeated knots make denominators vanish; the "term is 0" rule must keep sum N = 1.
    U = [0, 0, 0, 0, 1, 1, 2, 3, 3, 3, 3]
    for u in np.linspace(0, 3, 31):
        total = sum(basis(U, i, 3, float(u)) for i in range(len(U) - 4))
        assert total == pytest.approx(1.0, abs=1e-14)
