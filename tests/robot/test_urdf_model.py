"""URDF robots: reading and validating URDFs, the model's own consistency, scenario keys."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pathfollow  # noqa: F401
from pathfollow.errors import InputError
from pathfollow.robot.builtin_urdf import tiago, ur5_on_base
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.reduction import reduced_mass_matrix
from pathfollow.robot.urdf import to_urdf
from pathfollow.robot.urdf_base import BaseParams
from pathfollow.robot.urdf_robot import urdf_robot
from pathfollow.robot.urdf_tree import read_urdf
from pathfollow.scenario import load_scenario, scenario_from_mapping

ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"><inertial><mass value="2"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="upper">{upper}</link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/></joint>
  <joint name="tool" type="fixed"><parent link="upper"/><child link="tip"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/></joint>
  {extra}
</robot>
"""
GOOD_UPPER = (
    '<inertial><origin xyz="0 0 0.25"/><mass value="1.5"/>'
    '<inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.001"/></inertial>'
)


def write(tmp_path, upper: str = GOOD_UPPER, extra: str = "") -> str:
    path = tmp_path / "arm.urdf"
    path.write_text(ARM.format(upper=upper, extra=extra))
    return str(path)


def test_an_arm_only_urdf_builds_on_the_default_platform(tmp_path):
    model = urdf_robot(write(tmp_path), end_effector="tip")
    assert (model.n_q, model.n_z, model.joint_names) == (4, 3, ("shoulder",))
    # Platform 30 kg + the arm's base link (2 kg, fixed to the mount) in one body.
    np.testing.assert_allclose(np.asarray(model.masses), [32.0, 1.5])
    # At q = 0 the tip is 0.6 m above the mount at (0.2, 0, 0.3).
    np.testing.assert_allclose(model.guidance_point(jnp.zeros(4)), [0.2, 0.0, 0.9], atol=1e-15)
    assert model.joint_limits["shoulder"] == (-2.0, 2.0, 3.0, 30.0)
    assert model.labels.u == ("tau_R", "tau_L", "tau_shoulder")


@pytest.mark.parametrize(
    ("upper", "extra", "field", "words"),
    [
        (
            '<inertial><mass value="0"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" '
            'izz="0.1"/></inertial>',
            "",
            "urdf link 'upper'",
            "non-zero inertia",
        ),
        (
            '<inertial><mass value="-1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" '
            'izz="0"/></inertial>',
            "",
            "urdf link 'upper'",
            "mass",
        ),
        (
            '<inertial><mass value="1"/><inertia ixx="0.1" ixy="0.5" ixz="0" iyy="0.1" iyz="0" '
            'izz="0.1"/></inertial>',
            "",
            "urdf link 'upper'",
            "not positive semi-definite",
        ),
        (
            GOOD_UPPER,
            '<joint name="loop" type="fixed"><parent link="tip"/><child link="upper"/></joint>',
            "urdf joint 'loop'",
            "already has the parent joint",
        ),
        (
            GOOD_UPPER,
            '<link name="a"/><link name="b"/>'
            '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>',
            "urdf link 'a'",
            "cycle",
        ),
        (
            GOOD_UPPER,
            '<joint name="dangling" type="fixed"><parent link="tip"/><child link="nowhere"/>'
            "</joint>",
            "urdf joint 'dangling'",
            "missing link 'nowhere'",
        ),
    ],
    ids=["zero-mass", "negative-mass", "not-pd", "two-parents", "cycle", "missing-link"],
)
def test_bad_urdfs_name_the_link_or_joint(tmp_path, upper, extra, field, words):
    with pytest.raises(InputError) as info:
        read_urdf(write(tmp_path, upper, extra))
    assert info.value.field == field
    assert words in info.value.message


