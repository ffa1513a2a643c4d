"""The robot relative to the path: the non-orthogonal projection (paper §4, eq. 16-20)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pathfollow.geometry.bspline import Side
from pathfollow.geometry.frames import FramedPath, FrameValue
from pathfollow.robot import end_effector, jacobian_star
from pathfollow.small_linalg import cholesky_solve, mm, mv, tmm


class Projection(NamedTuple):
    """The guidance point in the path frame and its velocity map ``ddot = L z + F``.

    Attributes
    ----------
    d : jax.Array, shape (3,)
        ``S^T (p - r)`` (eq. 16).
    L : jax.Array, shape (3, n_z)
        ``S^T J*`` (eq. 20).
    F : jax.Array, shape (3,)
        ``-sdot (e1 + W d)`` (eq. 20).
    p : jax.Array, shape (3,)
        End effector.
    r : jax.Array, shape (3,)
        Frame origin on the path.
    frame : FrameValue
        ``S``, ``W``, the frame's rates and the parametric speed at ``u``.
    """

    d: jax.Array
    L: jax.Array
    F: jax.Array
    p: jax.Array
    r: jax.Array
    frame: FrameValue


def project(
    model,
    path: FramedPath,
    q: jax.Array,
    u: jax.Array,
    udot: jax.Array,
    side: Side = "right",
) -> Projection:
    """Non-orthogonal projection of the end effector onto the path frame at ``u`` (eq. 16-20).

    Parameters
    ----------
    model
        The robot (:class:`pathfollow.robot.MobileManipulator`).
    path
        The path with its frame.
    q : jax.Array, shape (n_q,)
        Robot configuration.
    u : jax.Array, shape ()
        Path parameter of the frame origin (prescribed, not the closest point).
    udot : jax.Array, shape ()
        Path-parameter rate, so ``sdot = upsilon(u) udot``.
    side : {"right", "left"}
        At a knot, which span's frame: the one starting there or the one ending there.
    """
    fv = path.frame(u, side)
    r = path.position(u, side)
    p = end_effector(model, q)
    d = mv(fv.S.T, p - r)
    L = tmm(fv.S, jacobian_star(model, q))
    sdot = fv.speed * udot
    F = -sdot * (jnp.array([1.0, 0.0, 0.0]) + mv(fv.W, d))
    return Projection(d, L, F, p, r, fv)


def pseudo_inverse_solve(L: jax.Array, v: jax.Array, damping: jax.Array) -> jax.Array:
    """``L^T (L L^T + damping^2 I)^-1 v``: the Moore-Penrose (damping = 0) or damped solution.

    Parameters
    ----------
    L : jax.Array, shape (3, n_z)
    v : jax.Array, shape (3,)
    damping : jax.Array, shape ()
    """
    llt = mm(L, L.T) + damping**2 * jnp.eye(L.shape[0])
    return mv(L.T, cholesky_solve(llt, v))
