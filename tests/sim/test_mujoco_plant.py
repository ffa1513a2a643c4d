"""The MuJoCo plant: the controller's robot on wheels and casters, on a floor, by contact.

* the MuJoCo model carries the description's bodies: mass, centre of mass and inertia
  about it, body by body in the world frame (the platform with its two wheel bodies);
* held torques move the free MuJoCo robot as the reduced model's forward dynamics moves
  the non-holonomic one, to what the soft contacts allow;
* the unchanged digital controller (host loop) follows paper-k4's path on it;
* the coordinate mapping and the timestep check.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from pathfollow.errors import InputError
from pathfollow.robot import UnicycleRPRClosedForm, unicycle_rpr
from pathfollow.robot.payload import with_payload
from pathfollow.robot.reduction import G_f, reduced_gravity
from pathfollow.robot.registry import make_robot
from pathfollow.robot.urdf import to_urdf
from pathfollow.robot.urdf_robot import urdf_robot
from pathfollow.runner import prepare
from pathfollow.scenario import load_scenario
from pathfollow.sim.host_loop import RK4HostPlant, _path_error, simulate_host
from pathfollow.sim.mujoco_inertia import MIN_MOMENT_RATIO, realizable
from pathfollow.sim.mujoco_model import WHEEL_JOINTS
from pathfollow.sim.mujoco_plant import RECORD_UNITS, MujocoPlant
from pathfollow.sim.mujoco_settings import MujocoSettings
from pathfollow.sim.plants import HostPlant, ModelPlant, Plant, same_model

Q0 = np.array([0.0, 0.0, 0.5 * math.pi, 0.25 * math.pi, 1.0, 0.5 * math.pi])


class _WithWheelSpin(UnicycleRPRClosedForm):
    """The reference robot with a spin inertia on each wheel (an armature of ``Q*``), the
    reduced model of the MuJoCo robot, whose wheels cannot be massless."""

    spin: float = 0.0

    def armature(self) -> jnp.ndarray:
        return jnp.array([self.spin, self.spin, 0.0, 0.0, 0.0])


def _urdf_reference(tmp_path):
    """The reference robot through the URDF route: a root on the floor, two wheel joints."""
    path = tmp_path / "unicycle_rpr.urdf"
    path.write_text(to_urdf(base="wheels"))
    return urdf_robot(path, end_effector="end_effector")


def _composite(m, d, bodies: list[int]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass (3,) and inertia about it (3, 3) of MuJoCo bodies, world frame."""
    mass = float(sum(m.body_mass[b] for b in bodies))
    com = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for b in bodies:
        rot = d.ximat[b].reshape(3, 3)
        r = d.xipos[b] - com
        inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T
        inertia += m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


def _assert_inertials_match(model, plant: MujocoPlant, q: np.ndarray) -> None:
    """Body by body at ``q``: mass, CoM, inertia about the CoM (world frame) of MuJoCo's
    bodies against the description's, the inertia MuJoCo adds included and checked to be
    harmless (on axes the model never turns the body about, or negligible)."""
    m, d, build = plant.model, plant.data, plant.build
    plant.reset(q, np.zeros(plant.n_z))
    d.qpos[2] = 0.0  # the model's platform frame is on the floor: undo the contacts' sink
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(m.opt.gravity, np.asarray(model.gravity()), rtol=0, atol=0)

    positions, rotations = (np.asarray(a) for a in model.body_poses(jnp.asarray(q)))
    masses, inertias = (np.asarray(a) for a in model.body_inertias())
    assert len(build.body_names) == masses.size

    def body(name: str) -> int:
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)

    wheels = [
        int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in WHEEL_JOINTS
    ]
    for k, name in enumerate(build.body_names):
        ids = [body(name), *wheels] if k == 0 else [body(name)]
        mass, com, inertia = _composite(m, d, ids)
        rot = rotations[k]
        fill = build.inertia_fill.get(name, np.zeros((3, 3)))
        expected = rot @ (inertias[k] + fill) @ rot.T
        scale = max(1.0, float(np.abs(inertias[k]).max()))
        assert mass == pytest.approx(float(masses[k]), rel=1e-12), name
        np.testing.assert_allclose(com, positions[k], rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(inertia, expected, rtol=0, atol=1e-12 * scale, err_msg=name)
        # The fill is harmless: on roll/pitch axes of a body that only ever yaws in the
        # model (its rotation keeps e_z), or below MIN_MOMENT_RATIO of its inertia.
        only_yaws = np.allclose(rot[:, 2], [0.0, 0.0, 1.0], atol=1e-12)
        if only_yaws:
            np.testing.assert_array_equal(fill[:, 2], 0.0)
        else:
            assert np.abs(fill).max() <= 2.0 * MIN_MOMENT_RATIO * np.abs(inertias[k]).max()
    # The wheels have the model's radius, on its axle.
    r, b = build.tree.wheel_radius, build.tree.half_track
    for side, w in zip((-1.0, 1.0), wheels, strict=True):
        np.testing.assert_allclose(m.body_pos[w], [0.0, side * b, r], atol=1e-15)
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in wheels and m.geom_contype[g]]
    assert len(geoms) == 2 and np.allclose(m.geom_size[geoms, 0], r)