def test_missing_file_and_unknown_names(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_urdf(tmp_path / "none.urdf")
    path = write(tmp_path)
    with pytest.raises(InputError, match="no link named 'tipp'; did you mean 'tip'") as info:
        urdf_robot(path, end_effector="tipp")
    assert info.value.field == "robot.end_effector"
    with pytest.raises(InputError, match="no joint named 'shoulderr'"):
        urdf_robot(path, end_effector="tip", actuated=["shoulderr"])
    with pytest.raises(InputError, match="fixed, not movable"):
        urdf_robot(path, end_effector="tip", actuated=["tool"])


def test_a_urdf_with_its_own_base_refuses_platform_parameters(tmp_path):
    path = tmp_path / "ref.urdf"
    path.write_text(to_urdf(base="wheels"))
    with pytest.raises(InputError, match="has its own base") as info:
        urdf_robot(path, end_effector="end_effector", base={"mass": 10.0})
    assert info.value.field == "robot.base.mass"


@pytest.mark.slow
@pytest.mark.parametrize("build", [tiago, ur5_on_base], ids=["tiago", "ur5"])
def test_urdf_mass_matrix_equals_the_energy_route(build):
    # Geometric Jacobians against the Hessian of T from the bodies' poses (autodiff).
    model = build()
    rng = np.random.default_rng(5)
    qs = jnp.asarray(rng.uniform(-np.pi, np.pi, (20, model.n_q)))

    @eqx.filter_jit
    def both(model, qs):
        # One program each side (run op by op, the vmaps compiled hundreds of small ones).
        slow = jax.vmap(lambda q: MobileManipulator.mass_matrix(model, q))(qs)
        fast = jax.vmap(model.mass_matrix)(qs)
        return fast, slow, jax.vmap(model.frame_transforms)(qs), jax.vmap(model.guidance_point)(qs)

    fast, slow, frames, tips = both(model, qs)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12 * float(jnp.abs(slow).max()))
    np.testing.assert_allclose(frames[:, -1, :3, 3], tips, atol=1e-14)
    assert len(model.frame_parents) == frames.shape[1]


def _scaled(model, s):
    # Every mass and inertia times s: Q scales by s (the armature is TIAGo's only).
    return eqx.tree_at(
        lambda m: (m.masses, m.inertias), model, (model.masses * s, model.inertias * s)
    )


def test_urdf_parameters_are_array_leaves_one_compilation_serves_every_mass():
    model = ur5_on_base()
    q = jnp.asarray(np.random.default_rng(2).normal(size=model.n_q))

    @jax.jit
    def q_star(m, q):
        return reduced_mass_matrix(m, q)

    a = q_star(model, q)
    b = q_star(_scaled(model, 1.5), q)
    assert q_star._cache_size() == 1
    np.testing.assert_allclose(b, 1.5 * a, rtol=1e-13, atol=1e-15)
    # A batch can vary them.
    batch = jax.vmap(lambda s: reduced_mass_matrix(_scaled(model, s), q))(jnp.array([1.0, 1.5]))
    np.testing.assert_allclose(batch[1], b, rtol=1e-13, atol=1e-15)


def test_base_params_validate_and_wheel_effort_may_be_infinite():
    assert BaseParams().wheel_effort == float("inf")
    with pytest.raises(InputError, match=r"robot\.base\.mass"):
        BaseParams(mass=-1.0)
    with pytest.raises(InputError, match="unknown parameter"):
        BaseParams.from_mapping({"mas": 1.0})


