"""The model's Q, C, D, B and the reduction (eq. 12-15) against independent references."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pathfollow.robot import (
    G_f,
    UnicycleRPRParams,
    kinetic_energy,
    mass_matrix,
    reduced_dynamics,
    reduced_mass_matrix,
    unicycle_rpr,
)

# -- independent numpy transcriptions of reference-robot.md ---------------------------------


def qdot_reference(p: UnicycleRPRParams, q: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Rolling without slipping, written out from reference-robot.md."""
    r, b = p.wheel_radius, p.half_track
    w_r, w_l = z[..., 0], z[..., 1]
    th = q[..., 2]
    v = r / 2 * (w_r + w_l)
    return np.stack(
        [
            v * np.cos(th),
            v * np.sin(th),
            r / (2 * b) * (w_r - w_l),
            z[..., 2],
            z[..., 3],
            z[..., 4],
        ],
        axis=-1,
    )


def kinetic_reference(p: UnicycleRPRParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """2T of reference-robot.md, halved."""
    th, q1, q3 = q[..., 2], q[..., 3], q[..., 5]
    xd, yd, thd, q1d, q2d, q3d = (qd[..., i] for i in range(6))
    l, l3 = p.mount_offset, p.link3_length
    psi, psid = th + q1, thd + q1d
    v_m = np.stack([xd - l * np.sin(th) * thd, yd + l * np.cos(th) * thd, 0 * xd], axis=-1)
    ez_q2 = np.stack([0 * xd, 0 * xd, q2d], axis=-1)
    tip_rate = np.stack(
        [
            np.cos(q3) * q3d * np.cos(psi) - np.sin(q3) * np.sin(psi) * psid,
            np.cos(q3) * q3d * np.sin(psi) + np.sin(q3) * np.cos(psi) * psid,
            -np.sin(q3) * q3d,
        ],
        axis=-1,
    )
    v_c3 = v_m + ez_q2 + l3 / 2 * tip_rate

    def sq(v: np.ndarray) -> np.ndarray:
        return np.sum(v * v, axis=-1)

    two_t = (
        p.platform_mass * (xd**2 + yd**2)
        + p.platform_inertia * thd**2
        + p.link1_mass * sq(v_m)
        + (p.link1_inertia + p.link2_inertia) * psid**2
        + p.link2_mass * sq(v_m + ez_q2)
        + p.link3_mass * sq(v_c3)
        + p.link3_mass * l3**2 / 12 * (psid**2 * np.sin(q3) ** 2 + q3d**2)
    )
    return two_t / 2


def gravity_reference(p: UnicycleRPRParams, q: np.ndarray) -> np.ndarray:
    """grad V, V = g (m2 (h + q2) + m3 (h + q2 + l3/2 cos q3))."""
    g = p.gravity
    zero = 0 * q[..., 0]
    return np.stack(
        [
            zero,
            zero,
            zero,
            zero,
            zero + g * (p.link2_mass + p.link3_mass),
            -g * p.link3_mass * p.link3_length / 2 * np.sin(q[..., 5]),
        ],
        axis=-1,
    )


# -- tests -----------------------------------------------------------------------------------


def test_kinetic_energy_matches_reference_robot_md(model, fns, states):
    q, z = states
    qd = qdot_reference(model.params, q, z)
    np.testing.assert_allclose(np.asarray(fns.G_f(model, q) @ z[..., None])[..., 0], qd, atol=1e-14)
    Q, _, D = fns.full(model, q, qd)
    t_model = 0.5 * np.einsum("ni,nij,nj->n", qd, np.asarray(Q), qd)
    t_ref = kinetic_reference(model.params, q, qd)
    np.testing.assert_allclose(t_model, t_ref, rtol=1e-12, atol=0)
    np.testing.assert_allclose(
        np.asarray(D), gravity_reference(model.params, q), rtol=0, atol=1e-12
    )


def test_kinetic_energy_with_other_parameters():
    params = UnicycleRPRParams(
        platform_mass=41.0, mount_offset=-0.35, link3_length=1.3, link2_inertia=0.3, gravity=0.0
    )
    q, z = np.random.default_rng(5).normal(size=(2, 6))[0], np.random.default_rng(6).normal(size=5)
    qd = qdot_reference(params, q, z)
    for closed in (True, False):
        model = unicycle_rpr(params, closed_form=closed)
        t_model = float(jax.jit(kinetic_energy)(model, jnp.asarray(q), jnp.asarray(qd)))
        assert t_model == pytest.approx(float(kinetic_reference(params, q, qd)), rel=1e-12)


def test_mass_matrix_is_the_hessian_of_the_body_kinetic_energy(states):
    model = unicycle_rpr(closed_form=False)
    hess = jax.jit(jax.vmap(lambda q: jax.hessian(model.kinetic_energy, argnums=1)(q, 0 * q)))
    q, _ = states
    np.testing.assert_allclose(
        np.asarray(jax.jit(jax.vmap(lambda q: mass_matrix(model, q)))(q)),
        np.asarray(hess(q)),
        rtol=0,
        atol=1e-12,
    )


def test_closed_form_and_body_models_agree(models, fns, states):
    q, z = states
    a = fns.reduced(models["closed"], q, z)
    b = fns.reduced(models["bodies"], q, z)
    for name, x, y in zip(a._fields, a, b, strict=True):
        scale = max(1.0, float(np.max(np.abs(y))))
        assert np.max(np.abs(np.asarray(x) - np.asarray(y))) <= 1e-12 * scale, name
    qd = q[::-1]
    for x, y in zip(
        fns.full(models["closed"], q, qd), fns.full(models["bodies"], q, qd), strict=True
    ):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=0, atol=1e-11)


