"""B-spline paths r(u) of any degree in R^2 or R^3 (paper §5, eq. 21-26).

Set-up and analysis use :class:`scipy.interpolate.BSpline`; the closed loop evaluates the
same curve inside JAX from its piecewise-polynomial (power basis) coefficients, so every
derivative there is exact and automatic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import BSpline

from pathfollow.errors import InputError

Side = Literal["left", "right"]


def _finite_array(value: object, name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, f"must be numbers, got {value!r:.80}") from None
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(name, f"contains a non-finite value at index {tuple(int(i) for i in bad)}")
    return arr


def _check_not_ragged(points: object) -> None:
    # numpy's own message for a ragged list ("inhomogeneous shape") does not say which point.
    if isinstance(points, np.ndarray) or not isinstance(points, Sequence):
        return
    lengths = [len(p) if isinstance(p, Sequence | np.ndarray) else None for p in points]
    if None in lengths or len(set(lengths)) <= 1:
        return
    first = lengths[0]
    i = next(j for j, n in enumerate(lengths) if n != first)
    raise InputError(
        "path.control_points",
        f"all points need the same number of coordinates (2 or 3): point 0 has {first}, "
        f"point {i} has {lengths[i]}",
    )


def clamped_uniform_knots(n_points: int, degree: int, domain: tuple[float, float]) -> np.ndarray:
    """Clamped knot vector with uniformly spaced simple interior knots (eq. 22).

    Parameters
    ----------
    n_points
        Number of control points ``r + 1``.
    degree
        Polynomial degree ``k``.
    domain
        ``(a, b)`` with ``a < b``.

    Returns
    -------
    numpy.ndarray, shape (r + k + 2,)
        ``a`` repeated ``k + 1`` times, ``r - k`` interior knots, ``b`` repeated ``k + 1`` times.
    """
    a, b = domain
    n_interior = n_points - degree - 1
    interior = np.linspace(a, b, n_interior + 2)[1:-1]
    return np.concatenate([np.full(degree + 1, a), interior, np.full(degree + 1, b)])


class PathData(eqx.Module):
    """The path as JAX data: distinct breakpoints and power-basis coefficients per span.

    On span ``j`` (``breaks[j] <= u <= breaks[j+1]``) the curve is
    ``r(u) = sum_m coeffs[j, m] (u - breaks[j])^m``, embedded in R^3.

    Attributes
    ----------
    breaks : jax.Array, shape (S + 1,)
    coeffs : jax.Array, shape (S, k + 1, 3)
    """

    breaks: jax.Array
    coeffs: jax.Array


def path_position(data: PathData, u: jax.Array, side: Side = "right") -> jax.Array:
    """Position r(u) in R^3 (eq. 21), exact at a knot from the chosen side.

    Parameters
    ----------
    data
        The path's :class:`PathData`.
    u
        Scalar path parameter; outside the domain the end spans are extrapolated.
    side
        At a knot, ``"right"`` takes the span that starts there, ``"left"`` the one ending there.

    Returns
    -------
    jax.Array, shape (3,)
    """
    n_spans = data.coeffs.shape[0]
    # compare_all: one fused comparison over the few breakpoints; the default binary search
    # becomes a while loop of several kernels, costly inside the compiled closed loop.
    idx = jnp.searchsorted(data.breaks, u, side=side, method="compare_all") - 1
    idx = jnp.clip(idx, 0, n_spans - 1)
    c = data.coeffs[idx]
    x = u - data.breaks[idx]
    acc = c[-1]
    for m in range(c.shape[0] - 2, -1, -1):
        acc = acc * x + c[m]
    return acc


def path_derivatives(data: PathData, u: jax.Array, order: int, side: Side = "right") -> jax.Array:
    """r(u) and its derivatives up to ``order`` by forward-mode autodiff.

    Returns
    -------
    jax.Array, shape (order + 1, 3)
        Row ``p`` is ``d^p r / du^p``.
    """

    def f(v: jax.Array) -> jax.Array:
        return path_position(data, v, side)

    rows = [f(u)]
    g = f
    for _ in range(order):
        g = _derivative(g)
        rows.append(g(u))
    return jnp.stack(rows)


def _derivative(g):  # tiny closure factory
    def dg(v: jax.Array) -> jax.Array:
        return jax.jvp(g, (v,), (jnp.ones_like(v),))[1]

    return dg


@dataclass(frozen=True, eq=False)
class BSplinePath:
    """A B-spline curve r(u) = sum_i N_{i,k}(u) P_i (eq. 21) on a knot vector (eq. 22).

    Immutable. Build it with :meth:`from_control_points`.

    Attributes
    ----------
    control_points : numpy.ndarray, shape (r + 1, n)
        ``n`` is 2 or 3.
    degree : int
        Polynomial degree ``k >= 1`` (the paper's "order").
    knots : numpy.ndarray, shape (r + k + 2,)
        Non-decreasing knot vector.
    height : float
        For a planar path (n = 2), the height z at which it is embedded in R^3.
    """

    control_points: np.ndarray
    degree: int
    knots: np.ndarray
    height: float = 0.0
    spline: BSpline = field(init=False, repr=False)
    breaks: np.ndarray = field(init=False, repr=False)
    coeffs: np.ndarray = field(init=False, repr=False)

    @classmethod
    def from_control_points(
        cls,
        control_points: Sequence[Sequence[float]] | np.ndarray,
        degree: int = 3,
        domain: tuple[float, float] | Sequence[float] | None = (0.0, 1.0),
        knots: Sequence[float] | np.ndarray | None = None,
        height: float = 0.0,
    ) -> BSplinePath:
        """Build a path, validating everything (errors name the ``path.*`` field).

        Parameters
        ----------
        control_points
            ``(r + 1, n)`` control points, n = 2 or 3.
        degree
            ``k >= 1``; needs at least ``k + 1`` control points.
        domain
            ``(a, b)``, ``a < b``: clamped knot vector with uniform simple interior knots.
            Ignored when ``knots`` is given.
        knots
            An explicit knot vector of length ``r + k + 2`` (multiplicities allowed, at most
            ``k`` inside the domain).
        height
            Height of a planar path in R^3.
        """
        if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)):
            raise InputError("path.degree", f"must be an integer >= 1, got {degree!r}")
        degree = int(degree)
        if degree < 1:
            raise InputError("path.degree", f"must be >= 1, got {degree}")
        _check_not_ragged(control_points)
        pts = _finite_array(control_points, "path.control_points")
        if pts.size == 0:
            raise InputError(
                "path.control_points",
                f"path.degree = {degree} needs at least {degree + 1} control points "
                "([x, y] or [x, y, z] each), got none",
            )
        if pts.ndim == 2 and pts.shape[1] not in (2, 3):
            raise InputError(
                "path.control_points",
                f"points need 2 or 3 coordinates ([x, y] or [x, y, z]), got {pts.shape[1]} "
                f"(in all {pts.shape[0]} points)",
            )
        if pts.ndim != 2:
            raise InputError(
                "path.control_points",
                f"must be a list of points with 2 or 3 coordinates each (all the same), "
                f"got an array of shape {pts.shape}",
            )
        if pts.shape[0] < degree + 1:
            raise InputError(
                "path.control_points",
                f"path.degree = {degree} needs at least {degree + 1} control points, "
                f"got {pts.shape[0]}",
            )
        if knots is None:
            if domain is None:
                domain = (0.0, 1.0)
            dom = _finite_array(domain, "path.domain")
            if dom.shape != (2,):
                raise InputError("path.domain", f"must be [a, b], got {list(np.ravel(dom))}")
            if not dom[0] < dom[1]:
                raise InputError(
                    "path.domain",
                    f"must be increasing (a < b), got [{dom[0]:g}, {dom[1]:g}]",
                )
            kv = clamped_uniform_knots(pts.shape[0], degree, (float(dom[0]), float(dom[1])))
        else:
            kv = _finite_array(knots, "path.knots")
        height = float(_finite_array(height, "path.height"))
        return cls(pts, degree, kv, height)

    def __post_init__(self) -> None:
        pts = np.array(self.control_points, dtype=float)
        kv = np.array(self.knots, dtype=float)
        k = self.degree
        n_pts = pts.shape[0]
        if kv.ndim != 1 or kv.size != n_pts + k + 1:
            raise InputError(
                "path.knots",
                f"needs {n_pts + k + 1} values (control points + degree + 1), got {kv.size}",
            )
        if np.any(np.diff(kv) < 0):
            i = int(np.argmax(np.diff(kv) < 0))
            raise InputError(
                "path.knots", f"must be non-decreasing; knot {i + 1} ({kv[i + 1]:g}) < {kv[i]:g}"
            )
        a, b = kv[k], kv[n_pts]
        if not a < b:
            raise InputError("path.knots", f"the domain [{a:g}, {b:g}] is empty")
        inner = kv[(kv > a) & (kv < b)]
        values, counts = np.unique(inner, return_counts=True)
        if np.any(counts > k):
            v = values[np.argmax(counts > k)]
            raise InputError(
                "path.knots",
                f"interior knot {v:g} has multiplicity {counts.max()} > degree {k}; "
                "the curve would break there",
            )
        pts.setflags(write=False)
        kv.setflags(write=False)
        object.__setattr__(self, "control_points", pts)
        object.__setattr__(self, "knots", kv)
        spline = BSpline(kv, pts, k, extrapolate=True)
        object.__setattr__(self, "spline", spline)
        breaks = np.concatenate([[a], values, [b]])
        coeffs = np.empty((breaks.size - 1, k + 1, 3))
        coeffs[..., 2] = self.height if pts.shape[1] == 2 else 0.0
        for m in range(k + 1):
            # scipy evaluates at t_i <= u < t_{i+1}: at a span's start this is the right limit.
            coeffs[:, m, : pts.shape[1]] = spline(breaks[:-1], nu=m) / math.factorial(m)
        if pts.shape[1] == 2:
            coeffs[:, 1:, 2] = 0.0
        breaks.setflags(write=False)
        coeffs.setflags(write=False)
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "coeffs", coeffs)

    @property
    def dim(self) -> int:
        """Dimension n of the control points (2 or 3)."""
        return int(self.control_points.shape[1])

    @property
    def domain(self) -> tuple[float, float]:
        """The parameter domain ``(a, b)``."""
        return float(self.breaks[0]), float(self.breaks[-1])

    @property
    def interior_knots(self) -> tuple[np.ndarray, np.ndarray]:
        """Distinct interior knots and their multiplicities, each shape (K,)."""
        a, b = self.domain
        inner = self.knots[(self.knots > a) & (self.knots < b)]
        values, counts = np.unique(inner, return_counts=True)
        return values, counts

    def jax_data(self) -> PathData:
        """The path as :class:`PathData` for use inside compiled JAX code."""
        return PathData(jnp.asarray(self.breaks), jnp.asarray(self.coeffs))

    def evaluate(
        self, u: float | np.ndarray, nu: int = 0, side: Side = "right", embed: bool = False
    ) -> np.ndarray:
        """The ``nu``-th derivative of r at ``u`` (numpy, from the power-basis spans).

        Parameters
        ----------
        u
            Parameter values, any shape ``(...)``.
        nu
            Derivative order ``>= 0``.
        side
            At a knot, the right (``"right"``) or left (``"left"``) limit.
        embed
            Return 3 coordinates also for a planar path.

        Returns
        -------
        numpy.ndarray, shape (..., n) or (..., 3) with ``embed``.
        """
        if side not in ("left", "right"):
            raise InputError("side", f"must be 'left' or 'right', got {side!r}")
        u = np.asarray(u, dtype=float)
        n_spans = self.coeffs.shape[0]
        idx = np.clip(np.searchsorted(self.breaks, u, side=side) - 1, 0, n_spans - 1)
        x = (u - self.breaks[idx])[..., None]
        c = self.coeffs[idx]  # (..., k+1, 3)
        k = self.degree
        acc = np.zeros((*u.shape, 3))
        for m in range(k, nu - 1, -1):
            acc = acc * x + c[..., m, :] * (math.factorial(m) / math.factorial(m - nu))
        return acc if embed else acc[..., : self.dim]

    def __call__(self, u: float | np.ndarray, nu: int = 0) -> np.ndarray:
        """scipy's evaluation of the ``nu``-th derivative (right limits at knots)."""
        return self.spline(np.asarray(u, dtype=float), nu=nu)
