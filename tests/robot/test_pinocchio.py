"""The JAX model against Pinocchio's rigid-body algorithms on the generated URDF.

The URDF is the unconstrained system of eq. 13; its joints (prismatic x, prismatic y,
revolute z, revolute z, prismatic z, revolute y) each have one coordinate, so Pinocchio's
``q`` and ``v`` are the model's ``q`` and ``qdot`` index for index (checked below).
"""

from __future__ import annotations

import numpy as np
import pytest

from pathfollow.robot import UnicycleRPRParams, to_urdf, unicycle_rpr

pin = pytest.importorskip("pinocchio", reason="Pinocchio (PyPI 'pin', extra [pinocchio]) absent")

TOL = 1e-9
OTHER = UnicycleRPRParams(
    wheel_radius=0.15,
    half_track=0.25,
    platform_mass=44.0,
    platform_inertia=2.5,
    mount_offset=-0.1,
    mount_height=0.45,
    link1_mass=3.0,
    link1_inertia=0.05,
    link2_mass=1.2,
    link2_inertia=0.01,
    link3_mass=2.2,
    link3_length=1.1,
    gravity=3.7,
)


def build_pinocchio(params: UnicycleRPRParams):
    model = pin.buildModelFromXML(to_urdf(params))
    model.gravity.linear = np.array([0.0, 0.0, -params.gravity])
    return model, model.createData()


@pytest.fixture(scope="module", params=["default", "other"])
def params(request: pytest.FixtureRequest) -> UnicycleRPRParams:
    return UnicycleRPRParams() if request.param == "default" else OTHER


def test_pinocchio_coordinates_coincide_with_the_models(params):
    model, _ = build_pinocchio(params)
    assert (model.nq, model.nv) == (6, 6)
    names = [model.names[i] for i in range(1, model.njoints)]
    assert names == ["base_x", "base_y", "base_yaw", "joint1", "joint2", "joint3"]
    assert [model.joints[i].idx_q for i in range(1, model.njoints)] == list(range(6))
    assert [model.joints[i].idx_v for i in range(1, model.njoints)] == list(range(6))
    kinds = [model.joints[i].shortname() for i in range(1, model.njoints)]
    assert kinds == [
        "JointModelPX",
        "JointModelPY",
        "JointModelRZ",
        "JointModelRZ",
        "JointModelPZ",
        "JointModelRY",
    ]
    total = sum(model.inertias[i].mass for i in range(model.njoints))
    expected = params.platform_mass + params.link1_mass + params.link2_mass + params.link3_mass
    assert total == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("closed_form", [True, False], ids=["closed", "bodies"])
def test_pinocchio_mass_matrix_coriolis_and_gravity(params, closed_form, fns, states):
    model = unicycle_rpr(params, closed_form=closed_form)
    pmodel, pdata = build_pinocchio(params)
    q, _z = states
    qd = np.random.default_rng(3).normal(0.0, 2.0, size=q.shape)  # any velocity
    Q, C, D = (np.asarray(a) for a in fns.full(model, q, qd))
    worst = {"Q": 0.0, "Cqd+D": 0.0, "D": 0.0}
    for i in range(len(q)):
        m = pin.crba(pmodel, pdata, q[i])
        m = np.triu(m) + np.triu(m, 1).T  # crba fills the upper triangle
        rnea = pin.rnea(pmodel, pdata, q[i], qd[i], np.zeros(6))
        grav = pin.computeGeneralizedGravity(pmodel, pdata, q[i])
        worst["Q"] = max(worst["Q"], np.max(np.abs(m - Q[i])))
        worst["Cqd+D"] = max(worst["Cqd+D"], np.max(np.abs(rnea - (C[i] @ qd[i] + D[i]))))
        worst["D"] = max(worst["D"], np.max(np.abs(grav - D[i])))
    print(f"max deviation from Pinocchio over {len(q)} states: {worst}")
    assert max(worst.values()) <= TOL


def test_pinocchio_end_effector_and_jacobian_star(params, fns, states):
    model = unicycle_rpr(params)
    pmodel, pdata = build_pinocchio(params)
    frame = pmodel.getFrameId("end_effector", pin.FrameType.BODY)
    q, _ = states
    p = np.asarray(fns.p(model, q))
    J = np.asarray(fns.J(model, q))
    Gf = np.asarray(fns.G_f(model, q))
    for i in range(len(q)):
        pin.computeJointJacobians(pmodel, pdata, q[i])
        pin.updateFramePlacements(pmodel, pdata)
        np.testing.assert_allclose(pdata.oMf[frame].translation, p[i], rtol=0, atol=TOL)
        jac = pin.getFrameJacobian(pmodel, pdata, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(jac[:3] @ Gf[i], J[i], rtol=0, atol=TOL)
