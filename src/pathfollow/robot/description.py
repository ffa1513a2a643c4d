"""The description of a type-(nh,h) mobile manipulator (paper §3).

A description holds parameters only and answers geometric questions about a configuration
``q = (q_p, q_m)``: the platform's constraint matrix ``G(q_p)`` (eq. 10) and input matrix
``B_p``, the pose (centre-of-mass position and orientation) of every rigid body, the bodies'
masses and body-frame inertias, gravity and the guidance point ``p(q)``. From the bodies it
derives its energies: the kinetic energy ``T(q, qdot)``, its Hessian ``Q(q)`` and the
potential ``V(q)``. A description may override those three with closed forms (equal by
test), which is what :class:`pathfollow.robot.reference_robot.UnicycleRPRClosedForm` does
for speed. Everything else (``C``, ``D``, the reduction of eq. 14) is derived by autodiff
in :mod:`pathfollow.robot.dynamics` and :mod:`pathfollow.robot.reduction`.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp

from pathfollow.small_linalg import mm, tmm


def _vee(skew: jax.Array) -> jax.Array:
    """Axial vector of (a batch of) skew matrices, shape (..., 3)."""
    return jnp.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]], axis=-1)


class MobileManipulator(eqx.Module):
    """Abstract description of a non-holonomic platform carrying a holonomic arm.

    ``q`` has ``n_q = n_p + n_m`` entries (platform first), the auxiliary velocity
    ``z = (eta, qdot_m)`` has ``n_z = n_eta + n_m`` (eq. 12), so ``qdot = G_f(q) z``.

    Subclasses set the class variables ``n_p``, ``n_eta``, ``n_m`` and implement the
    abstract methods. They must be pure JAX functions of ``q`` so that the model can be
    jitted, vmapped and differentiated to any order.
    """

    n_p: eqx.AbstractClassVar[int]
    n_eta: eqx.AbstractClassVar[int]
    n_m: eqx.AbstractClassVar[int]

    @property
    def n_q(self) -> int:
        """Number of generalized coordinates ``p + m``."""
        return self.n_p + self.n_m

    @property
    def n_z(self) -> int:
        """Number of auxiliary velocities ``n + m`` (eq. 12)."""
        return self.n_eta + self.n_m

    @abc.abstractmethod
    def platform_G(self, q_p: jax.Array) -> jax.Array:
        """Constraint (driftless system) matrix ``G(q_p)``: ``qdot_p = G eta`` (eq. 10).

        Parameters
        ----------
        q_p : jax.Array, shape (n_p,)

        Returns
        -------
        jax.Array, shape (n_p, n_eta)
            Its columns span the null space of the Pfaffian ``A(q_p)`` (eq. 9).
        """

    @abc.abstractmethod
    def platform_B(self, q_p: jax.Array) -> jax.Array:
        """Platform input matrix ``B_p(q_p)``: generalized forces ``B_p u_p`` (eq. 13).

        Parameters
        ----------
        q_p : jax.Array, shape (n_p,)

        Returns
        -------
        jax.Array, shape (n_p, n_eta)
        """

    @abc.abstractmethod
    def body_poses(self, q: jax.Array) -> tuple[jax.Array, jax.Array]:
        """World pose of every rigid body's centre of mass.

        Parameters
        ----------
        q : jax.Array, shape (n_q,)

        Returns
        -------
        positions : jax.Array, shape (n_b, 3)
            Centre-of-mass positions in the world frame.
        rotations : jax.Array, shape (n_b, 3, 3)
            Body-to-world rotation matrices (columns are the body axes).
        """

    @abc.abstractmethod
    def body_inertias(self) -> tuple[jax.Array, jax.Array]:
        """Mass and body-frame inertia about the centre of mass of every body.

        Returns
        -------
        masses : jax.Array, shape (n_b,)
        inertias : jax.Array, shape (n_b, 3, 3)
            Symmetric positive semi-definite, in the body axes of :meth:`body_poses`.
        """

    @abc.abstractmethod
    def gravity(self) -> jax.Array:
        """Gravitational acceleration in the world frame, shape (3,)."""

    @abc.abstractmethod
    def guidance_point(self, q: jax.Array) -> jax.Array:
        """The guidance point ``p(q)`` (the end effector), shape (3,)."""

    def body_velocities(self, q: jax.Array, qdot: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Centre-of-mass velocities (world) and angular velocities (body axes) of all bodies.

        Parameters
        ----------
        q, qdot : jax.Array, shape (n_q,)

        Returns
        -------
        v : jax.Array, shape (n_b, 3)
        omega : jax.Array, shape (n_b, 3)
            ``omega_b = vee(R_b^T Rdot_b)``.
        """
        (_, rot), (v, rot_dot) = jax.jvp(self.body_poses, (q,), (qdot,))
        return v, _vee(tmm(rot, rot_dot))

    def kinetic_energy(self, q: jax.Array, qdot: jax.Array) -> jax.Array:
        """``T = sum_b 1/2 m_b |v_b|^2 + 1/2 omega_b^T I_b omega_b``, shape ().

        Parameters
        ----------
        q, qdot : jax.Array, shape (n_q,)
        """
        v, omega = self.body_velocities(q, qdot)
        masses, inertias = self.body_inertias()
        spin = (omega[:, :, None] * inertias * omega[:, None, :]).sum((1, 2))
        return 0.5 * jnp.sum(masses * jnp.sum(v * v, axis=-1) + spin)

    def mass_matrix(self, q: jax.Array) -> jax.Array:
        """Inertia matrix ``Q(q) = d^2 T / d qdot^2`` (eq. 13), shape (n_q, n_q).

        ``T`` is a quadratic form in ``qdot``, so its Hessian equals
        ``sum_b m_b Jv_b^T Jv_b + Jw_b^T I_b Jw_b`` with the body Jacobians obtained by
        pushing unit velocities through :meth:`body_velocities`: ``n_q`` forward passes and
        no reverse pass, a smaller graph for the higher derivatives taken later.
        """
        n = q.shape[0]
        jv, jw = jax.vmap(lambda e: self.body_velocities(q, e), out_axes=-1)(
            jnp.eye(n, dtype=q.dtype)
        )
        masses, inertias = self.body_inertias()
        translational = (masses[:, None, None, None] * jv[..., :, None] * jv[..., None, :]).sum(
            (0, 1)
        )
        rotational = (jw[..., :, None] * mm(inertias, jw)[..., None, :]).sum((0, 1))
        return translational + rotational

    def potential(self, q: jax.Array) -> jax.Array:
        """Potential energy ``V(q) = -sum_b m_b g . c_b(q)`` (gravity only), shape ().

        Subclasses may add springs etc. by overriding.
        """
        positions, _ = self.body_poses(q)
        masses, _ = self.body_inertias()
        return -jnp.sum(masses * (positions * self.gravity()).sum(axis=-1))
