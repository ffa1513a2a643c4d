"""Products of small matrices written as broadcast-multiply-sum.

On XLA:CPU every ``dot`` becomes its own library call (about a microsecond each for 6x6
operands), while multiply-and-reduce chains fuse into a few loops. The robot model is made
of dozens of 3x3..6x6 products, differentiated up to third order inside an implicit solver,
so writing them this way is what keeps one right-hand-side evaluation cheap.
"""

from __future__ import annotations

import jax


def mm(a: jax.Array, b: jax.Array) -> jax.Array:
    """``a @ b`` for (..., n, k) and (..., k, m) arrays (batch dims broadcast)."""
    return (a[..., :, :, None] * b[..., None, :, :]).sum(axis=-2)


def mv(a: jax.Array, x: jax.Array) -> jax.Array:
    """``a @ x`` for (..., n, k) and (..., k) arrays."""
    return (a * x[..., None, :]).sum(axis=-1)


def tmm(a: jax.Array, b: jax.Array) -> jax.Array:
    """``a^T @ b`` for (..., k, n) and (..., k, m) arrays."""
    return (a[..., :, :, None] * b[..., :, None, :]).sum(axis=-3)
