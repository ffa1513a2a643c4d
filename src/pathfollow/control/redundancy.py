"""Redundancy resolution for the kinematic law: a weighted pseudo-inverse and a null-space
descent of a secondary objective.

The path constraint ``L z = v`` (eq. 26, ``v = ddot_d + K_k e_d - F``) fixes three of the
``n_z`` velocities; the other ``n_z - 3`` are free. The paper takes the minimum-norm
solution ``L^T (L L^T)^-1 v``. With a weight ``W = diag(w)`` per velocity and a preferred
velocity ``zeta``,

    z_ref = L#_W v + (I - L#_W L) zeta,     L#_W = W^-1 L^T (L W^-1 L^T)^-1,

still satisfies ``L z_ref = v`` exactly (the second term lies in the null space of ``L``),
so ``edot_d = -K_k e_d`` (eq. 28) holds unchanged, and among the solutions it minimizes
``(z - zeta)^T W (z - zeta)``. ``zeta = -k W^-1 G_f^T grad H(q)`` descends a secondary
objective ``H`` of the configuration (gradient projection, Liégeois 1977):

* **posture**: ``1/2 sum_i c_i (q_i - q_i^pref)^2`` over the arm joints;
* **joint limits**: ``c_l / (2 n) sum_i ((q_i - mid_i) / (upper_i - lower_i))^2`` over the
  arm joints with finite limits (the model's, from its URDF);
* **manipulability**: ``-c_m log det(J_m J_m^T)``, ``J_m = dp/dq_m`` the arm's own
  Jacobian: it grows without bound at the arm's singular poses (for the reference robot
  the stretched pose, link 3 horizontal).

Everything is a JAX function of ``q``: the exact ``zdot_ref`` (``jax.jvp`` of the law)
differentiates through ``grad H``, so it stays exact.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from pathfollow.robot.reduction import G_f
from pathfollow.small_linalg import mv

#: Keeps ``log det(J_m J_m^T)`` finite at an exactly singular pose.
_MANIPULABILITY_FLOOR = 1e-12


class Redundancy(eqx.Module):
    """Weights and secondary objective of the kinematic law (see the module docstring).

    Attributes
    ----------
    weights : jax.Array, shape (n_z,)
        ``W``'s diagonal: a larger weight makes that velocity costlier.
    gain : jax.Array, shape ()
        ``k`` (1/s) of the null-space descent.
    posture, posture_weights : jax.Array, shape (n_m,)
        Preferred arm joint values and their weights ``c_i`` (0: that joint is free).
    joint_limits : jax.Array, shape ()
        ``c_l``, the weight of the joint-limit objective.
    lower, upper : jax.Array, shape (n_m,)
        The arm joints' limits (finite where ``limited``).
    limited : jax.Array, shape (n_m,)
        1 where both limits are finite, else 0.
    manipulability : jax.Array, shape ()
        ``c_m``, the weight of the singularity-avoidance objective.
    """

    weights: jax.Array
    gain: jax.Array
    posture: jax.Array
    posture_weights: jax.Array
    joint_limits: jax.Array
    lower: jax.Array
    upper: jax.Array
    limited: jax.Array
    manipulability: jax.Array

    def objective(self, model, q: jax.Array) -> jax.Array:
        """The secondary objective ``H(q)``, shape ()."""
        q_m = q[model.n_p :]
        h = 0.5 * jnp.sum(self.posture_weights * (q_m - self.posture) ** 2)
        span = jnp.where(self.limited > 0, self.upper - self.lower, 1.0)
        mid = jnp.where(self.limited > 0, 0.5 * (self.upper + self.lower), 0.0)
        scaled = self.limited * ((q_m - mid) / span) ** 2
        h = h + self.joint_limits * 0.5 * jnp.sum(scaled) / q_m.shape[0]
        return h + self.manipulability * arm_singularity(model, q)

    def descent(self, model, q: jax.Array) -> jax.Array:
        """``zeta = -k W^-1 G_f(q)^T grad H(q)``, shape (n_z,)."""
        grad = jax.grad(lambda x: self.objective(model, x))(q)
        return -self.gain * mv(G_f(model, q).T, grad) / self.weights


def arm_manipulability(model, q: jax.Array) -> jax.Array:
    """``det(J_m J_m^T)``: the squared manipulability of the arm alone, shape ().

    ``J_m = dp/dq_m`` (3, n_m). Zero at the arm's singular poses (where it cannot move
    the end effector in some direction without the platform).
    """
    n_p = model.n_p

    def p_of_arm(q_m: jax.Array) -> jax.Array:
        return model.guidance_point(jnp.concatenate([q[:n_p], q_m]))

    j_m = jax.jacfwd(p_of_arm)(q[n_p:])
    return jnp.linalg.det(j_m @ j_m.T)


def arm_singularity(model, q: jax.Array) -> jax.Array:
    """``-log(det(J_m J_m^T) + floor)``: large near the arm's singular poses, shape ()."""
    return -jnp.log(arm_manipulability(model, q) + _MANIPULABILITY_FLOOR)


def redundant_solve(
    L: jax.Array, v: jax.Array, weights: jax.Array, zeta: jax.Array, damping: jax.Array
) -> jax.Array:
    """``W^-1 L^T A^-1 v + zeta - W^-1 L^T A^-1 L zeta`` with ``A = L W^-1 L^T + damping^2 I``.

    With ``damping = 0`` this is ``L#_W v + (I - L#_W L) zeta`` and ``L z = v`` exactly;
    with unit weights and ``zeta = 0`` it is the paper's ``L^T (L L^T)^-1 v``.

    Parameters
    ----------
    L : jax.Array, shape (3, n_z)
    v : jax.Array, shape (3,)
    weights, zeta : jax.Array, shape (n_z,)
    damping : jax.Array, shape ()

    Returns
    -------
    jax.Array, shape (n_z,)
    """
    w_inv = 1.0 / weights
    lw = L * w_inv[None, :]
    a = lw @ L.T + damping**2 * jnp.eye(L.shape[0], dtype=L.dtype)
    rhs = jnp.stack([v, mv(L, zeta)], axis=1)
    x = jnp.linalg.solve(a, rhs)
    return w_inv * mv(L.T, x[:, 0]) + zeta - w_inv * mv(L.T, x[:, 1])