def test_scenario_urdf_keys(tmp_path):
    base = load_scenario("paper-k4").model_dump()
    urdf = write(tmp_path)
    scenario_file = tmp_path / "mine.toml"
    robot = {"model": "urdf", "urdf": "arm.urdf", "end_effector": "tip", "q0": [0, 0, 0, 0.5]}
    import tomllib  # noqa: F401  (the file is written by hand below)

    points = base["path"]["control_points"]
    scenario_file.write_text(
        "[path]\ncontrol_points = " + str([list(p) for p in points]) + "\ndegree = 4\n"
        '[robot]\nmodel = "urdf"\nurdf = "arm.urdf"\nend_effector = "tip"\n'
        "q0 = [0, 0, 0, 0.5]\n[robot.base]\nmass = 20.0\n"
    )
    sc = load_scenario(scenario_file)
    assert sc.robot.urdf == urdf  # resolved beside the scenario file
    assert sc.robot.parameters() == {"mass": 20.0}
    with pytest.raises(InputError, match="takes its parameters from") as info:
        scenario_from_mapping(base | {"robot": robot | {"params": {"mass": 1.0}}})
    assert info.value.field == "robot.params"
    with pytest.raises(InputError, match="required") as info:
        scenario_from_mapping(base | {"robot": {"model": "urdf", "urdf": urdf}})
    assert info.value.field == "robot.end_effector"
    with pytest.raises(InputError, match='only for model = "urdf"') as info:
        scenario_from_mapping(base | {"robot": {"model": "unicycle-rpr", "end_effector": "x"}})
    assert info.value.field == "robot.end_effector"
    with pytest.raises(InputError, match=r"robot\.base\.mas"):
        scenario_from_mapping(base | {"robot": {"model": "tiago", "base": {"mas": 1.0}}})


@pytest.mark.slow
@pytest.mark.parametrize("build", [tiago, ur5_on_base], ids=["tiago", "ur5"])
def test_urdf_newton_euler_coriolis_equals_christoffel_symbols(build):
    from pathfollow.robot.reduction import christoffel_product, coriolis_product

    model = build()
    rng = np.random.default_rng(6)
    q, a, b = (jnp.asarray(rng.normal(size=(20, model.n_q))) for _ in range(3))

    @eqx.filter_jit
    def products(model, q, a, b):
        fast = jax.vmap(lambda q, a, b: coriolis_product(model, q, a, b))(q, a, b)
        slow = jax.vmap(lambda q, a, b: christoffel_product(model, q, a, b))(q, a, b)
        swapped = jax.vmap(lambda q, a, b: coriolis_product(model, q, b, a))(q, a, b)
        return fast, slow, swapped

    fast, slow, swapped = products(model, q, a, b)
    scale = float(jnp.abs(slow).max())
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fast, swapped, rtol=0, atol=1e-12 * scale)


@pytest.mark.slow
def test_a_payload_on_a_urdf_robot_enters_its_coriolis_terms():
    from pathfollow.robot.payload import with_payload
    from pathfollow.robot.reduction import christoffel_product, coriolis_product

    bare = ur5_on_base()
    heavy = with_payload(bare, 2.0)
    rng = np.random.default_rng(8)
    q, a = (jnp.asarray(rng.normal(size=bare.n_q)) for _ in range(2))

    @eqx.filter_jit
    def products(heavy, bare, q, a):
        return (
            coriolis_product(heavy, q, a, a),
            christoffel_product(heavy, q, a, a),
            coriolis_product(bare, q, a, a),
        )

    with_load, by_christoffel, without = products(heavy, bare, q, a)
    np.testing.assert_allclose(with_load, by_christoffel, atol=1e-12)
    # The payload's own share, 2 kg at the tool: not the bare robot's product.
    assert float(jnp.abs(with_load - without).max()) > 1e-3


def test_the_summary_names_the_inputs_and_reports_peaks_over_the_urdf_limits():
    from pathfollow.robot import unicycle_rpr
    from pathfollow.runner import robot_summary

    peaks = [54.9, 55.0, 472.0, 86.0, 27.4, 2.68, 8.23, 0.0126, 0.209, 0.00023]
    s = robot_summary("tiago", tiago(), {"max_abs_control_after_1s": peaks})
    assert s["inputs"][:3] == ["tau_R", "tau_L", "f_torso_lift_joint"]
    assert s["effort_limits"][:3] == [6.0, 6.0, 2000.0]
    assert s["over_effort_limit_after_1s"] == {
        "tau_R": 9.15,
        "tau_L": 9.167,
        "tau_arm_1_joint": 2.205,
    }
    ref = robot_summary("unicycle-rpr", unicycle_rpr(), {"max_abs_control_after_1s": [1.0] * 5})
    assert ref["inputs"] == ["tau_R", "tau_L", "tau_1", "f_2", "tau_3"]
    assert "effort_limits" not in ref  # the reference robot has none