@pytest.mark.parametrize("route", ["reference", "urdf"])
def test_mujoco_bodies_carry_the_models_inertials(route, tmp_path):
    """Body by body at a random configuration: mass, CoM, inertia about the CoM (world).

    MuJoCo's platform is its platform body plus the two wheel bodies (the model keeps its
    wheels inside the platform). What MuJoCo adds (:attr:`MujocoBuild.inertia_fill`) is
    checked to lie on axes the model never turns the body about, or to be negligible.
    """
    model = unicycle_rpr() if route == "reference" else _urdf_reference(tmp_path)
    plant = MujocoPlant(model, record=False)
    q = Q0 + np.random.default_rng(3).uniform(-1.0, 1.0, 6)
    _assert_inertials_match(model, plant, q)
    assert len(plant.build.body_names) == 4
    # The reference robot's platform and links 1-2 are given only their yaw inertia.
    assert set(plant.build.inertia_fill) >= {"platform", "link1", "link2"}


def test_realizable_fills_a_yaw_only_inertia_as_a_lamina():
    filled, added = realizable(np.diag([0.0, 0.0, 2.0]))
    np.testing.assert_allclose(np.diag(filled), [1.0, 1.0, 2.0], rtol=1e-8)
    np.testing.assert_allclose(filled - added, np.diag([0.0, 0.0, 2.0]), atol=1e-15)
    same, none = realizable(np.diag([1.0, 2.0, 2.5]))
    np.testing.assert_array_equal(none, 0.0)
    np.testing.assert_array_equal(same, np.diag([1.0, 2.0, 2.5]))


def test_mujoco_plant_maps_the_controllers_coordinates_both_ways():
    """reset then state gives (q0, z0) back, theta beyond pi included, and the base moves
    as rolling without slip says (qdot_p = G(q_p) eta)."""
    model = unicycle_rpr()
    plant = MujocoPlant(model)
    assert isinstance(plant, HostPlant)
    q0 = np.array([0.4, -1.2, 3.9, -0.3, 0.8, 1.1])  # theta past pi: continued, not wrapped
    z0 = np.array([0.7, 0.2, 0.1, -0.05, 0.3])
    plant.reset(q0, z0)
    q, z = plant.state()
    np.testing.assert_allclose(q, q0, atol=1e-12)
    np.testing.assert_allclose(z, z0, atol=1e-12)
    d = plant.data
    xd, yd, thd = np.asarray(G_f(model, jnp.asarray(q0)))[:3, :2] @ z0[:2]
    np.testing.assert_allclose(d.qvel[[0, 1, 5]], [xd, yd, thd], atol=1e-12)
    # Standing: the base sunk by the contacts' static penetration only (well below 1 mm).
    assert -1e-3 < d.qpos[2] < 0.0
    # A turn through pi keeps theta continuous.
    plant.reset(np.array([0, 0, 3.13, 0, 1.0, 1.0]), np.array([3.0, -3.0, 0, 0, 0]))  # 1 rad/s
    for _ in range(40):
        plant.step(np.zeros(5), 1e-3)
    assert plant.state()[0][2] > 3.15


def test_mujoco_plant_needs_a_timestep_that_divides_the_sample_time():
    plant = MujocoPlant(unicycle_rpr(), MujocoSettings(timestep=3e-4))
    plant.reset(Q0, np.zeros(5))
    with pytest.raises(InputError, match=r"plant\.timestep"):
        plant.step(np.zeros(5), 1e-3)
    plant.step(np.zeros(5), 9e-4)
    with pytest.raises(InputError, match=r"plant\.integrator"):
        MujocoSettings(integrator="leapfrog")  # type: ignore[arg-type]


