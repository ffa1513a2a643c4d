"""Plants apart from the controller's model: the mismatched loop against independent routes.

* the explicit + implicit split in error coordinates equals the literal law (eq. 27) plus
  the plant's literal equation of motion (eq. 14), mapped through the coordinates;
* the integrated mismatched loop equals scipy's Radau on that literal physical form;
* the digital loop equals a host loop of :class:`RealTimeController` steps and RK4 steps
  of the literal plant, with a delay and an external force;
* the payload equals an extra body in the body-based description.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tests.oracles import literal_closed_loop_rhs, literal_plant, radau
from tests.sim.conftest import short_scenario

from pathfollow.errors import InputError
from pathfollow.robot import (
    UnicycleRPR,
    UnicycleRPRParams,
    gravity_vector,
    mass_matrix,
    unicycle_rpr,
)
from pathfollow.robot.payload import with_payload
from pathfollow.runner import prepare
from pathfollow.scenario import scenario_from_mapping
from pathfollow.sim.continuous import make_loop, simulate_continuous
from pathfollow.sim.digital import rk4, simulate_digital
from pathfollow.sim.disturbances import ForceSchedule, SensorNoise
from pathfollow.sim.fields import error_coordinates, explicit_part, implicit_part
from pathfollow.sim.host_loop import RK4HostPlant, simulate_host
from pathfollow.sim.options import DigitalOptions
from pathfollow.sim.plants import HostPlant, ModelPlant, Plant

MISMATCH = {"link3_mass": 2.25, "platform_mass": 36.0}


def _setup(t_end=0.3, plant=None, **changes):
    data = short_scenario(t_end=t_end, **changes)
    if plant is not None:
        data["plant"] = plant
    return prepare(scenario_from_mapping(data))


def _states(setup, n, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = setup.q0 + rng.normal(scale=0.2, size=6)
        z = rng.normal(scale=0.3, size=5)
        u = rng.uniform(*setup.path.domain)
        out.append((rng.uniform(0.0, 8.0), jnp.asarray(np.concatenate([q, z, [u]]))))
    return out


def test_no_plant_table_or_equal_parameters_take_the_matched_loop():
    base = _setup()
    assert make_loop(base.plant, base.controller, base.q0).matched
    same = _setup(plant={"params": {"link3_mass": 1.5}})  # the robot's own value
    assert make_loop(same.plant, same.controller, same.q0).matched
    heavy = _setup(plant={"params": MISMATCH})
    loop = make_loop(heavy.plant, heavy.controller, heavy.q0)
    assert not loop.matched and loop.same_kinematics
    wheel = _setup(plant={"params": {"wheel_radius": 0.105}})
    assert not make_loop(wheel.plant, wheel.controller, wheel.q0).same_kinematics


@pytest.mark.slow
@pytest.mark.parametrize(
    "plant",
    [
        {"params": MISMATCH},
        {"payload": {"mass": 1.0}},
        {"params": {"wheel_radius": 0.105, "half_track": 0.29, "link3_length": 0.82}},
    ],
    ids=["masses", "payload", "kinematics"],
)
def test_mismatched_split_is_the_literal_loop_in_error_coordinates(plant):
    """x' = (q', z' - d/dt z_ref, u') with z' from the literal law and the plant's eq. 14."""
    setup = _setup(plant=plant)
    c, pm = setup.controller, setup.plant.model
    forces = ForceSchedule(np.array([[3.0, -2.0, 0.5, 0.4, -5.0, 0.7]]), np.zeros(1), np.ones(1))
    loop = make_loop(setup.plant, c, setup.q0, forces)
    f = jnp.asarray(forces.values[0])

    @eqx.filter_jit
    def both(loop, t, y):
        ydot = literal_closed_loop_rhs(pm, c, t, y, f)
        x, chain = jax.jvp(lambda yy, tt: error_coordinates(c, tt, yy), (y, t), (ydot, 1.0))
        return chain, explicit_part(loop, t, x, f) + implicit_part(loop, t, x)

    for t, y in _states(setup, 6):
        chain, split = both(loop, jnp.asarray(t), y)
        scale = 1.0 + np.abs(np.asarray(chain))
        np.testing.assert_array_less(np.abs(np.asarray(split - chain)) / scale, 1e-9)


@pytest.mark.slow
def test_mismatched_loop_matches_radau_on_the_literal_physical_form():
    """paper-k4 with link 3 at 2.25 kg and the platform at 36 kg: KenCarp5 vs scipy Radau."""
    setup = _setup(t_end=0.4, plant={"params": MISMATCH})
    c, pm, opts = setup.controller, setup.plant.model, setup.options
    # Tight and unweighted: the two formulations must converge to one solution.
    tight = dataclasses.replace(opts.solver, rtol=1e-10, atol=1e-12, velocity_error_weight=1.0)
    opts = dataclasses.replace(opts, solver=tight)
    raw = simulate_continuous(setup.plant, c, setup.q0, setup.z0, setup.u0, opts)
    assert raw.status == "completed"
    y0 = np.concatenate([setup.q0, setup.z0, [setup.u0]])
    ref = radau(lambda t, y: literal_closed_loop_rhs(pm, c, t, y), y0, opts.t_end, raw.ts)
    assert ref.success
    np.testing.assert_allclose(raw.ys[:, :6], ref.y.T[:, :6], rtol=0, atol=1e-8)
    z_scale = max(1.0, np.abs(ref.y.T[:, 6:11]).max())
    assert np.abs(raw.ys[:, 6:11] - ref.y.T[:, 6:11]).max() <= 1e-7 * z_scale
    # The model error is visible: the plant is not the model.
    matched = simulate_continuous(
        prepare(scenario_from_mapping(short_scenario(t_end=0.4))).plant,
        c,
        setup.q0,
        setup.z0,
        setup.u0,
        opts,
    )
    assert np.abs(matched.ys[:, :6] - raw.ys[:, :6]).max() > 1e-5


class _LiteralHostPlant:
    """A host-loop plant integrating the literal eq. 14 (every matrix formed) by RK4."""

    def __init__(self, model, n_q=6, n_z=5):
        self.n_q, self.n_z = n_q, n_z
        self._step = jax.jit(
            lambda y, tau, f, h: rk4(
                lambda v: jnp.concatenate(literal_plant(model, v[:n_q], v[n_q:], tau, f)), y, h
            )
        )

    def reset(self, q0, z0):
        self._y = np.concatenate([q0, z0])

    def state(self):
        return self._y[: self.n_q].copy(), self._y[self.n_q :].copy()

    def step(self, tau, dt, force=None):
        f = np.zeros(self.n_q) if force is None else force
        self._y = np.asarray(self._step(jnp.asarray(self._y), tau, jnp.asarray(f), dt))


@pytest.mark.slow
def test_digital_loop_equals_the_host_loop_on_the_literal_plant():
    """Compiled ZOH loop vs the host loop (RealTimeController steps, a literal-plant RK4).

    Backward difference, a one-sample delay and a force window, 150 samples at 0.1 ms.
    """
    ts, n = 1e-4, 150
    setup = _setup(plant={"params": MISMATCH})
    c, pm = setup.controller, setup.plant.model
    forces = ForceSchedule(
        np.array([[0.0, 0.0, 0.0, 0.5, -4.0, 0.3]]), np.array([0.005]), np.array([0.01])
    )
    opts = DigitalOptions(
        t_end=n * ts,
        sample_time=ts,
        output_rate=1.0 / ts,
        zdot_ref="backward-difference",
        plant_step=ts,
        delay_samples=1,
    )
    raw = simulate_digital(setup.plant, c, setup.q0, setup.z0, setup.u0, opts, forces=forces)
    host = simulate_host(
        _LiteralHostPlant(pm), c, setup.q0, setup.z0, setup.u0, opts, forces=forces
    )
    assert raw.status == host.status == "completed"
    np.testing.assert_allclose(raw.ys, host.ys, rtol=0, atol=1e-9)
    np.testing.assert_allclose(raw.controls, host.controls, rtol=0, atol=1e-8)
    assert np.all(raw.controls[0] == 0.0)  # the delay: nothing computed is applied yet
    assert np.abs(raw.controls[1]).max() > 1.0


@pytest.mark.slow
def test_rk4_host_plant_with_noise_equals_the_compiled_loop():
    """The reduced model behind the HostPlant interface, seeded noise: the same run."""
    setup = _setup(plant={"payload": {"mass": 1.0}})
    opts = DigitalOptions(t_end=0.01, sample_time=1e-4, output_rate=1e4, plant_step=1e-4)
    noise = SensorNoise.make(np.full(6, 1e-4), np.full(5, 1e-3), seed=3)
    c, start = setup.controller, (setup.q0, setup.z0, setup.u0)
    raw = simulate_digital(setup.plant, c, *start, opts, noise=noise)
    host = simulate_host(RK4HostPlant(setup.plant.model), c, *start, opts, noise=noise)
    assert isinstance(RK4HostPlant(setup.plant.model), HostPlant)
    np.testing.assert_allclose(raw.ys, host.ys, rtol=0, atol=1e-10)
    np.testing.assert_allclose(raw.controls, host.controls, rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_measurement_noise_is_seeded_and_has_the_given_spread():
    def run(seed):
        data = short_scenario(t_end=0.2)
        data["controller"]["sample_time"] = 1e-4
        data["simulation"]["output_rate"] = 1e4
        data["disturbances"] = {"seed": seed, "noise_q": 1e-4, "noise_z": [1e-3] * 5}
        setup = prepare(scenario_from_mapping(data))
        return simulate_digital(
            setup.plant,
            setup.controller,
            setup.q0,
            setup.z0,
            setup.u0,
            setup.options,
            setup.disturbances.noise,
            setup.disturbances.forces,
        )

    a, b, other = run(7), run(7), run(8)
    assert a.ys.tobytes() == b.ys.tobytes() and a.measured.tobytes() == b.measured.tobytes()
    assert a.ys.tobytes() != other.ys.tobytes()
    dq = a.measured[:, :6] - a.ys[:, :6]
    dz = a.measured[:, 6:11] - a.ys[:, 6:11]
    assert 0.9e-4 < dq.std() < 1.1e-4 and 0.9e-3 < dz.std() < 1.1e-3
    assert abs(dq.mean()) < 1e-5


class _BodyPayload(UnicycleRPR):
    """The payload as a fifth body of the body-based description (an independent route)."""

    def body_poses(self, q):
        pos, rot = super().body_poses(q)
        return (
            jnp.concatenate([pos, self.guidance_point(q)[None]]),
            jnp.concatenate([rot, jnp.eye(3)[None]]),
        )

    def body_inertias(self):
        masses, inertias = super().body_inertias()
        return jnp.append(masses, 1.3), jnp.concatenate([inertias, jnp.zeros((1, 3, 3))])


@pytest.mark.slow
def test_payload_equals_an_extra_body():
    params = UnicycleRPRParams()
    bodies = _BodyPayload(params)
    rng = np.random.default_rng(3)
    # Both the closed-form and the body-based reference robot, with the payload added.
    for closed_form in (True, False):
        fast = with_payload(unicycle_rpr(params, closed_form=closed_form), 1.3)
        for _ in range(4):
            q = jnp.asarray(rng.normal(size=6))
            qd = jnp.asarray(rng.normal(size=6))
            np.testing.assert_allclose(mass_matrix(fast, q), mass_matrix(bodies, q), atol=1e-12)
            np.testing.assert_allclose(
                gravity_vector(fast, q), gravity_vector(bodies, q), atol=1e-12
            )
            np.testing.assert_allclose(
                fast.kinetic_energy(q, qd), bodies.kinetic_energy(q, qd), rtol=1e-13
            )


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"plant": {"paylod": {"mass": 1.0}}}, "plant.paylod"),
        ({"plant": {"params": {"link3_mas": 2.0}}}, "plant.params.link3_mas"),
        ({"plant": {"params": {"link3_mass": -1.0}}}, "plant.params.link3_mass"),
        ({"plant": {"model": "tiago"}}, "plant.model"),
        ({"plant": {"payload": {"mass": -1.0}}}, "plant.payload.mass"),
        ({"disturbances": {"noise_q": 1e-3}}, "disturbances.noise_q"),
        ({"disturbances": {"delay_samples": 1}}, "disturbances.delay_samples"),
        ({"disturbances": {"force": [{"value": [1.0, 2.0]}]}}, "disturbances.force[0].value"),
    ],
)
def test_bad_plant_and_disturbance_keys_name_the_field(change, field):
    data = short_scenario()
    data.update(change)
    with pytest.raises(InputError) as info:
        prepare(scenario_from_mapping(data))
    assert info.value.field == field, str(info.value)


def test_model_and_rk4_plants_are_plants_that_report_no_records_of_their_own():
    """Both satisfy the runner's :class:`Plant`: the compiled plant is its own reduced
    model and not a host-loop plant (the compiled loops integrate it); the RK4 host plant
    is one, and carries the compiled plant of its model."""
    model = unicycle_rpr()
    compiled = ModelPlant(model)
    assert isinstance(compiled, Plant) and not isinstance(compiled, HostPlant)
    assert compiled.reduced is compiled
    assert compiled.records() == {} and compiled.describe() == {}
    assert compiled.unstable_at is None and compiled.warnings == []
    assert compiled.frames() is None
    host = RK4HostPlant(model)
    assert isinstance(host, Plant) and isinstance(host, HostPlant)
    assert isinstance(host.reduced, ModelPlant) and host.reduced.model is model
    assert host.reduced is not host
    assert host.records() == {} and host.unstable_at is None and host.frames() is None
