"""The paper's B-spline formulas written out literally, as an independent test oracle.

Cox-de Boor recursion (eq. 23) and the derivative formula (eq. 25-26) exactly as in
method.md §1, in plain Python floats: no scipy, no numpy, no power basis. "A vanishing
denominator makes its term zero." ``side`` chooses the half-open convention of the
degree-0 functions, so the oracle gives the exact left or right limit at a knot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def basis(U: Sequence[float], i: int, k: int, u: float, side: str = "right") -> float:
    """N_{i,k}(u) by eq. 23.

    ``side="right"``: N_{i,0} = 1 on u_i <= u < u_{i+1}, the last non-empty span closed at b.
    ``side="left"``: N_{i,0} = 1 on u_i < u <= u_{i+1}, the first non-empty span closed at a.
    """
    if k == 0:
        lo, hi = U[i], U[i + 1]
        if lo == hi:
            return 0.0
        if side == "right":
            if lo <= u < hi:
                return 1.0
            return 1.0 if (u == hi == U[-1]) else 0.0
        if lo < u <= hi:
            return 1.0
        return 1.0 if (u == lo == U[0]) else 0.0
    left_den = U[i + k] - U[i]
    right_den = U[i + k + 1] - U[i + 1]
    left = 0.0 if left_den == 0 else (u - U[i]) / left_den * basis(U, i, k - 1, u, side)
    right = (
        0.0 if right_den == 0 else (U[i + k + 1] - u) / right_den * basis(U, i + 1, k - 1, u, side)
    )
    return left + right


def coefficient(U: Sequence[float], i: int, k: int, p: int, j: int) -> float:
    """a_{p,j} of eq. 26 for the basis function N_{i,k}; a vanishing denominator gives 0."""
    if p == 0:
        return 1.0 if j == 0 else 0.0
    if j == 0:
        den = U[i + k - p + 1] - U[i]
        return 0.0 if den == 0 else coefficient(U, i, k, p - 1, 0) / den
    if j == p:
        den = U[i + k + 1] - U[i + p]
        return 0.0 if den == 0 else -coefficient(U, i, k, p - 1, p - 1) / den
    den = U[i + k + j - p + 1] - U[i + j]
    if den == 0:
        return 0.0
    return (coefficient(U, i, k, p - 1, j) - coefficient(U, i, k, p - 1, j - 1)) / den


def basis_derivative(
    U: Sequence[float], i: int, k: int, p: int, u: float, side: str = "right"
) -> float:
    """N_{i,k}^(p)(u) = k!/(k-p)! sum_j a_{p,j} N_{i+j,k-p}(u) (eq. 25), p <= k."""
    total = sum(coefficient(U, i, k, p, j) * basis(U, i + j, k - p, u, side) for j in range(p + 1))
    return math.factorial(k) / math.factorial(k - p) * total


def curve_derivative(
    U: Sequence[float],
    P: Sequence[Sequence[float]],
    k: int,
    p: int,
    u: float,
    side: str = "right",
) -> list[float]:
    """r^(p)(u) = sum_i N_{i,k}^(p)(u) P_i (eq. 21, 24); zero for p > k."""
    dim = len(P[0])
    if p > k:
        return [0.0] * dim
    out = [0.0] * dim
    for i, point in enumerate(P):
        w = basis_derivative(U, i, k, p, u, side)
        for d in range(dim):
            out[d] += w * point[d]
    return out
