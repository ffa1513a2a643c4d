"""Unconstrained Lagrangian dynamics of a description, by autodiff (paper eq. 13).

``Q(q) qddot + C(q, qdot) qdot + D(q) = A^T lambda + B u`` with

* ``Q`` the Hessian in ``qdot`` of the kinetic energy
  ``T = sum_b 1/2 m_b |v_b|^2 + 1/2 omega_b^T I_b omega_b`` (``omega_b`` in body axes),
  as the description provides it (:meth:`MobileManipulator.mass_matrix`),
* ``C`` from the Christoffel symbols of ``Q``, so that ``Qdot - 2 C`` is skew-symmetric,
* ``D = grad V``, and ``B = blockdiag(B_p, I_m)``.

All functions are pure and take the description first, so they jit and vmap with the
model either closed over or passed as a pytree argument.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pathfollow.robot.description import MobileManipulator


def kinetic_energy(model: MobileManipulator, q: jax.Array, qdot: jax.Array) -> jax.Array:
    """Kinetic energy ``T(q, qdot)`` of the description, shape ()."""
    return model.kinetic_energy(q, qdot)


def mass_matrix(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """Inertia matrix ``Q(q) = d^2 T / d qdot^2`` (eq. 13), shape (n_q, n_q)."""
    return model.mass_matrix(q)


def christoffel_matrix(dQ: jax.Array, qdot: jax.Array) -> jax.Array:
    """``C`` from the Christoffel symbols of the first kind, given ``dQ = dQ/dq``.

    ``C_ij = sum_k 1/2 (d_k Q_ij + d_j Q_ik - d_i Q_jk) qdot_k``. With ``Qdot = dQ qdot`` and
    ``M_ij = sum_k d_j Q_ik qdot_k`` this is ``C = (Qdot + M - M^T) / 2``, so
    ``Qdot - 2 C = M^T - M`` is skew-symmetric.

    Parameters
    ----------
    dQ : jax.Array, shape (n_q, n_q, n_q)
        ``dQ[i, j, k] = d Q_ij / d q_k``.
    qdot : jax.Array, shape (n_q,)

    Returns
    -------
    jax.Array, shape (n_q, n_q)
    """
    q_dot = (dQ * qdot).sum(axis=-1)
    m = (dQ * qdot[None, :, None]).sum(axis=1)
    return 0.5 * (q_dot + m - m.T)


def coriolis_matrix(model: MobileManipulator, q: jax.Array, qdot: jax.Array) -> jax.Array:
    """Coriolis/centrifugal matrix ``C(q, qdot)`` from Christoffel symbols, shape (n_q, n_q)."""
    dQ = jax.jacfwd(mass_matrix, argnums=1)(model, q)
    return christoffel_matrix(dQ, qdot)


def gravity_vector(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """``D(q) = dV/dq`` (eq. 13), shape (n_q,)."""
    return jax.grad(model.potential)(q)


def input_matrix(model: MobileManipulator, q: jax.Array) -> jax.Array:
    """``B(q) = blockdiag(B_p(q_p), I_m)`` (eq. 13), shape (n_q, n_eta + n_m)."""
    b_p = model.platform_B(q[: model.n_p])
    return jax.scipy.linalg.block_diag(b_p, jnp.eye(model.n_m, dtype=b_p.dtype))


def full_dynamics(
    model: MobileManipulator, q: jax.Array, qdot: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``Q(q)``, ``C(q, qdot)`` and ``D(q)`` of the unconstrained model (eq. 13).

    Parameters
    ----------
    q, qdot : jax.Array, shape (n_q,)

    Returns
    -------
    Q : jax.Array, shape (n_q, n_q)
    C : jax.Array, shape (n_q, n_q)
    D : jax.Array, shape (n_q,)
    """
    Q, dQ = mass_matrix_and_derivative(model, q)
    return Q, christoffel_matrix(dQ, qdot), gravity_vector(model, q)


def mass_matrix_and_derivative(
    model: MobileManipulator, q: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """``Q(q)`` and ``dQ/dq`` (shape (n, n, n)) from one forward-mode sweep."""

    def f(x: jax.Array) -> tuple[jax.Array, jax.Array]:
        Q = mass_matrix(model, x)
        return Q, Q

    dQ, Q = jax.jacfwd(f, has_aux=True)(q)
    return Q, dQ