def test_reduced_inertia_symmetric_positive_definite_and_unit_input(model, fns, states):
    q, z = states
    r = fns.reduced(model, q, z)
    Q = np.asarray(r.Q)
    np.testing.assert_allclose(Q, np.swapaxes(Q, 1, 2), rtol=0, atol=1e-13)
    eig = np.linalg.eigvalsh(Q)
    assert eig.min() > 0.0
    np.testing.assert_allclose(np.asarray(r.B), np.broadcast_to(np.eye(5), r.B.shape), atol=1e-14)


def test_reduced_inertia_smallest_eigenvalue_as_documented(model, fns):
    # reference-robot.md: "the smallest eigenvalue of Q* is about 0.08" at the paper's q0.
    q0 = np.array([[0.0, 0.0, np.pi / 2, np.pi / 4, 1.0, np.pi / 2]])
    lam = np.linalg.eigvalsh(np.asarray(fns.Qstar(model, q0))[0])
    assert 0.07 < lam.min() < 0.1


def _q_star_dot_one(model, q, z):
    return jax.jvp(lambda x: reduced_mass_matrix(model, x), (q,), (G_f(model, q) @ z,))[1]


_q_star_dot = jax.jit(jax.vmap(_q_star_dot_one, in_axes=(None, 0, 0)))


def _q_star_dot_independent(model, q: np.ndarray, z: np.ndarray) -> np.ndarray:
    """d/dt Q*(q(t)) along qdot = G_f z by jvp, computed here rather than in the library."""
    return np.asarray(_q_star_dot(model, q, z))


def test_c_star_satisfies_eq15_and_ck_vanishes(model, fns, states):
    q, z = states
    r = fns.reduced(model, q, z)
    q_star_dot = _q_star_dot_independent(model, q, z)
    c, ck = np.asarray(r.C), np.asarray(r.CK)
    total = c + ck
    eq15 = total + np.swapaxes(total, 1, 2)
    assert np.max(np.abs(q_star_dot - eq15)) <= 1e-10
    # The substantive part: with Christoffel symbols, C* + C*^T alone already equals Qdot*.
    ck_max = float(np.max(np.abs(ck)))
    print(f"max |C_K*| over {len(q)} random states: {ck_max:.3e}")
    assert np.max(np.abs(q_star_dot - c - np.swapaxes(c, 1, 2))) <= 1e-10
    assert ck_max <= 1e-12


def test_q_star_dot_matches_finite_differences(model, fns, states):
    q, z = states[0][:10], states[1][:10]
    h = 1e-5
    q_dot_ad = _q_star_dot_independent(model, q, z)
    v = np.einsum("nij,nj->ni", np.asarray(fns.G_f(model, q)), z)
    fd = (np.asarray(fns.Qstar(model, q + h * v)) - np.asarray(fns.Qstar(model, q - h * v))) / (
        2 * h
    )
    np.testing.assert_allclose(q_dot_ad, fd, rtol=0, atol=1e-7)


