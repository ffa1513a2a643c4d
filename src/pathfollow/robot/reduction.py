"""The reduced model in the auxiliary velocities ``z`` (paper eq. 12, 14, 15).

With ``G_f = blockdiag(G(q_p), I_m)`` and ``qdot = G_f z``, the constraint forces
``A^T lambda`` drop out of eq. 13 after multiplying by ``G_f^T`` (``A G = 0``):

    Q* zdot + C* z + D* = B* u                                                   (eq. 14)
    Q* = G_f^T Q G_f,  C* = G_f^T (Q Gdot_f + C G_f),  D* = G_f^T D,  B* = G_f^T B

and ``C_K* = (Qdot* - C* - C*^T) / 2`` makes ``Qdot* = (C* + C_K*) + (C* + C_K*)^T``
(eq. 15). ``Qdot*`` and ``Gdot_f`` are directional derivatives along ``qdot = G_f z``,
computed with :func:`jax.jvp`. With ``C`` from Christoffel symbols (``Qdot = C + C^T``)
``C_K*`` vanishes identically; the general formula is kept so that any description works.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.dynamics import (
    christoffel_matrix,
    gravity_vector,
    input_matrix,
    mass_matrix,
    mass_matrix_and_derivative,
)
from pathfollow.small_linalg import cholesky_solve, mm, mv, tmm


class ReducedDynamics(NamedTuple):
    """The terms of the reduced model (eq. 14-15) at one state ``(q, z)``.

    Attributes
    ----------
    Q : jax.Array, shape (n_z, n_z)
        ``Q*``, symmetric positive definite.
    C : jax.Array, shape (n_z, n_z)
        ``C*``.
    D : jax.Array, shape (n_z,)
        ``D*``.
    B : jax.Array, shape (n_z, n_z)
        ``B*`` (the identity for the reference robot).
    CK : jax.Array, shape (n_z, n_z)
        ``C_K*``.
    """

    Q: jax.Array
    C: jax.Array
    D: jax.Array
    B: jax.Array
    CK: jax.Array


def G_f(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """``G_f(q) = blockdiag(G(q_p), I_m)``, so that ``qdot = G_f z`` (eq. 12), shape (n_q, n_z)."""
    g = model.platform_G(q[: model.n_p])
    return jax.scipy.linalg.block_diag(g, jnp.eye(model.n_m, dtype=g.dtype))


def end_effector(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """The guidance point ``p(q)``, shape (3,)."""
    return model.guidance_point(q)


def jacobian_star(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """``J*(q) = [J1 G, J2] = (dp/dq) G_f`` so that ``pdot = J* z`` (eq. 12), shape (3, n_z)."""
    return mm(jax.jacfwd(model.guidance_point)(q), G_f(model, q))


def _with_armature(model: MobileManipulator, q_star: jax.Array) -> jax.Array:
    armature = model.armature()
    return q_star if armature is None else q_star + jnp.diag(armature)


def reduced_mass_matrix(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """``Q*(q) = G_f^T Q G_f + diag(armature)`` (eq. 14), shape (n_z, n_z).

    The armature (wheel spin, :meth:`MobileManipulator.armature`) is absent for the
    reference robot.
    """
    gf = G_f(model, q)
    return _with_armature(model, tmm(gf, mm(mass_matrix(model, q), gf)))


def _reduced_terms(
    model: MobileManipulator, q: jax.Array, z: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array, jax.Array]:
    """``Q*, C*, D*, B*`` and ``qdot`` at ``(q, z)``."""
    gf = G_f(model, q)
    qdot = mv(gf, z)
    gf_dot = jax.jvp(lambda x: G_f(model, x), (q,), (qdot,))[1]
    Q, dQ = mass_matrix_and_derivative(model, q)
    C = christoffel_matrix(dQ, qdot)
    q_star = _with_armature(model, tmm(gf, mm(Q, gf)))
    c_star = tmm(gf, mm(Q, gf_dot) + mm(C, gf))
    d_star = mv(gf.T, gravity_vector(model, q))
    b_star = tmm(gf, input_matrix(model, q))
    return q_star, c_star, d_star, b_star, qdot


def reduced_dynamics(model: MobileManipulator, q: jax.Array, z: jax.Array) -> ReducedDynamics:
    """All terms of the reduced model (eq. 14) and the correction ``C_K*`` (eq. 15).

    Parameters
    ----------
    model
        The description.
    q : jax.Array, shape (n_q,)
    z : jax.Array, shape (n_z,)

    Returns
    -------
    ReducedDynamics
        ``Q*, C*, D*, B*, C_K*`` with ``C_K* = (Qdot* - C* - C*^T) / 2`` and ``Qdot*`` the
        derivative of ``Q*(q)`` along ``qdot = G_f z`` (by :func:`jax.jvp`).
    """
    q_star, c_star, d_star, b_star, qdot = _reduced_terms(model, q, z)
    q_star_dot = jax.jvp(lambda x: reduced_mass_matrix(model, x), (q,), (qdot,))[1]
    c_k = 0.5 * (q_star_dot - c_star - c_star.T)
    return ReducedDynamics(q_star, c_star, d_star, b_star, c_k)


def forward_dynamics(
    model: MobileManipulator,
    q: jax.Array,
    z: jax.Array,
    u: jax.Array,
    force: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array]:
    """State derivative of the reduced model under inputs ``u`` (eq. 12, 14).

    ``zdot = Q*^-1 (B* u - C*(q, z) z - D* + G_f^T f)``, with ``C*`` only as a product
    (:func:`reduced_coriolis_product`) and one Cholesky solve: the plant of every closed
    loop. Tests hold it equal to the solve with every matrix of eq. 14 formed.

    Parameters
    ----------
    model
        The description.
    q : jax.Array, shape (n_q,)
    z : jax.Array, shape (n_z,)
    u : jax.Array, shape (n_z,)
        Inputs (wheel torques, joint torques/forces).
    force : jax.Array, shape (n_q,), optional
        External generalized force on the coordinates ``q``.

    Returns
    -------
    qdot : jax.Array, shape (n_q,)
        ``G_f(q) z``.
    zdot : jax.Array, shape (n_z,)
    """
    f = mv(reduced_input_matrix(model, q), u) - reduced_coriolis_product(model, q, z, z)
    if force is not None:
        f = f + mv(G_f(model, q).T, force)
    zdot = cholesky_solve(reduced_mass_matrix(model, q), f - reduced_gravity(model, q))
    return mv(G_f(model, q), z), zdot


_FORWARD_GRADIENT_MAX = 8


def coriolis_product(
    model: MobileManipulator, q: jax.Array, a: jax.Array, b: jax.Array
) -> jax.Array:
    """``C(q, a) b`` from Christoffel symbols without forming the (n_q, n_q, n_q) tensor.

    A description may provide its own (:meth:`MobileManipulator.coriolis_product`, e.g.
    from Newton-Euler bias accelerations); otherwise
    ``(C(q, a) b)_i = 1/2 [(DQ[a] b)_i + (DQ[b] a)_i - d_i (b^T Q(q) a)]``, where ``DQ[v]``
    is the derivative of ``Q(q)`` along ``v``: two ``jax.jvp`` and one gradient.

    Parameters
    ----------
    q, a, b : jax.Array, shape (n_q,)

    Returns
    -------
    jax.Array, shape (n_q,)
    """
    own = model.coriolis_product(q, a, b)
    if own is not None:
        return own
    return christoffel_product(model, q, a, b)


def christoffel_product(
    model: MobileManipulator, q: jax.Array, a: jax.Array, b: jax.Array
) -> jax.Array:
    """``C(q, a) b`` from the derivatives of ``Q(q)`` (the route every description has)."""

    def mass(x: jax.Array) -> jax.Array:
        return mass_matrix(model, x)

    def energy(x: jax.Array) -> jax.Array:
        return jnp.sum(b * mv(mass(x), a))

    dq_a = jax.jvp(mass, (q,), (a,))[1]
    dq_b = jax.jvp(mass, (q,), (b,))[1]
    # The gradient of one scalar: forward mode costs n_q passes of Q, reverse mode a few.
    # Measured: the reference robot (n_q = 6) is faster forward (13 vs 25 us), TIAGo
    # (n_q = 11) reverse (the Jacobian of this product 1.3 ms vs 2.4 ms).
    grad = jax.grad(energy)(q) if q.shape[0] > _FORWARD_GRADIENT_MAX else jax.jacfwd(energy)(q)
    return 0.5 * (mv(dq_a, b) + mv(dq_b, a) - grad)


def reduced_coriolis_product(
    model: MobileManipulator, q: jax.Array, z: jax.Array, w: jax.Array
) -> jax.Array:
    """``C*(q, z) w = G_f^T (Q Gdot_f w + C(q, G_f z) G_f w)`` (eq. 14) as a product, shape (n_z,).

    Equal to ``reduced_dynamics(model, q, z).C @ w``, at a fraction of the cost: the
    closed loop needs only products of ``C*`` with vectors.
    """
    gf = G_f(model, q)
    qdot = mv(gf, z)
    gf_dot_w = jax.jvp(lambda x: mv(G_f(model, x), w), (q,), (qdot,))[1]
    return mv(
        gf.T, mv(mass_matrix(model, q), gf_dot_w) + coriolis_product(model, q, qdot, mv(gf, w))
    )


def reduced_gravity(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """``D*(q) = G_f^T D(q)`` (eq. 14), shape (n_z,)."""
    return mv(G_f(model, q).T, gravity_vector(model, q))


def reduced_input_matrix(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """``B*(q) = G_f^T B(q)`` (eq. 14), shape (n_z, n_z)."""
    return tmm(G_f(model, q), input_matrix(model, q))
