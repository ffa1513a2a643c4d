"""The two-layer control law (paper §6): kinematic (eq. 26) and dynamic (eq. 27)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pathfollow.control.projection import Projection, pseudo_inverse_solve
from pathfollow.control.redundancy import redundant_solve
from pathfollow.robot.reduction import (
    reduced_coriolis_product,
    reduced_gravity,
    reduced_input_matrix,
    reduced_mass_matrix,
)
from pathfollow.small_linalg import mv


def kinematic_law(
    proj: Projection,
    d_des: jax.Array,
    d_des_dot: jax.Array,
    Kk: jax.Array,
    damping: jax.Array,
    weights: jax.Array | None = None,
    zeta: jax.Array | None = None,
) -> jax.Array:
    """Reference velocities ``z_ref = L# (ddot_d + K_k e_d - F)`` (eq. 26).

    With ``z = z_ref`` the path error obeys ``edot_d = -K_k e_d`` (eq. 28). With ``weights``
    and ``zeta`` (redundancy resolution) ``L#`` is the weighted pseudo-inverse plus the
    null-space term ``(I - L# L) zeta``
    (:func:`~pathfollow.control.redundancy.redundant_solve`); eq. 28 still holds.

    Parameters
    ----------
    proj
        Projection at the current state (``d``, ``L``, ``F``).
    d_des, d_des_dot : jax.Array, shape (3,)
        Desired position relative to the path and its time derivative.
    Kk : jax.Array, shape (3,)
        Diagonal of ``K_k``.
    damping : jax.Array, shape ()
        0 for the Moore-Penrose pseudo-inverse ``L^T (L L^T)^-1``; > 0 for a damped one.
    weights, zeta : jax.Array, shape (n_z,), optional
        Both or neither; neither is the paper's law.

    Returns
    -------
    jax.Array, shape (n_z,)
    """
    e_d = d_des - proj.d
    v = d_des_dot + Kk * e_d - proj.F
    if weights is None:
        return pseudo_inverse_solve(proj.L, v, damping)
    return redundant_solve(proj.L, v, weights, zeta, damping)


def dynamic_torques(
    model,
    q: jax.Array,
    z: jax.Array,
    z_ref: jax.Array,
    zdot_ref: jax.Array,
    Kd: jax.Array,
) -> jax.Array:
    """Model-based torques (eq. 27) in product form.

    ``u = B*^-1 (Q* zdot_ref + C*(q, z) z_ref + D* - K_d e_z)``, ``e_z = z - z_ref``.
    ``C*`` enters only times ``z_ref``
    (:func:`~pathfollow.robot.reduction.reduced_coriolis_product`, never formed), and
    ``C_K* e_z`` is omitted: ``C_K*`` vanishes identically for models whose ``C`` comes
    from Christoffel symbols, as all of this package's do (tests check it and hold this
    form equal to eq. 27 with every matrix formed).

    Parameters
    ----------
    model
        The controller's robot model (:class:`pathfollow.robot.MobileManipulator`).
    q : jax.Array, shape (n_q,)
    z, z_ref, zdot_ref : jax.Array, shape (n_z,)
        Velocities, their reference and its time derivative.
    Kd : jax.Array, shape (n_z,)
        Diagonal of ``K_d``.

    Returns
    -------
    jax.Array, shape (n_z,)
    """
    rhs = (
        mv(reduced_mass_matrix(model, q), zdot_ref)
        + reduced_coriolis_product(model, q, z, z_ref)
        + reduced_gravity(model, q)
        - Kd * (z - z_ref)
    )
    return jnp.linalg.solve(reduced_input_matrix(model, q), rhs)


def backward_difference(
    z_ref: jax.Array, z_ref_prev: jax.Array, have_prev: jax.Array, sample_time: jax.Array
) -> jax.Array:
    """A digital controller's ``zdot_ref``: ``(z_ref(t_k) - z_ref(t_k-1)) / Ts``.

    Zero at the first sample (``have_prev`` false), where there is no previous value.
    Shared by the digital simulation and :class:`~pathfollow.control.realtime.RealTimeController`,
    so both compute the same torques.

    Parameters
    ----------
    z_ref, z_ref_prev : jax.Array, shape (n_z,)
    have_prev : jax.Array, shape (), bool or 0/1
    sample_time : jax.Array, shape ()
    """
    return jnp.where(have_prev, (z_ref - z_ref_prev) / sample_time, jnp.zeros_like(z_ref))