def test_christoffel_c_makes_qdot_minus_2c_skew_and_obeys_lagrange(model, fns, states):
    q, _z = states
    qd = np.random.default_rng(1).normal(0.0, 2.0, size=q.shape)  # any qdot, not only G_f z
    _Q, C, _ = (np.asarray(a) for a in fns.full(model, q, qd))

    def rates(q, qd):
        q_dot = jax.jvp(lambda x: mass_matrix(model, x), (q,), (qd,))[1]
        grad_t = jax.grad(kinetic_energy, argnums=1)(model, q, qd)
        return q_dot, grad_t

    q_dot, grad_t = (np.asarray(a) for a in jax.jit(jax.vmap(rates))(q, qd))
    n = q_dot - 2 * C
    assert np.max(np.abs(n + np.swapaxes(n, 1, 2))) <= 1e-11
    # Euler-Lagrange: C qdot = Qdot qdot - dT/dq.
    c_qd = np.einsum("nij,nj->ni", C, qd)
    np.testing.assert_allclose(
        c_qd, np.einsum("nij,nj->ni", q_dot, qd) - grad_t, rtol=0, atol=1e-11
    )


def test_jacobian_star_matches_finite_differences_of_p(model, fns, states):
    q, z = states
    h = 1e-6
    v = np.einsum("nij,nj->ni", np.asarray(fns.G_f(model, q)), z)
    fd = (np.asarray(fns.p(model, q + h * v)) - np.asarray(fns.p(model, q - h * v))) / (2 * h)
    jz = np.einsum("nij,nj->ni", np.asarray(fns.J(model, q)), z)
    np.testing.assert_allclose(jz, fd, rtol=0, atol=1e-8)


def test_end_effector_formula(model, fns, states):
    q, _ = states
    p = model.params
    x, y, th, q1, q2, q3 = q.T
    psi = th + q1
    expected = np.column_stack(
        [
            x + p.mount_offset * np.cos(th) + p.link3_length * np.sin(q3) * np.cos(psi),
            y + p.mount_offset * np.sin(th) + p.link3_length * np.sin(q3) * np.sin(psi),
            p.mount_height + q2 + p.link3_length * np.cos(q3),
        ]
    )
    np.testing.assert_allclose(np.asarray(fns.p(model, q)), expected, rtol=0, atol=1e-14)
    # The paper's initial state (reference-robot.md): p(q0) ~ (-0.566, 0.766, 1.3).
    q0 = jnp.array([0.0, 0.0, np.pi / 2, np.pi / 4, 1.0, np.pi / 2])
    np.testing.assert_allclose(
        np.asarray(fns.p(model, q0[None]))[0], [-0.566, 0.766, 1.3], atol=1e-3
    )


def test_forward_dynamics_solves_eq14(model, fns, states):
    q, z = states
    u = np.random.default_rng(2).normal(size=z.shape) * 10
    qdot, zdot = (np.asarray(a) for a in fns.forward(model, q, z, u))
    r = fns.reduced(model, q, z)
    Q, C, D, B = (np.asarray(a) for a in r[:4])
    residual = np.einsum("nij,nj->ni", Q, zdot) + np.einsum("nij,nj->ni", C, z) + D
    np.testing.assert_allclose(residual, np.einsum("nij,nj->ni", B, u), rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdot, qdot_reference(model.params, q, z), rtol=0, atol=1e-14)


def test_model_is_a_pytree_argument_and_parameters_matter(fns, states):
    q, _z = states
    light = unicycle_rpr(UnicycleRPRParams(platform_mass=10.0))
    heavy = unicycle_rpr(UnicycleRPRParams(platform_mass=60.0))
    a = np.asarray(fns.Qstar(light, q[:3]))
    b = np.asarray(fns.Qstar(heavy, q[:3]))
    assert np.all(np.abs(b - a)[:, :2, :2] > 1e-3)
    # Closed over and jitted directly gives the same numbers as the batched pytree call.
    direct = jax.jit(lambda q: reduced_mass_matrix(heavy, q))(q[0])
    np.testing.assert_allclose(np.asarray(direct), b[0], rtol=0, atol=1e-14)


def test_reduced_dynamics_closed_over_equals_pytree_argument(models, fns, states):
    q, z = states
    model = models["closed"]
    closed_over = jax.jit(lambda q, z: reduced_dynamics(model, q, z))(q[7], z[7])
    batched = fns.reduced(model, q[7:8], z[7:8])
    for x, y in zip(closed_over, batched, strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y)[0], rtol=0, atol=1e-14)