@pytest.mark.slow
def test_mujoco_free_body_moves_as_the_reduced_models_forward_dynamics():
    """Gravity compensation plus a small constant wheel torque, held for 0.5 s.

    The reduced model is the reference robot with the MuJoCo wheels' spin inertia as its
    armature (``RK4HostPlant``, 0.1 ms steps: exact to ~1e-12 here). What separates the
    two is the contacts' softness alone:

    * friction is a soft constraint: under the ~3-6 N of traction the wheel contacts
      creep at ~3e-4 m/s (measured, ``slip_longitudinal``), i.e. ~3e-3 rad/s of wheel
      rate and, over 0.5 s, ~1.5e-4 m of travel: tolerance 1e-2 rad/s on ``z``, 3e-4 on
      ``q``;
    * the contacts sink the base ~6e-5 m, unevenly, which pitches it by ~6e-5 rad: the
      arm, compensated for a level base, sags by as much (well inside 3e-4).

    The motion itself is far larger than these (a turn of 0.06 rad, wheel rates of 2 rad/s),
    so the comparison is not vacuous.
    """
    settings = MujocoSettings(timestep=5e-4)
    model = unicycle_rpr()
    reduced = _WithWheelSpin(model.params, settings.wheel_inertia)
    tau = np.asarray(reduced_gravity(reduced, jnp.asarray(Q0))) + np.array([0.6, 0.3, 0, 0, 0])
    mj, rk = MujocoPlant(model, settings), RK4HostPlant(reduced, 1e-4)
    mj.reset(Q0, np.zeros(5))
    rk.reset(Q0, np.zeros(5))
    dq, dz = 0.0, 0.0
    for _ in range(25):
        mj.step(tau, 0.02)
        rk.step(tau, 0.02)
        (qm, zm), (qr, zr) = mj.state(), rk.state()
        dq, dz = max(dq, np.abs(qm - qr).max()), max(dz, np.abs(zm - zr).max())
    assert dq < 3e-4 and dz < 1e-2, (dq, dz)
    assert abs(qr[2] - Q0[2]) > 0.05 and np.abs(zr[:2]).max() > 2.0
    rec = mj.records()
    assert rec["t"].size == 1000 and rec["t"][-1] == pytest.approx(0.5)
    # The model's assumptions hold: no lateral slip, no tilt, both wheels on the floor.
    assert np.abs(rec["slip_lateral"]).max() < 1e-3
    assert np.abs(rec["slip_longitudinal"]).max() < 1e-3
    assert max(np.abs(rec["roll"]).max(), np.abs(rec["pitch"]).max()) < 1e-3
    assert rec["normal_force"].min() > 10.0


def _paper_k4(kd: float, sample_time: float, t_end: float):
    """paper-k4 with the digital controller, the soft start and ``K_d = kd``."""
    sc = load_scenario("paper-k4")
    return prepare(
        sc.model_copy(
            update={
                "controller": sc.controller.model_copy(
                    update={"Kd": kd, "sample_time": sample_time}
                ),
                "reference": sc.reference.model_copy(update={"udot_ramp": 2.0}),
                "simulation": sc.simulation.model_copy(
                    update={"t_end": t_end, "output_rate": 100.0}
                ),
            }
        )
    )


@pytest.mark.slow
def test_mujoco_closed_loop_follows_paper_k4():
    """paper-k4's path and start, the digital controller at Ts = 1 ms with K_d = 50, for
    1 s on the MuJoCo robot.

    Two changes from the paper's scenario, both needed on a robot held by friction: the
    soft start (``udot_ramp = 2``; the paper's step asks 3 195 N m of a wheel whose
    friction gives ~5 N m), and K_d = 50 instead of 500, whose sample-time bound
    ``2 lambda_min(Q*) / K_d`` is then 3.4 ms instead of 0.34 ms. Measured: path error
    at most 1.2e-4 m (the approach starts from the path), lateral slip ~2e-4 m/s.
    """
    setup = _paper_k4(50.0, 1e-3, 1.0)
    plant = MujocoPlant(setup.controller.model, MujocoSettings(timestep=5e-4))
    raw = simulate_host(plant, setup.controller, setup.q0, setup.z0, setup.u0, setup.options)
    assert raw.status == "completed"
    errors = [
        float(_path_error(setup.controller, y[:6], np.float64(y[11]), np.float64(t)))
        for t, y in zip(raw.ts, raw.ys, strict=True)
    ]
    assert max(errors) < 5e-4, max(errors)
    # The robot moved: the wheels turned and the frame origin advanced.
    assert np.abs(raw.ys[:, 6:8]).max() > 0.1
    rec = plant.records()
    assert np.abs(rec["slip_lateral"]).max() < 2e-3
    assert rec["normal_force"].min() > 10.0  # no wheel lifted off
    assert max(np.abs(rec["roll"]).max(), np.abs(rec["pitch"]).max()) < 1e-3


