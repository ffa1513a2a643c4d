"""The two-layer control law (paper §6): kinematic (eq. 26) and dynamic (eq. 27)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pathfollow.control.projection import Projection, pseudo_inverse_solve


def kinematic_law(
    proj: Projection,
    d_des: jax.Array,
    d_des_dot: jax.Array,
    Kk: jax.Array,
    damping: jax.Array,
) -> jax.Array:
    """Reference velocities ``z_ref = L# (ddot_d + K_k e_d - F)`` (eq. 26).

    With ``z = z_ref`` the path error obeys ``edot_d = -K_k e_d`` (eq. 28).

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

    Returns
    -------
    jax.Array, shape (n_z,)
    """
    e_d = d_des - proj.d
    return pseudo_inverse_solve(proj.L, d_des_dot + Kk * e_d - proj.F, damping)


def dynamic_law(
    Q: jax.Array,
    C: jax.Array,
    D: jax.Array,
    B: jax.Array,
    CK: jax.Array,
    z: jax.Array,
    z_ref: jax.Array,
    zdot_ref: jax.Array,
    Kd: jax.Array,
) -> jax.Array:
    """Model-based torques (eq. 27).

    ``u = B*^-1 (Q* zdot_ref + C* z_ref + D* - K_d e_z - C_K* e_z)``.

    Parameters
    ----------
    Q, C, B, CK : jax.Array, shape (n_z, n_z)
        Reduced inertia, Coriolis, input and correction matrices (eq. 14-15).
    D : jax.Array, shape (n_z,)
        Reduced gravity vector.
    z, z_ref, zdot_ref : jax.Array, shape (n_z,)
        Velocities, their reference and its time derivative.
    Kd : jax.Array, shape (n_z,)
        Diagonal of ``K_d``.

    Returns
    -------
    jax.Array, shape (n_z,)
    """
    e_z = z - z_ref
    rhs = Q @ zdot_ref + C @ z_ref + D - Kd * e_z - CK @ e_z
    return jnp.linalg.solve(B, rhs)
