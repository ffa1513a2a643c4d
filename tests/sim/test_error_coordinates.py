"""The continuous loop in error coordinates ``(q, e_z, u)``: same vector field, same motion.

The fast integrator (KenCarp5 on the explicit + implicit split) is checked against the
physical form of the closed loop (eq. 29 in ``(q, z, u)``) integrated by scipy's Radau,
a different method from a different library in different coordinates.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tests.oracles import matched_physical_rhs, radau
from tests.sim.conftest import short_scenario

from pathfollow.robot.reduction import reduced_mass_matrix
from pathfollow.runner import prepare
from pathfollow.scenario import load_scenario, scenario_from_mapping
from pathfollow.sim.continuous import make_loop, simulate_continuous
from pathfollow.sim.fields import (
    carry_across,
    error_coordinates,
    matched_explicit,
    matched_implicit,
    physical_coordinates,
)
from pathfollow.sim.segments import segment_plan
from pathfollow.sim.solution import split_state


@pytest.fixture(scope="module")
def k3_offset():
    return prepare(load_scenario("paper-k3-offset"))


def _states(setup, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    c = setup.controller
    out = []
    for _ in range(n):
        q = np.asarray(setup.q0) + rng.normal(scale=0.2, size=c.model.n_q)
        z = rng.normal(scale=0.3, size=c.model.n_z)
        u = rng.uniform(*setup.path.domain)
        t = rng.uniform(0.0, 8.0)
        out.append((t, jnp.concatenate([jnp.asarray(q), jnp.asarray(z), jnp.array([u])])))
    return out


@pytest.mark.slow
def test_split_field_is_the_physical_field_in_new_coordinates(k3_offset):
    """x' = (q', z' - d/dt z_ref, u'), with d/dt z_ref by jvp along the physical motion."""
    c = k3_offset.controller
    loop = make_loop(k3_offset.plant, c, k3_offset.q0)
    assert loop.matched
    no_force = jnp.zeros(c.model.n_q)
    for t, y in _states(k3_offset, 8):
        t = jnp.asarray(t)
        ydot = matched_physical_rhs(c, t, y)
        x, xdot_chain = jax.jvp(lambda yy, tt: error_coordinates(c, tt, yy), (y, t), (ydot, 1.0))
        xdot = matched_explicit(loop, t, x, no_force) + matched_implicit(loop, t, x)
        scale = 1.0 + np.abs(np.asarray(xdot_chain))
        np.testing.assert_array_less(np.abs(np.asarray(xdot - xdot_chain)) / scale, 1e-10)
        # The implicit part is the whole stiff term -Q*^-1 K_d e_z and nothing else.
        q, e_z, _ = split_state(c.model, x)
        imp = np.asarray(matched_implicit(loop, t, x))
        stiff = -np.linalg.solve(np.asarray(reduced_mass_matrix(c.model, q)), c.gains.Kd * e_z)
        assert np.all(imp[: c.model.n_q] == 0.0) and imp[-1] == 0.0
        np.testing.assert_allclose(imp[c.model.n_q : -1], stiff, rtol=1e-12, atol=1e-12)


def test_coordinates_round_trip(k3_offset):
    c = k3_offset.controller
    for t, y in _states(k3_offset, 4, seed=1):
        back = physical_coordinates(c, t, error_coordinates(c, t, y))
        # z - z_ref + z_ref: rounding relative to z_ref, which is O(10) at random states.
        np.testing.assert_allclose(np.asarray(back), np.asarray(y), rtol=0, atol=1e-11)


def test_carry_across_a_c2_knot_keeps_z_and_jumps_e(k3_offset):
    """Frenet, k = 3, offset 0.05 m: z_ref jumps at a knot; z must not."""
    c = k3_offset.controller
    u_knot = float(k3_offset.knot_params[0])
    t_knot = float(k3_offset.knot_times[0])
    _, y = _states(k3_offset, 1, seed=2)[0]
    y = y.at[-1].set(u_knot - 1e-15)  # as the integrator delivers it: within rounding
    x_left = error_coordinates(c, t_knot, y.at[-1].set(u_knot), side="left")
    x_left = x_left.at[-1].set(u_knot - 1e-15)
    x_right = carry_across(c, jnp.asarray(t_knot), x_left)
    z_left = physical_coordinates(c, t_knot, x_left.at[-1].set(u_knot), side="left")
    z_right = physical_coordinates(c, t_knot, x_right, side="right")
    np.testing.assert_allclose(np.asarray(z_right), np.asarray(z_left), rtol=0, atol=1e-12)
    assert float(x_right[-1]) == u_knot
    n_q, n_z = c.model.n_q, c.model.n_z
    jump = np.linalg.norm(np.asarray(x_right - x_left)[n_q : n_q + n_z])
    assert jump > 1e-3  # tau jumps by ~1 and d = 0.05 m: a visible kick


def test_carry_across_is_the_identity_between_knots(k3_offset):
    c = k3_offset.controller
    for t, y in _states(k3_offset, 3, seed=3):
        x = error_coordinates(c, t, y)
        assert np.asarray(carry_across(c, jnp.asarray(t), x)).tobytes() == np.asarray(x).tobytes()


def test_segment_plan_cuts_at_every_knot_and_saves_each_sample_once(k3_offset):
    opts = k3_offset.options
    bounds, index = segment_plan(opts)
    for tk in opts.knot_times:
        if 0 < tk < opts.t_end:
            assert np.min(np.abs(bounds - tk)) == 0.0
    allidx = np.concatenate(index)
    assert np.array_equal(np.sort(allidx), np.arange(opts.output_times().size))


@pytest.mark.slow
def test_fast_loop_matches_radau_on_the_physical_form():
    """KenCarp5 in (q, e_z, u) vs scipy Radau in (q, z, u) over the stiff start, 0.25 s."""
    setup = prepare(scenario_from_mapping(short_scenario(t_end=0.25)))
    # Both at tight tolerances: the two formulations must converge to one solution.
    c, opts = setup.controller, setup.options
    opts = dataclasses.replace(
        opts, solver=dataclasses.replace(opts.solver, rtol=1e-10, atol=1e-12)
    )
    raw = simulate_continuous(setup.plant, c, setup.q0, setup.z0, setup.u0, opts)
    assert raw.status == "completed"
    y0 = np.concatenate([setup.q0, setup.z0, [setup.u0]])
    ref = radau(lambda t, y: matched_physical_rhs(c, t, y), y0, opts.t_end, raw.ts)
    assert ref.success
    n_q = c.model.n_q
    np.testing.assert_allclose(raw.ys[:, :n_q], ref.y.T[:, :n_q], rtol=0, atol=1e-8)
    z_err = np.abs(raw.ys[:, n_q:-1] - ref.y.T[:, n_q:-1]).max()
    assert z_err <= 1e-7 * max(1.0, np.abs(ref.y.T[:, n_q:-1]).max())
