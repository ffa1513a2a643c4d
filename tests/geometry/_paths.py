"""Paths shared by the geometry tests (imported as a plain module from this folder)."""

from __future__ import annotations

import numpy as np

from pathfollow.geometry.bspline import BSplinePath

#: The paper's control points (method.md §1).
PAPER_POINTS = np.array(
    [[1, 0, 1], [2, 0, 0], [2, 2, 0], [3, 3, 1], [4, 2, 0], [6, 0, 0], [5, 1, 1], [2, 0.5, 0.5]],
    dtype=float,
)


def paper_path(degree: int) -> BSplinePath:
    """The paper's path of degree 3 or 4 on u in [0, 20]."""
    return BSplinePath.from_control_points(PAPER_POINTS, degree, (0.0, 20.0))


def random_knots(
    rng: np.random.Generator, n_points: int, degree: int, domain: tuple[float, float]
) -> np.ndarray:
    """A clamped knot vector with random interior knots, some of them repeated (<= degree).

    Distinct knots are at least 4 % of the domain apart, so no span is so short that the
    comparison tolerances would be about conditioning rather than correctness.
    """
    a, b = domain
    n_inner = n_points - degree - 1
    inner: list[float] = []
    while len(inner) < n_inner:
        m = int(rng.integers(1, degree + 1)) if rng.random() < 0.3 else 1
        m = min(m, n_inner - len(inner))
        for _ in range(100):
            v = float(rng.uniform(a, b))
            if all(abs(v - w) > 0.04 * (b - a) for w in inner) and min(v - a, b - v) > 0.04 * (
                b - a
            ):
                break
        inner += [v] * m
    return np.concatenate([np.full(degree + 1, a), np.sort(inner), np.full(degree + 1, b)])


def random_path(
    rng: np.random.Generator, degree: int, dim: int = 3, extra: int | None = None
) -> BSplinePath:
    """A random clamped B-spline with random (possibly repeated) interior knots."""
    n = degree + 1 + (int(rng.integers(0, 6)) if extra is None else extra)
    a = float(rng.uniform(-2.0, 2.0))
    b = a + float(rng.uniform(0.5, 5.0))
    pts = rng.uniform(-3.0, 3.0, size=(n, dim))
    return BSplinePath.from_control_points(pts, degree, knots=random_knots(rng, n, degree, (a, b)))