def test_mujoco_closed_loop_beyond_the_sample_time_bound_is_a_divergence():
    """The paper's K_d = 500 at Ts = 1 ms (bound 0.34 ms): MuJoCo finds the accelerations
    non-finite within ~10 ms and resets its data; the plant reports the state as lost and
    the host loop stops with ``"diverged"`` instead of going on from the reset robot."""
    setup = _paper_k4(500.0, 1e-3, 0.1)
    plant = MujocoPlant(setup.controller.model, MujocoSettings(timestep=5e-4))
    raw = simulate_host(plant, setup.controller, setup.q0, setup.z0, setup.u0, setup.options)
    assert raw.status == "diverged"
    assert plant.unstable_at is not None and plant.unstable_at < 0.05
    assert raw.t_fail == pytest.approx(plant.unstable_at, abs=0.011)


def test_mujoco_payload_is_a_point_mass_at_the_guidance_point():
    model = with_payload(unicycle_rpr(), 1.25)
    plant = MujocoPlant(model, record=False)
    m, d = plant.model, plant.data
    q = Q0 + np.array([0.3, -0.2, 0.4, 0.5, -0.2, -0.6])
    plant.reset(q, np.zeros(5))
    d.qpos[2] = 0.0
    mujoco.mj_kinematics(m, d)
    load = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
    assert m.body_mass[load] == 1.25
    np.testing.assert_allclose(
        d.xipos[load], np.asarray(model.guidance_point(jnp.asarray(q))), atol=1e-12
    )
    masses = np.asarray(model.body_inertias()[0])
    assert m.body_mass.sum() == pytest.approx(masses.sum() + 1.25, rel=1e-12)


def test_mujoco_plant_keeps_qpos_per_step_call_for_pictures():
    """One row at reset and one per step call (not per MuJoCo step), with or without the
    contact records; reset starts afresh; nothing after an instability."""
    plant = MujocoPlant(unicycle_rpr(), MujocoSettings(timestep=5e-4), record=False)
    plant.reset(Q0, np.zeros(5))
    times, qpos = plant.qpos_history()
    assert times.shape == (1,) and qpos.shape == (1, plant.model.nq) and times[0] == 0.0
    for _ in range(4):
        plant.step(np.zeros(5), 2e-3)  # 4 MuJoCo steps each
    times, qpos = plant.qpos_history()
    np.testing.assert_allclose(times, [0.0, 2e-3, 4e-3, 6e-3, 8e-3], atol=1e-15)
    np.testing.assert_array_equal(qpos[-1], plant.data.qpos)
    assert plant.records()["t"].size == 0  # record=False keeps no contact rows
    plant.reset(Q0, np.zeros(5))
    assert plant.qpos_history()[0].shape == (1,)
    plant.unstable_at = 0.0  # as after MuJoCo's reset: the state is lost
    plant.step(np.zeros(5), 2e-3)
    assert plant.qpos_history()[0].shape == (1,)


def test_a_mujoco_scenarios_setup_has_one_plant_carrying_its_reduced_model():
    """``[plant] kind = "mujoco"``: ``setup.plant`` is the MuJoCo plant, a :class:`Plant`
    whose reduced model (what outputs and the twin are taken on) is the compiled plant of
    the same robot and limits; it reports its settings and its own per-step records."""
    setup = prepare(load_scenario("paper-k4-mujoco"))
    plant = setup.plant
    assert isinstance(plant, MujocoPlant) and isinstance(plant, Plant) and setup.hosted
    reduced = plant.reduced
    assert isinstance(reduced, ModelPlant) and reduced.reduced is reduced
    assert same_model(reduced.model, plant.description)
    assert plant.describe() == {"mujoco": dataclasses.asdict(plant.settings)}
    plant.reset(setup.q0, setup.z0)
    plant.step(np.zeros(plant.n_z), setup.options.sample_time)
    records = plant.records()
    steps = round(setup.options.sample_time / plant.settings.timestep)
    assert set(records) == set(RECORD_UNITS) and records["t"].shape == (steps,)
    times, qpos = plant.frames()  # what MuJoCo's renderer redraws: the start and one step
    assert times.shape == (2,) and qpos.shape == (2, plant.model.nq)
    # Without [plant], the set-up's plant is the compiled one, its own reduced model.
    bare = prepare(load_scenario("paper-k4-mujoco").model_copy(update={"plant": None}))
    assert not bare.hosted and bare.plant.reduced is bare.plant


