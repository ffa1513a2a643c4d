"""Arc length s(u) = int_a^u |r'(x)| dx (eq. 1), its inverse u(s) and the parametric speed.

The integrand is the square root of a polynomial on each knot span, smooth inside a span
but only C^(k-1-m) across a knot. So the quadrature never straddles a knot: every span is
cut into equal sub-intervals and each gets a Gauss-Legendre rule of high order. With the
defaults (20 nodes, 8 sub-intervals per span) the result is exact to rounding for any
path whose speed does not come close to zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pathfollow.errors import InputError
from pathfollow.geometry.bspline import BSplinePath


def parametric_speed(path: BSplinePath, u: float | np.ndarray, side: str = "right") -> np.ndarray:
    """Parametric speed upsilon(u) = |r'(u)| (docs/method.md, ``sdot = upsilon udot``).

    Parameters
    ----------
    path
        The B-spline path.
    u
        Parameter values, any shape ``(...)``.
    side
        At a knot of a C0 path, which one-sided limit of r' to use.

    Returns
    -------
    numpy.ndarray, shape (...)
    """
    return np.linalg.norm(path.evaluate(u, 1, side=side), axis=-1)


@dataclass(frozen=True, eq=False)
class ArcLength:
    """Arc length of a path as a function of u and back (eq. 1).

    Built once per path: a table of s at the sub-interval ends, from which s(u) needs one
    short Gauss-Legendre rule per query, and u(s) a few safeguarded Newton steps.

    Parameters
    ----------
    path
        The B-spline path.
    order
        Gauss-Legendre nodes per sub-interval.
    pieces
        Equal sub-intervals per knot span.

    Attributes
    ----------
    grid : numpy.ndarray, shape (M + 1,)
        Sub-interval ends; every knot of the path is one of them.
    table : numpy.ndarray, shape (M + 1,)
        ``s(grid)``, starting at 0.
    """

    path: BSplinePath
    order: int = 20
    pieces: int = 8
    grid: np.ndarray = field(init=False, repr=False)
    table: np.ndarray = field(init=False, repr=False)
    _nodes: np.ndarray = field(init=False, repr=False)
    _weights: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.order < 1 or self.pieces < 1:
            raise InputError("arclength", "order and pieces must be >= 1")
        nodes, weights = np.polynomial.legendre.leggauss(self.order)
        object.__setattr__(self, "_nodes", nodes)
        object.__setattr__(self, "_weights", weights)
        br = self.path.breaks
        frac = np.linspace(0.0, 1.0, self.pieces + 1)[:-1]
        grid = np.concatenate([(br[:-1, None] + np.diff(br)[:, None] * frac).ravel(), br[-1:]])
        pieces = self._integrate(grid[:-1], grid[1:])
        table = np.concatenate([[0.0], np.cumsum(pieces)])
        grid.setflags(write=False)
        table.setflags(write=False)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "table", table)

    def _integrate(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """int_lo^hi |r'|, elementwise; each [lo, hi] must lie within one knot span."""
        half = 0.5 * (hi - lo)
        x = (lo + half)[..., None] + half[..., None] * self._nodes  # (..., order)
        # Nodes are interior points of a span, so the side never matters here.
        return half * (parametric_speed(self.path, x) @ self._weights)

    @property
    def length(self) -> float:
        """Total length s(b)."""
        return float(self.table[-1])

    def speed(self, u: float | np.ndarray) -> np.ndarray:
        """Parametric speed |r'(u)|, shape of ``u``."""
        return parametric_speed(self.path, u)

    def __call__(self, u: float | np.ndarray) -> np.ndarray:
        """Arc length s(u) from the domain start (eq. 1).

        Parameters
        ----------
        u
            Parameter values, any shape ``(...)``. Outside ``[a, b]`` the end spans are
            extrapolated (``s < 0`` before ``a``).

        Returns
        -------
        numpy.ndarray, shape (...)
        """
        u = np.asarray(u, dtype=float)
        idx = np.clip(np.searchsorted(self.grid, u, side="right") - 1, 0, self.grid.size - 2)
        lo = self.grid[idx]
        return self.table[idx] + self._integrate(lo, u)

    def inverse(self, s: float | np.ndarray, tol: float = 1e-15, max_iter: int = 60) -> np.ndarray:
        """Parameter u(s) with s(u) = s, by Newton's method kept inside a bracket.

        Parameters
        ----------
        s
            Arc lengths in ``[0, length]``, any shape ``(...)``.
        tol
            Stop when the step is below ``tol * (b - a)`` (or a few ulps of u).
        max_iter
            Iteration cap; Newton converges in a handful, bisection (used where a Newton
            step would leave the bracket or the speed vanishes) in about 50.

        Returns
        -------
        numpy.ndarray, shape (...)
            Where s(u) is flat (a zero-speed stretch), some u of that stretch.
        """
        s = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(s)):
            raise InputError("s", "arc lengths must be finite")
        length = self.length
        if np.any(s < -1e-12 * length) or np.any(s > length * (1 + 1e-12)):
            raise InputError("s", f"arc lengths must lie in [0, {length:.12g}]")
        s = np.clip(s, 0.0, length)
        shape = s.shape
        s = s.ravel()
        # side="left" so that a flat stretch of the table yields its first sub-interval.
        idx = np.clip(np.searchsorted(self.table, s, side="left") - 1, 0, self.grid.size - 2)
        lo, hi = self.grid[idx].copy(), self.grid[idx + 1].copy()
        ds = self.table[idx + 1] - self.table[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(ds > 0, (s - self.table[idx]) / ds, 0.0)
        u = lo + np.clip(frac, 0.0, 1.0) * (hi - lo)
        a, b = self.path.domain
        # Far from 0 a step of tol * (b - a) may be below one ulp of u: never ask for that.
        step_tol = max(tol * (b - a), 4 * np.finfo(float).eps * max(abs(a), abs(b)))
        active = np.ones(s.shape, dtype=bool)
        for _ in range(max_iter):
            if not active.any():
                break
            ua = u[active]
            f = self(ua) - s[active]
            below = f < 0
            lo_a = np.where(below, ua, lo[active])
            hi_a = np.where(below, hi[active], ua)
            v = self.speed(ua)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = ua - f / v
            ok = (v > 0) & (newton > lo_a) & (newton < hi_a)
            un = np.where(ok, newton, 0.5 * (lo_a + hi_a))
            done = (np.abs(un - ua) <= step_tol) | (f == 0) | (hi_a - lo_a <= step_tol)
            u[active] = np.where(f == 0, ua, un)
            lo[active], hi[active] = lo_a, hi_a
            idx_active = np.flatnonzero(active)
            active[idx_active[done]] = False
        return u.reshape(shape)


def arc_length(path: BSplinePath, u: float | np.ndarray) -> np.ndarray:
    """Arc length s(u) of ``path`` (eq. 1); builds an :class:`ArcLength` each call."""
    return ArcLength(path)(u)
