"""Redundancy resolution and the soft start against independent routes.

The weighted law with a null-space term must still satisfy the path constraint
``L z_ref = v`` (so eq. 28 holds), must reduce to the paper's law with unit weights and no
objective, and its exact ``zdot_ref`` must match central differences with every new term
active (weights, posture, joint limits, manipulability, the soft start's blend).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tests.control.test_laws import _d_along, _jit

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow.control.redundancy import arm_manipulability, redundant_solve
from pathfollow.errors import InputError
from pathfollow.robot import G_f
from pathfollow.runner import prepare
from pathfollow.scenario import load_scenario, scenario_from_mapping

EVERYTHING = {"gain": 3.0, "posture": [0.0, 1.0, 0.8], "posture_weights": [0.5, 0.2, 1.0],
              "manipulability": 0.2}  # fmt: skip


def _scenario(name: str, **controller):
    data = load_scenario(name).model_dump(exclude_none=True)
    data["controller"] |= controller
    return scenario_from_mapping(data)


def _ur5_with_limits():
    # The UR5's URDF limits drive the joint-limit objective.
    ns = {
        "gain": 2.0,
        "joint_limits": 5.0,
        "manipulability": 0.1,
        "posture": [0.0, -0.8, 1.2, -1.0, -1.57, 0.0],
        "posture_weights": [0, 0, 0, 0, 1, 1],
    }
    sc = _scenario("ur5-paper-path", weights=[1, 1, 2, 1, 1, 1, 1, 1], nullspace=ns)
    data = sc.model_dump(exclude_none=True)
    data["reference"]["udot_ramp"] = 2.0
    return prepare(scenario_from_mapping(data)).controller


@pytest.fixture(scope="module", params=["paper-k4-soft", "everything"])
def controller(request):
    if request.param == "paper-k4-soft":
        return prepare(load_scenario("paper-k4-soft")).controller
    sc = _scenario("paper-k4-soft", weights=[1.0, 2.0, 0.5, 10.0, 3.0], nullspace=EVERYTHING)
    return prepare(sc).controller


def _states(ctrl, n: int, seed: int):
    rng = np.random.default_rng(seed)
    q0 = np.asarray(
        [0.0, 0.0, np.pi / 2, np.pi / 4, 1.0, np.pi / 2]
        if ctrl.model.n_q == 6
        else [0.16, -0.11, 0.0, 0.0, -0.8, 1.2, -1.0, -1.57, 0.0]
    )
    for _ in range(n):
        q = jnp.asarray(q0 + rng.normal(scale=0.3, size=q0.size))
        z = jnp.asarray(rng.normal(size=ctrl.model.n_z))
        u = jnp.asarray(rng.uniform(0.5, 19.5))
        t = jnp.asarray(rng.uniform(0.1, 4.0))  # inside and after the 2 s ramp
        yield q, z, u, t


def test_null_space_term_keeps_the_path_constraint(controller):
    @_jit
    def check(ctrl, q, u, t):
        z_ref, (proj, d_des) = ctrl.z_ref(q, u, t)
        ref = ctrl.reference
        v = ref.d_des_dot(t) + ctrl.gains.Kk * (d_des - proj.d) - proj.F
        zeta = ref.start_blend(t) * ctrl.redundancy.descent(ctrl.model, q)
        return proj.L @ z_ref, v, zeta

    for q, _, u, t in _states(controller, 6, seed=3):
        lz, v, zeta = check(controller, q, u, t)
        np.testing.assert_allclose(lz, v, rtol=0, atol=1e-12 * max(1.0, float(np.abs(v).max())))
        # The null-space term is there (not a vacuous check).
        assert float(np.linalg.norm(zeta)) > 1e-6


def test_error_dynamics_still_exponential(controller):
    """With z = z_ref imposed, edot_d = -K_k e_d (eq. 28) by autodiff of d = S^T (p - r)."""

    @_jit
    def check(ctrl, q, u, t):
        z_ref, (_, d_des) = ctrl.z_ref(q, u, t)
        udot = ctrl.reference.udot(t)
        d, d_dot = jax.jvp(
            lambda qq, uu: _d_along(ctrl, qq, uu), (q, u), (G_f(ctrl.model, q) @ z_ref, udot)
        )
        return ctrl.reference.d_des_dot(t) - d_dot, -ctrl.gains.Kk * (d_des - d)

    for q, _, u, t in _states(controller, 6, seed=4):
        e_d_dot, expected = check(controller, q, u, t)
        np.testing.assert_allclose(e_d_dot, expected, rtol=1e-9, atol=1e-9)


def _check_zdot_ref(controller):
    h = 1e-6

    @_jit
    def check(ctrl, q, z, u, t):
        _, zrd, _ = ctrl.zdot_ref_exact(q, z, u, t)
        qd = G_f(ctrl.model, q) @ z

        # u advances by the integral of udot over [t, t + s]: second-order accurate.
        def du(s):
            return ctrl.reference.udot(t + s)

        plus = ctrl.z_ref(q + h * qd, u + 0.5 * h * (du(0.0) + du(h)), t + h)[0]
        minus = ctrl.z_ref(q - h * qd, u - 0.5 * h * (du(0.0) + du(-h)), t - h)[0]
        return zrd, (plus - minus) / (2 * h)

    for q, z, u, t in _states(controller, 5, seed=5):
        zrd, fd = check(controller, q, z, u, t)
        np.testing.assert_allclose(zrd, fd, rtol=1e-5, atol=1e-5 * float(jnp.max(jnp.abs(zrd))))


@pytest.mark.slow
def test_exact_zdot_ref_matches_central_differences_with_every_term(controller):
    _check_zdot_ref(controller)


@pytest.mark.slow
def test_exact_zdot_ref_with_joint_limits_on_a_urdf_robot():
    _check_zdot_ref(_ur5_with_limits())


@pytest.mark.slow
def test_unit_weights_and_no_objective_give_the_papers_law():
    plain = prepare(load_scenario("paper-k4")).controller
    neutral = prepare(_scenario("paper-k4", weights=[1.0] * 5, nullspace={"gain": 0.0})).controller
    assert plain.redundancy is None and neutral.redundancy is not None
    f = _jit(lambda c, q, z, u, t: c.control(t, q, z, u)[:3])
    for q, z, u, t in _states(plain, 5, seed=6):
        for a, b in zip(f(plain, q, z, u, t), f(neutral, q, z, u, t), strict=True):
            np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13 * float(jnp.abs(a).max()))


def test_redundant_solve_is_the_weighted_minimum_distance_solution():
    # Against the KKT system of min (z - zeta)^T W (z - zeta) s.t. L z = v.
    rng = np.random.default_rng(7)
    L, v = rng.normal(size=(3, 7)), rng.normal(size=3)
    w, zeta = rng.uniform(0.5, 5.0, 7), rng.normal(size=7)
    kkt = np.block([[np.diag(w), L.T], [L, np.zeros((3, 3))]])
    expected = np.linalg.solve(kkt, np.concatenate([np.diag(w) @ zeta, v]))[:7]
    got = redundant_solve(jnp.asarray(L), jnp.asarray(v), jnp.asarray(w), jnp.asarray(zeta), 0.0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_manipulability_vanishes_at_the_stretched_pose():
    model = prepare(load_scenario("paper-k4")).controller.model
    bent = jnp.array([0.0, 0.0, 0.0, 0.3, 1.0, 0.8])
    stretched = bent.at[5].set(math.pi / 2)
    assert float(arm_manipulability(model, stretched)) < 1e-20
    assert float(arm_manipulability(model, bent)) > 1e-3


@pytest.mark.slow
def test_soft_start_rests_at_zero_and_reaches_the_rate():
    ctrl = prepare(load_scenario("paper-k4-soft")).controller
    ref = ctrl.reference
    t = jnp.linspace(0.0, 3.0, 3001)
    rate = np.asarray(jax.vmap(ref.udot)(t))
    assert rate[0] == 0.0 and rate[-1] == pytest.approx(0.5, rel=1e-15)
    assert np.all(np.diff(rate) >= -1e-15)
    # time_to_advance inverts the integral of udot (trapezoid on a fine grid).
    advanced = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * 1e-3)])
    for du in (0.1, 0.5, 1.0):
        k = int(np.searchsorted(advanced, du))
        assert ref.time_to_advance(du) == pytest.approx(float(t[k]), abs=2e-3)
    # A robot at rest starts at z_ref = 0: no torque beyond holding it.
    start = prepare(load_scenario("paper-k4-soft")).start
    z_ref = ctrl.z_ref(jnp.asarray(start.q0), jnp.asarray(start.u0), jnp.asarray(0.0))[0]
    np.testing.assert_allclose(z_ref, 0.0, atol=1e-12)
    # ... where the paper's step asks the resting robot for full speed at once.
    step = prepare(load_scenario("paper-k4")).controller
    assert float(jnp.linalg.norm(step.z_ref(jnp.asarray(start.q0), start.u0, 0.0)[0])) > 1.0


def test_invalid_redundancy_keys_name_the_field():
    with pytest.raises(InputError, match="needs 3 values") as info:
        prepare(_scenario("paper-k4", nullspace={"posture": [0.0, 1.0]}))
    assert info.value.field == "controller.nullspace.posture"
    with pytest.raises(InputError, match="needs 5 values") as info:
        prepare(_scenario("paper-k4", weights=[1.0, 1.0]))
    assert info.value.field == "controller.weights"
    with pytest.raises(InputError, match="no joint position limits") as info:
        prepare(_scenario("paper-k4", nullspace={"joint_limits": 1.0}))
    assert info.value.field == "controller.nullspace.joint_limits"
    with pytest.raises(InputError) as info:
        scenario_from_mapping(
            load_scenario("paper-k4").model_dump(exclude_none=True)
            | {"controller": {"weights": [1.0, -1.0, 1.0, 1.0, 1.0]}}
        )
    assert info.value.field == "controller.weights[1]"