def test_mujoco_plant_saturates_at_the_given_effort_limits(tmp_path):
    """``limits`` (as ModelPlant's): MuJoCo clamps each input; ``inf`` leaves it free."""
    limits = np.array([0.5, 0.5, np.inf, 100.0, np.inf])
    plant = MujocoPlant(unicycle_rpr(), limits=limits)
    m, acts = plant.model, plant._actuators
    np.testing.assert_array_equal(m.actuator_ctrllimited[acts], [1, 1, 0, 1, 0])
    np.testing.assert_array_equal(m.actuator_ctrlrange[acts[0]], [-0.5, 0.5])
    plant.reset(Q0, np.zeros(5))
    plant.step(np.array([5.0, -5.0, 1.0, 0.0, 0.0]), 1e-3)
    np.testing.assert_allclose(plant.data.actuator_force[acts[:3]], [0.5, -0.5, 1.0])
    with pytest.raises(InputError, match=r"plant\.limits"):
        MujocoPlant(unicycle_rpr(), limits=np.ones(3))
    # save_records with the qpos history, for rendering from the file alone.
    plant.save_records(str(tmp_path / "rec.npz"), with_qpos=True)
    with np.load(tmp_path / "rec.npz") as saved:
        assert saved["qpos"].shape == (2, m.nq) and saved["slip_lateral"].shape == (2, 2)


#: TIAGo's base from its URDF (tiago_no_hand.urdf, pmb2): four casters of radius 25 mm at
#: base_link + caster_*_1 + caster_*_2 offsets, (0.1535 | -0.1895, +-0.102) m from the
#: axle midpoint; wheels of 1.824 kg, 40 mm wide (their radius, axle and spin inertia
#: come from the description).
TIAGO_BASE = MujocoSettings(
    caster_radius=0.025,
    caster_x=(0.1535, 0.1535, -0.1895, -0.1895),
    caster_y=(-0.102, 0.102, -0.102, 0.102),
    wheel_mass=1.82362,
    wheel_width=0.04,
)


@pytest.mark.parametrize("name", ["tiago", "ur5-on-base"])
def test_mujoco_builds_the_urdf_robots_and_holds_them_level(name):
    """TIAGo (its own base, casters as in its URDF) and the UR5 on the reference platform:
    built body for body with the controller model's inertials, and 0.2 s of gravity
    compensation on the floor keeps the base level, both wheels loaded, the state finite
    and the arm where it was (the compensation holds it)."""
    model = make_robot(name)
    settings = TIAGO_BASE if name == "tiago" else MujocoSettings()
    plant = MujocoPlant(model, settings)
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.0, 1.0, int(model.n_q))
    if name == "tiago":
        q[3] = 0.15  # the torso lift, inside its stroke
    _assert_inertials_match(model, plant, q)
    assert not plant.build.inertia_fill or name == "ur5-on-base"  # TIAGo's are realizable

    q0 = np.zeros(int(model.n_q))
    q0[3:] = 0.3 * rng.uniform(-1.0, 1.0, int(model.n_m))
    tau = np.asarray(reduced_gravity(model, jnp.asarray(q0)))
    plant.reset(q0, np.zeros(int(model.n_z)))
    for _ in range(100):
        plant.step(tau, 2e-3)
    q, z = plant.state()
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(z)) and plant.unstable_at is None
    rec = plant.records()
    assert max(np.abs(rec["roll"]).max(), np.abs(rec["pitch"]).max()) < 1e-3
    assert rec["normal_force"].min() > 10.0
    np.testing.assert_allclose(q[3:], q0[3:], atol=5e-3)
    np.testing.assert_allclose(q[:3], 0.0, atol=1e-3)
