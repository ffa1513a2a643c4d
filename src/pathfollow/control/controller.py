"""The path-following controller: path + frame, robot model, references and gains.

Immutable (an equinox Module), so it can be passed into compiled functions, vmapped over
gains or initial states, and differentiated. Per-run state (q, z, u) is kept apart.
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

from pathfollow.control.laws import dynamic_torques, kinematic_law
from pathfollow.control.projection import Projection, project
from pathfollow.control.redundancy import Redundancy
from pathfollow.control.references import Reference
from pathfollow.geometry.bspline import Side
from pathfollow.geometry.frames import FramedPath
from pathfollow.robot import G_f
from pathfollow.small_linalg import mv

ZDOT_REF_MODES: tuple[str, ...] = ("exact", "backward-difference")


class Gains(eqx.Module):
    """Controller gains (diagonals) and the pseudo-inverse damping.

    Attributes
    ----------
    Kk : jax.Array, shape (3,)
        Kinematic gains ``K_k``.
    Kd : jax.Array, shape (n_z,)
        Dynamic gains ``K_d``.
    damping : jax.Array, shape ()
        0: Moore-Penrose ``L#`` (the paper); > 0: damped least squares.
    """

    Kk: jax.Array
    Kd: jax.Array
    damping: jax.Array


class ControlOutput(NamedTuple):
    """Everything the controller computed at one instant.

    Attributes
    ----------
    u : jax.Array, shape (n_z,)
        Torques/forces (eq. 27).
    z_ref, zdot_ref : jax.Array, shape (n_z,)
        Reference velocities (eq. 26) and their time derivative.
    d_des : jax.Array, shape (3,)
        Desired position in the path frame.
    proj : Projection
        ``d``, ``L``, ``F``, ``p``, ``r`` and the frame.
    """

    u: jax.Array
    z_ref: jax.Array
    zdot_ref: jax.Array
    d_des: jax.Array
    proj: Projection


class PathFollowingController(eqx.Module):
    """Two-layer non-orthogonal Serret-Frenet path-following controller (paper §6).

    ``redundancy`` (optional) replaces the law's minimum-norm pseudo-inverse by a weighted
    one plus a null-space descent (:mod:`pathfollow.control.redundancy`); None is the
    paper's law exactly.
    """

    model: eqx.Module
    path: FramedPath
    reference: Reference
    gains: Gains
    redundancy: Redundancy | None = None

    def z_ref(
        self, q: jax.Array, u: jax.Array, t: jax.Array, side: Side = "right"
    ) -> tuple[jax.Array, tuple]:
        """Kinematic law z_ref(q, u, t) (eq. 26) and what it was computed from.

        ``side`` picks the frame's one-sided limit at a knot (see
        :func:`~pathfollow.control.projection.project`).

        Returns
        -------
        z_ref : jax.Array, shape (n_z,)
        aux : tuple
            ``(Projection, d_des)``.
        """
        ref = self.reference
        proj = project(self.model, self.path, q, u, ref.udot(t), side)
        d_des = ref.d_des(t)
        weights = zeta = None
        if self.redundancy is not None:
            weights = self.redundancy.weights
            zeta = ref.start_blend(t) * self.redundancy.descent(self.model, q)
        zr = kinematic_law(
            proj, d_des, ref.d_des_dot(t), self.gains.Kk, self.gains.damping, weights, zeta
        )
        return zr, (proj, d_des)

    def zdot_ref_exact(
        self, q: jax.Array, z: jax.Array, u: jax.Array, t: jax.Array
    ) -> tuple[jax.Array, jax.Array, tuple]:
        """z_ref and its total time derivative along the motion, by ``jax.jvp``.

        The tangent is ``(qdot, udot, 1) = (G_f(q) z, udot(t), 1)``: no finite differences.

        Returns
        -------
        z_ref, zdot_ref : jax.Array, shape (n_z,)
        aux : tuple
            ``(Projection, d_des)``.
        """
        tangent = (mv(G_f(self.model, q), z), self.reference.udot(t), jnp.ones_like(t))
        (zr, aux), (zrd, _) = jax.jvp(self.z_ref, (q, u, t), tangent)
        return zr, zrd, aux

    def control(
        self,
        t: jax.Array,
        q: jax.Array,
        z: jax.Array,
        u: jax.Array,
        zdot_ref: jax.Array | None = None,
    ) -> ControlOutput:
        """Torques at one instant (eq. 26-27) and what they were computed from.

        Parameters
        ----------
        t : jax.Array, shape ()
        q : jax.Array, shape (n_q,)
        z : jax.Array, shape (n_z,)
        u : jax.Array, shape ()
            Path parameter.
        zdot_ref : jax.Array, shape (n_z,), optional
            Supplied by a digital controller (backward difference); exact when omitted.
        """
        if zdot_ref is None:
            zr, zrd, (proj, d_des) = self.zdot_ref_exact(q, z, u, t)
        else:
            zr, (proj, d_des) = self.z_ref(q, u, t)
            zrd = zdot_ref
        tau = dynamic_torques(self.model, q, z, zr, zrd, self.gains.Kd)
        return ControlOutput(tau, zr, zrd, d_des, proj)

    def torques(
        self,
        t: jax.Array,
        q: jax.Array,
        z: jax.Array,
        u: jax.Array,
        zdot_ref: jax.Array | None = None,
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """The torques of :meth:`control` alone, for real-time use and the digital loop.

        Returns
        -------
        u, z_ref, zdot_ref : jax.Array, shape (n_z,)
        """
        out = self.control(t, q, z, u, zdot_ref)
        return out.u, out.z_ref, out.zdot_ref
