"""What every moving frame provides: its value at one parameter, and the body rate matrices.

:mod:`pathfollow.geometry.frames` (Frenet, planar, the :class:`FramedPath` interface) and
:mod:`pathfollow.geometry.bishop` both build on this module, and neither needs the other's
internals: a frame kind is any :class:`FrameEvaluator`.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import jax
import jax.numpy as jnp

from pathfollow.geometry.bspline import PathData, Side


class FrameValue(NamedTuple):
    """A frame at one parameter value.

    Attributes
    ----------
    S : jax.Array, shape (3, 3)
        Rotation whose columns are the frame's axes (T first).
    W : jax.Array, shape (3, 3)
        Skew body rate per unit arc length.
    rates : jax.Array, shape (2,)
        ``(kappa, tau)`` for Frenet and planar frames, ``(k1, k2)`` for Bishop.
    speed : jax.Array, shape ()
        Parametric speed ``upsilon = |r'|``.
    """

    S: jax.Array
    W: jax.Array
    rates: jax.Array
    speed: jax.Array


class FrameEvaluator(Protocol):
    """A frame kind: the frame at ``u`` from the path and the kind's set-up data.

    Must be pure JAX (jitted, vmapped and differentiated inside the compiled loop).
    """

    def __call__(
        self, data: PathData, extra: jax.Array, u: jax.Array, side: Side = "right"
    ) -> FrameValue:
        """Evaluate the frame.

        Parameters
        ----------
        data
            The curve.
        extra
            What the kind computed at set-up (empty for kinds that need nothing).
        u
            Scalar path parameter.
        side
            At a knot, the span that starts there (``"right"``) or ends there (``"left"``).

        Returns
        -------
        FrameValue
        """
        ...


def frenet_w(kappa: jax.Array, tau: jax.Array) -> jax.Array:
    """Frenet body rate matrix W (eq. 6), shape (3, 3)."""
    z = jnp.zeros_like(kappa)
    return jnp.array([[z, -kappa, z], [kappa, z, -tau], [z, tau, z]])


def bishop_w(k1: jax.Array, k2: jax.Array) -> jax.Array:
    """Bishop body rate matrix W (docs/method.md, "Frames"), shape (3, 3)."""
    z = jnp.zeros_like(k1)
    return jnp.array([[z, -k1, -k2], [k1, z, z], [k2, z, z]])
