"""URDF robots (TIAGo, a UR5 on a base, the reference robot's own URDF) against Pinocchio.

Pinocchio reads the same URDF with its own parser onto a *planar* root joint, whose
velocity is the base's twist in its own frame ``(v_x, v_y, omega)``. The differential drive
allows ``(v, 0, omega)`` with ``v = R (s_R w_R + s_L w_L) / 2`` and
``omega = R (s_R w_R - s_L w_L) / (2 b)``, and the wheels (continuous joints in Pinocchio's
model, absent from ours) turn at ``w_R, w_L``. That map ``v_pin = G z`` is constant, so the
reduced terms are ``G^T M G``, ``G^T nle(q, G z)`` and ``G^T g(q)``: they must equal ours,
``Q*``, ``C* z + D*`` and ``D*``, which come from another set of coordinates (world
``x, y, theta``) through another algorithm (energies and Christoffel symbols by autodiff).

Our model treats a wheel as an axisymmetric rotor (its angle is not a coordinate): the
Pinocchio model's wheel inertias are replaced by their axisymmetric part, the one
approximation made on purpose; ``test_tiago_wheel_asymmetry_is_negligible`` bounds what
it drops.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

import pathfollow  # noqa: F401
from pathfollow.robot import unicycle_rpr
from pathfollow.robot.builtin_urdf import example_robot_data, tiago, ur5_on_base
from pathfollow.robot.reduction import (
    jacobian_star,
    reduced_coriolis_product,
    reduced_gravity,
    reduced_mass_matrix,
)
from pathfollow.robot.urdf import to_urdf
from pathfollow.robot.urdf_base import BaseParams
from pathfollow.robot.urdf_robot import urdf_robot

pin = pytest.importorskip("pinocchio", reason="Pinocchio (PyPI 'pin', extra [pinocchio]) absent")

N_STATES = 100
REL = 1e-10


def _symmetrize_wheel(model, joint_id: int) -> None:
    # The continuous wheel joint turns about its own z (Pinocchio's JointModelRUBZ).
    inertia = model.inertias[joint_id]
    axis = np.array([0.0, 0.0, 1.0])
    lever = axis * (axis @ inertia.lever)
    i_c = inertia.inertia
    spin = float(axis @ i_c @ axis)
    transverse = 0.5 * (np.trace(i_c) - spin)
    sym = spin * np.outer(axis, axis) + transverse * (np.eye(3) - np.outer(axis, axis))
    model.inertias[joint_id] = pin.Inertia(inertia.mass, lever, sym)


def pinocchio_tiago(symmetric: bool = True):
    path = str(example_robot_data("tiago_description/robots/tiago_no_hand.urdf"))
    full = pin.buildModelFromUrdf(path, pin.JointModelPlanar())
    lock = [full.getJointId(n) for n in ("head_1_joint", "head_2_joint")]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    if symmetric:
        for name in ("wheel_right_joint", "wheel_left_joint"):
            _symmetrize_wheel(model, model.getJointId(name))
    return model, ("wheel_right_joint", "wheel_left_joint")


def pinocchio_on_platform(urdf_path: str, base: BaseParams):
    """A planar platform (mass, CoM, yaw inertia) with the arm's URDF appended at the mount."""
    platform = pin.Model()
    joint = platform.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "platform")
    platform.appendBodyToJoint(
        joint,
        pin.Inertia(
            base.mass,
            np.array([base.com_x, base.com_y, 0.0]),
            np.diag([0.0, 0.0, base.yaw_inertia]),
        ),
        pin.SE3.Identity(),
    )
    frame = platform.addFrame(
        pin.Frame("platform", joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
    )
    arm = pin.buildModelFromUrdf(urdf_path)
    rot = pin.rpy.rpyToMatrix(0.0, 0.0, base.mount_yaw)
    mount = pin.SE3(rot, np.array([base.mount_x, base.mount_y, base.mount_z]))
    # appendModel moves the arm's universe inertia (the UR5's base_link) onto the platform.
    model = pin.appendModel(platform, arm, frame, mount)
    total = sum(model.inertias[i].mass for i in range(model.njoints))
    assert total == pytest.approx(base.mass + sum(i.mass for i in arm.inertias), rel=1e-14)
    return model, None


def _pin_setup(model, ours, wheels):
    """Index maps from (our q, z) to Pinocchio's (q, v)."""
    model.gravity.linear = np.asarray(ours.gravity_vector)
    names = ours.joint_names
    r, b = float(ours.wheel_radius), float(ours.half_track)
    s_r, s_l = ours.wheel_signs
    G = np.zeros((model.nv, ours.n_z))
    G[0, :2] = 0.5 * r * np.array([s_r, s_l])
    G[2, :2] = 0.5 * r / b * np.array([s_r, -s_l])
    if wheels is not None:
        for col, w in enumerate(wheels):
            G[model.joints[model.getJointId(w)].idx_v, col] = 1.0
    for k, n in enumerate(names):
        j = model.joints[model.getJointId(n)]
        assert j.nv == 1
        G[j.idx_v, 2 + k] = 1.0
    return G


def _pin_q(model, ours, q, rng):
    """Pinocchio's configuration for our q (wheel angles random: they must not matter)."""
    out = pin.neutral(model)
    out[:4] = (q[0], q[1], np.cos(q[2]), np.sin(q[2]))
    for n in model.names[1:]:
        j = model.joints[model.getJointId(n)]
        if n in ours.joint_names:
            out[j.idx_q] = q[3 + ours.joint_names.index(n)]
        elif j.nq == 2 and n != "platform":
            phi = rng.uniform(-np.pi, np.pi)
            out[j.idx_q : j.idx_q + 2] = (np.cos(phi), np.sin(phi))
    return out


def _our_terms(ours):
    def terms(q, z):
        return (
            reduced_mass_matrix(ours, q),
            reduced_coriolis_product(ours, q, z, z) + reduced_gravity(ours, q),
            reduced_gravity(ours, q),
            ours.guidance_point(q),
            jacobian_star(ours, q),
        )

    return jax.jit(jax.vmap(terms))


def _states(ours, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(N_STATES, ours.n_q))
    q[:, :2] = rng.uniform(-3.0, 3.0, size=(N_STATES, 2))
    for k, (lo, hi) in enumerate(ours.position_limits):
        if np.isfinite(lo) and np.isfinite(hi):
            q[:, 3 + k] = rng.uniform(lo, hi, size=N_STATES)
    z = rng.normal(0.0, 1.5, size=(N_STATES, ours.n_z))
    return q, z, rng


def _relative(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _cross_check(ours, model, wheels, ee_frame: str, seed: int):
    G = _pin_setup(model, ours, wheels)
    data = model.createData()
    q, z, rng = _states(ours, seed)
    Qs, CDs, Ds, ps, Js = (np.asarray(a) for a in _our_terms(ours)(q, z))
    fid = model.getFrameId(ee_frame)
    worst = dict.fromkeys(("Q", "Cz+D", "D", "p", "J"), 0.0)
    for i in range(N_STATES):
        qp = _pin_q(model, ours, q[i], rng)
        v = G @ z[i]
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        worst["Q"] = max(worst["Q"], _relative(Qs[i], G.T @ M @ G))
        worst["Cz+D"] = max(
            worst["Cz+D"], _relative(CDs[i], G.T @ pin.nonLinearEffects(model, data, qp, v))
        )
        worst["D"] = max(
            worst["D"], _relative(Ds[i], G.T @ pin.computeGeneralizedGravity(model, data, qp))
        )
        pin.framesForwardKinematics(model, data, qp)
        worst["p"] = max(worst["p"], _relative(ps[i], data.oMf[fid].translation))
        J = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        worst["J"] = max(worst["J"], _relative(Js[i], J @ G))
    return worst


@pytest.mark.slow
def test_pinocchio_tiago_reduced_dynamics_and_end_effector():
    ours = tiago()
    model, wheels = pinocchio_tiago()
    assert (ours.n_q, ours.n_z) == (11, 10)
    worst = _cross_check(ours, model, wheels, "arm_tool_link", seed=11)
    assert max(worst.values()) < REL, worst


@pytest.mark.slow
def test_pinocchio_ur5_on_base_reduced_dynamics_and_end_effector():
    ours = ur5_on_base()
    path = str(example_robot_data("ur_description/urdf/ur5_robot.urdf"))
    model, wheels = pinocchio_on_platform(path, BaseParams())
    assert (ours.n_q, ours.n_z) == (9, 8)
    worst = _cross_check(ours, model, wheels, "tool0", seed=12)
    assert max(worst.values()) < REL, worst


@pytest.mark.slow
def test_pinocchio_ur5_on_an_offset_heavier_platform():
    # The platform's centre of mass off the axle, a turned mount and another gravity.
    base = BaseParams(
        mass=41.0,
        com_x=-0.12,
        com_y=0.03,
        yaw_inertia=2.2,
        mount_x=0.05,
        mount_y=-0.1,
        mount_z=0.45,
        mount_yaw=0.7,
        gravity=3.7,
        wheel_radius=0.13,
        half_track=0.27,
    )
    path = str(example_robot_data("ur_description/urdf/ur5_robot.urdf"))
    ours = urdf_robot(path, end_effector="tool0", base=base)
    model, wheels = pinocchio_on_platform(path, base)
    worst = _cross_check(ours, model, wheels, "tool0", seed=13)
    assert max(worst.values()) < REL, worst


def test_tiago_wheel_asymmetry_is_negligible():
    # What the axisymmetric-rotor model drops: Pinocchio with TIAGo's wheels as written.
    ours = tiago()
    exact, wheels = pinocchio_tiago(symmetric=False)
    worst = _cross_check(ours, exact, wheels, "arm_tool_link", seed=14)
    assert 0.0 < worst["Q"] < 1e-8, worst  # measured 8e-10


@pytest.mark.slow
def test_urdf_reference_robot_round_trip(tmp_path):
    # The reference robot exported as a wheeled URDF loads back through the URDF route as
    # the same model: same reduced dynamics, end effector and Jacobian.
    ref = unicycle_rpr(closed_form=False)
    p = ref.params
    path = tmp_path / "ref.urdf"
    path.write_text(to_urdf(p, base="wheels"))
    loaded = urdf_robot(path, end_effector="end_effector", base={"gravity": p.gravity})
    assert loaded.joint_names == ("joint1", "joint2", "joint3")
    assert loaded.prismatic == (False, True, False)
    assert (float(loaded.wheel_radius), float(loaded.half_track)) == (
        p.wheel_radius,
        p.half_track,
    )
    q, z, _ = _states(loaded, seed=15)
    a = [np.asarray(t) for t in _our_terms(loaded)(q, z)]
    b = [np.asarray(t) for t in _our_terms(ref)(q, z)]
    for x, y in zip(a, b, strict=True):
        assert _relative(x, y) < 1e-12
