"""Open-loop motions of the model: energy balance and the rolling constraint (eq. 9, 14).

The constraint forces of a non-holonomic platform do no work, so with no inputs and no
gravity the kinetic energy is constant, and with gravity and a conservative input the
total energy is.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pathfollow.errors import NumericalError
from pathfollow.robot import (
    G_f,
    UnicycleRPRParams,
    forward_dynamics,
    kinetic_energy,
    simulate_open_loop,
    unicycle_rpr,
)

Q0 = np.array([0.3, -0.2, np.pi / 2, np.pi / 4, 1.0, np.pi / 2])
Z0 = np.array([4.0, -3.0, 1.5, 0.8, -2.0])  # spinning platform, swinging arm
TS = np.linspace(0.0, 5.0, 201)


def no_input(t, q, z):
    return jnp.zeros(5)


@pytest.fixture(scope="module")
def free_motion():
    model = unicycle_rpr(UnicycleRPRParams(gravity=0.0))
    return model, simulate_open_loop(model, Q0, Z0, no_input, 5.0, 1e-12, 1e-12, TS)


def _energies(model, traj):
    def one(q, z):
        t = kinetic_energy(model, q, G_f(model, q) @ z)
        return t, model.potential(q)

    return (np.asarray(a) for a in jax.jit(jax.vmap(one))(traj.q, traj.z))


def _lateral_velocity(model, traj, torque_fn):
    """A(q_p) qdot_p with A = [-sin theta, cos theta, 0], qdot from the model's own RHS."""

    def one(t, q, z):
        qdot, _ = forward_dynamics(model, q, z, torque_fn(t, q, z))
        return -jnp.sin(q[2]) * qdot[0] + jnp.cos(q[2]) * qdot[1] + 0.0 * qdot[2]

    return np.asarray(jax.jit(jax.vmap(one))(traj.t, traj.q, traj.z))


@pytest.mark.slow
def test_kinetic_energy_conserved_without_inputs_and_gravity(free_motion):
    model, traj = free_motion
    t, v = _energies(model, traj)
    assert np.all(v == 0.0)
    drift = np.max(np.abs(t / t[0] - 1.0))
    print(f"relative kinetic-energy drift over 5 s: {drift:.2e} ({traj.num_steps} steps)")
    assert drift <= 1e-8
    # The motion is not trivial: the platform turned and the arm moved.
    assert np.ptp(traj.q[:, 2]) > 1.0 and np.ptp(traj.q[:, 5]) > 1.0


@pytest.mark.slow
def test_total_energy_conserved_under_gravity_and_a_conservative_force():
    model = unicycle_rpr()
    p = model.params
    lift = (p.link2_mass + p.link3_mass) * p.gravity  # constant force on the carriage

    def hold(t, q, z):
        return jnp.array([0.0, 0.0, 0.0, lift, 0.0])

    traj = simulate_open_loop(model, Q0, Z0, hold, 5.0, 1e-12, 1e-12, TS)
    t, v = _energies(model, traj)
    total = t + v - lift * traj.q[:, 4]  # the constant force has potential -f q2
    scale = np.max(t) + np.max(np.abs(v))
    drift = np.max(np.abs(total - total[0])) / scale
    print(f"relative total-energy drift over 5 s: {drift:.2e}")
    assert drift <= 1e-8
    # Gravity did work: energy really moved between T and V.
    assert np.ptp(v) > 1.0
    lateral = _lateral_velocity(model, traj, hold)
    assert np.max(np.abs(lateral)) <= 1e-12


def test_rolling_constraint_holds_along_the_motion(free_motion):
    model, traj = free_motion
    lateral = _lateral_velocity(model, traj, no_input)
    assert np.max(np.abs(lateral)) <= 1e-12
    # ... while the platform did move (sideways constraint, not a standstill).
    speed = np.hypot(np.diff(traj.q[:, 0]), np.diff(traj.q[:, 1]))
    assert speed.max() > 1e-3


@pytest.mark.slow
def test_failed_simulation_raises_numerical_error(free_motion):
    model, _ = free_motion
    with pytest.raises(NumericalError, match="maximum number of solver steps"):
        simulate_open_loop(
            model, Q0, Z0, no_input, 5.0, 1e-12, 1e-12, TS, solver="tsit5", max_steps=4
        )
