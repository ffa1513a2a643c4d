"""Tiny dense linear algebra written as plain, fusable arithmetic.

On XLA:CPU every ``dot`` and every LAPACK call becomes its own kernel with a fixed cost of
about a microsecond or more, far above the arithmetic of 3x3..6x6 operands. The closed
loop is made of dozens of such products and solves, differentiated inside an implicit
solver; written as broadcast-multiply-sum (and, for solves, loops unrolled at trace time)
they fuse with their neighbours into a few kernels.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def rot_z(angle: jax.Array) -> jax.Array:
    """Rotation by ``angle`` about +z, shape (3, 3)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    zero, one = jnp.zeros_like(angle), jnp.ones_like(angle)
    return jnp.array([[c, -s, zero], [s, c, zero], [zero, zero, one]])


def rot_y(angle: jax.Array) -> jax.Array:
    """Rotation by ``angle`` about +y, shape (3, 3)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    zero, one = jnp.zeros_like(angle), jnp.ones_like(angle)
    return jnp.array([[c, zero, s], [zero, one, zero], [-s, zero, c]])


def mm(a: jax.Array, b: jax.Array) -> jax.Array:
    """``a @ b`` for (..., n, k) and (..., k, m) arrays (batch dims broadcast)."""
    return (a[..., :, :, None] * b[..., None, :, :]).sum(axis=-2)


def mv(a: jax.Array, x: jax.Array) -> jax.Array:
    """``a @ x`` for (..., n, k) and (..., k) arrays."""
    return (a * x[..., None, :]).sum(axis=-1)


def tmm(a: jax.Array, b: jax.Array) -> jax.Array:
    """``a^T @ b`` for (..., k, n) and (..., k, m) arrays."""
    return (a[..., :, :, None] * b[..., :, None, :]).sum(axis=-3)


def cholesky_solve(a: jax.Array, b: jax.Array) -> jax.Array:
    """``a^-1 b`` for a small symmetric positive definite ``a`` by an unrolled Cholesky.

    Parameters
    ----------
    a : jax.Array, shape (n, n)
        Symmetric positive definite (only the lower triangle is read).
    b : jax.Array, shape (n,)

    Returns
    -------
    jax.Array, shape (n,)
        NaN where ``a`` is not positive definite (a non-positive pivot).
    """
    n = a.shape[0]
    low = [[None] * n for _ in range(n)]
    for j in range(n):
        s = a[j, j] - sum((low[j][k] ** 2 for k in range(j)), start=jnp.zeros_like(a[j, j]))
        d = jnp.sqrt(s)
        low[j][j] = d
        for i in range(j + 1, n):
            acc = a[i, j] - sum(
                (low[i][k] * low[j][k] for k in range(j)), start=jnp.zeros_like(a[i, j])
            )
            low[i][j] = acc / d
    y = []
    for i in range(n):
        acc = b[i] - sum((low[i][k] * y[k] for k in range(i)), start=jnp.zeros_like(b[i]))
        y.append(acc / low[i][i])
    x = [None] * n
    for i in reversed(range(n)):
        acc = y[i] - sum((low[k][i] * x[k] for k in range(i + 1, n)), start=jnp.zeros_like(y[i]))
        x[i] = acc / low[i][i]
    return jnp.stack(x)
