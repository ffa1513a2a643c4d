"""Rotor inertia (``[robot] armature``): into ``Q*`` exactly, into MuJoCo's
``joint.armature``, checked at the edge; and the sample-time bound it moves, printed by
``pathfollow robot`` and enforced before a digital run compiles."""

from __future__ import annotations

import time

import jax
import numpy as np
import pytest

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow import runner
from pathfollow.errors import InputError
from pathfollow.robot.builtin_urdf import TIAGO_ARMATURE, example_robot_data, tiago, tiago_geared
from pathfollow.robot.reduction import reduced_mass_matrix
from pathfollow.robot.registry import make_robot
from pathfollow.robot.urdf_robot import urdf_robot
from pathfollow.scenario import load_scenario, robot_model, scenario_from_mapping

cli = pytest.importorskip("pathfollow.cli", reason="the CLI package does not import")

UR5 = "ur_description/urdf/ur5_robot.urdf"


def _q_star(model, q: np.ndarray) -> np.ndarray:
    return np.asarray(jax.jit(jax.vmap(lambda x: reduced_mass_matrix(model, x)))(q))


def test_armature_enters_q_star_exactly_as_pinocchios_armature():
    """tiago-geared against Pinocchio's TIAGo with ``model.armature`` on the same joints
    (wheels, prismatic torso, arm): ``G^T (M + diag(armature)) G`` at random states."""
    pin = pytest.importorskip("pinocchio")
    # The Pinocchio comparison's own helpers (tests/robot is on the path, as _relhelp is).
    from test_urdf_pinocchio import _pin_q, _pin_setup, _relative, _states, pinocchio_tiago

    ours = tiago_geared()
    model, wheels = pinocchio_tiago()
    for name, value in TIAGO_ARMATURE.items():
        model.armature[model.joints[model.getJointId(name)].idx_v] = value
    G = _pin_setup(model, ours, wheels)
    data = model.createData()
    q, _, rng = _states(ours, seed=31)
    q = q[:10]
    ours_q = _q_star(ours, q)
    worst = 0.0
    for i in range(len(q)):
        M = pin.crba(model, data, _pin_q(model, ours, q[i], rng))
        M = np.triu(M) + np.triu(M, 1).T
        worst = max(worst, _relative(ours_q[i], G.T @ M @ G))
    assert worst < 1e-10
    # And exactly as a diagonal on z: Q* of plain TIAGo plus diag(armature).
    plain = _q_star(tiago(), q)
    added = np.array([TIAGO_ARMATURE[n] for n in ("wheel_right_joint", "wheel_left_joint")])
    added = np.concatenate([added, [TIAGO_ARMATURE[n] for n in ours.joint_names]])
    np.testing.assert_allclose(
        ours_q - plain, np.broadcast_to(np.diag(added), plain.shape), atol=1e-12
    )


def test_armature_of_an_arm_only_urdf_is_on_its_joints_and_overrides_merge():
    path = example_robot_data(UR5)
    model = urdf_robot(path, end_effector="tool0", armature={"wrist_3_joint": 0.02})
    assert np.asarray(model.armature()).tolist() == [0.0] * 7 + [0.02]
    # A scenario's table overrides tiago-geared's joint by joint.
    geared = make_robot("tiago-geared", None, None, {"arm_7_joint": 0.5})
    assert float(geared.armature()[-1]) == 0.5
    assert float(geared.armature()[-2]) == TIAGO_ARMATURE["arm_6_joint"]
    assert make_robot("tiago").armature()[2:].tolist() == [0.0] * 8  # unchanged built-in


@pytest.mark.parametrize(
    ("armature", "expected"),
    [
        ({"arm_7_jont": 0.1}, "robot.armature.arm_7_jont: .*no joint named 'arm_7_jont'; did "
         "you mean 'arm_7_joint'\\?"),
        ({"arm_7_joint": -0.1}, "robot.armature.arm_7_joint: must be finite and >= 0"),
        ({"arm_7_joint": float("nan")}, "robot.armature.arm_7_joint: must be finite"),
        ({"arm_7_joint": float("inf")}, "robot.armature.arm_7_joint: must be finite"),
        ({"head_1_joint": 0.1}, "robot.armature.head_1_joint: joint 'head_1_joint' is locked"),
        ({"arm_tool_joint": 0.1}, "robot.armature.arm_tool_joint: joint 'arm_tool_joint' is "
         "fixed"),
    ],
)  # fmt: skip
def test_armature_is_checked_at_the_edge(armature, expected):
    with pytest.raises(InputError, match=expected) as exc:
        make_robot("tiago", None, None, armature)
    assert "\n" not in str(exc.value)


def test_armature_from_a_scenario_and_its_errors_name_the_field():
    data = load_scenario("tiago-paper-path").model_dump()
    data["robot"]["armature"] = {"arm_7_joint": 0.05, "wheel_left_joint": 1e-3}
    model = robot_model(scenario_from_mapping(data))
    assert float(model.armature()[-1]) == 0.05
    data["robot"]["armature"] = {"arm_7_joint": "heavy"}
    with pytest.raises(InputError) as exc:
        scenario_from_mapping(data)
    assert exc.value.field.startswith("robot.armature")
    ref = load_scenario("paper-k4").model_dump()
    ref["robot"]["armature"] = {"joint1": 0.1}
    with pytest.raises(InputError, match=r"robot\.armature\.joint1: applies to URDF robots only"):
        robot_model(scenario_from_mapping(ref))


def test_mujoco_joint_armature_is_the_models_armature():
    """Read back from the compiled MjModel: ``dof_armature`` of every wheel and arm joint,
    and MuJoCo's own joint-space inertia differs from plain TIAGo's by exactly that."""
    mujoco = pytest.importorskip("mujoco")
    from pathfollow.sim.mujoco_model import WHEEL_JOINTS, mujoco_spec

    geared, plain = mujoco_spec(tiago_geared()), mujoco_spec(tiago())
    m = geared.model
    names = (*WHEEL_JOINTS, *geared.arm_joints)
    dofs = [int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in names]
    expected = np.asarray(tiago_geared().armature()) - np.asarray(tiago().armature())
    np.testing.assert_array_equal(m.dof_armature[dofs], expected)
    assert plain.model.dof_armature.max() == 0.0

    def full_m(mm):
        d = mujoco.MjData(mm)
        mujoco.mj_forward(mm, d)
        out = np.zeros((mm.nv, mm.nv))
        mujoco.mj_fullM(mm, d, out)
        return out

    diff = full_m(m) - full_m(plain.model)
    want = np.zeros(m.nv)
    want[dofs] = expected
    np.testing.assert_allclose(diff, np.diag(want), atol=1e-12)


def _digital(allow: bool | None = None) -> dict:
    data = load_scenario("paper-k4-digital").model_dump()
    if allow is not None:
        data["controller"]["allow_unstable_sample_time"] = allow
    return data


def _no_simulation(setup):
    raise AssertionError("the run reached the simulation")


def test_a_digital_run_beyond_the_sample_time_bound_is_refused_before_it_compiles(
    tmp_path, capsys, monkeypatch
):
    """The CLI refuses it in one line naming controller.sample_time, with the bound and the
    fixes, exit 2, in seconds and without simulating (simulate is a trap here)."""
    from importlib import resources

    monkeypatch.setattr(runner.pipeline, "run_setup", _no_simulation)
    text = (resources.files("pathfollow") / "scenarios" / "paper-k4-digital.toml").read_text()
    file = tmp_path / "digital.toml"
    file.write_text(text.replace("allow_unstable_sample_time = true", ""))
    out = tmp_path / "out"
    start = time.perf_counter()
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", str(file), "--out", str(out), "--no-figures", "--no-animation"])
    elapsed = time.perf_counter() - start
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert exc.value.code == 2 and len(err) == 1, err
    assert err[0].startswith("error: controller.sample_time: = 1 ms is above the stable bound")
    for fix in ("0.339 ms", "controller.Kd", "robot.armature", "allow_unstable_sample_time"):
        assert fix in err[0], err[0]
    assert not out.exists() and elapsed < 60.0


def test_the_sample_time_bound_is_a_warning_where_the_scenario_allows_it(tmp_path, capsys):
    """paper-k4-digital diverges on purpose (its description says so): it opts out and is
    warned, on stderr before the run starts; within the bound nothing is said; studies and
    sweeps (prepare) are not refused."""
    from pathfollow.cli.run_cmd import console_stage

    setup = runner.prepare(load_scenario("paper-k4-digital"))
    warning = runner.check_sample_time(setup)
    assert warning is not None and "allowed: controller.allow_unstable_sample_time" in warning
    with console_stage("simulate", setup, tmp_path):
        pass
    assert f"pathfollow: warning: {warning}" in capsys.readouterr().err
    assert setup.ts_bound == pytest.approx(runner.sample_time_bound(setup.ts_bound * 250.0, 500.0))
    refused = scenario_from_mapping(_digital(allow=False))
    with pytest.raises(InputError, match=r"controller\.sample_time"):
        runner.check_sample_time(runner.prepare(refused))
    within = _digital(allow=False)
    within["controller"]["sample_time"] = 1e-4
    assert runner.check_sample_time(runner.prepare(scenario_from_mapping(within))) is None


def _robot_out(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        cli.main(["robot", *argv])
    out = capsys.readouterr().out
    assert exc.value.code == 0, out
    return out


def test_robot_command_prints_lambda_min_and_the_sample_time_bound_with_armature(capsys):
    plain = _robot_out(["tiago"], capsys)
    assert "lambda_min = 3.973e-06" in plain and "mostly along arm_7_jointdot" in plain
    assert "Ts < 2 lambda_min(Q*)/K_d = 15.9 ns at K_d = 500" in plain
    assert "more robot.armature on arm_7_joint" in plain
    geared = _robot_out(["tiago-geared", "--Kd", "50"], capsys)
    assert "lambda_min = 0.03" in geared and "arm_7_jointdot 0.03" in geared
    assert "Ts < 2 lambda_min(Q*)/K_d = 1.2 ms at K_d = 50" in geared
    # A scenario: its robot at its q0 and its K_d (the bound prepare computes).
    scenario = _robot_out(["paper-k4-digital"], capsys)
    assert "at the scenario's q0" in scenario and "339 us at K_d = 500" in scenario
    assert "the scenario's controller.sample_time: 1 ms" in scenario
    with pytest.raises(SystemExit) as exc:
        cli.main(["robot", "tiago", "--Kd", "-1"])
    assert exc.value.code == 2


def test_armature_reaches_the_mujoco_plant_and_the_bound_of_a_scenario():
    """``[robot] armature`` through prepare: the controller's Q*, the MuJoCo plant's
    ``dof_armature`` and the sample-time bound (UR5 on MuJoCo, the issue's 0.68 ms case)."""
    mujoco = pytest.importorskip("mujoco")
    data = load_scenario("ur5-paper-path").model_dump()
    data["plant"] = {"kind": "mujoco"}
    data["controller"].update(Kd=50.0, sample_time=5e-4)
    bare = runner.prepare(scenario_from_mapping(data))
    data["robot"]["armature"] = {"wrist_3_joint": 0.02, "wrist_2_joint": 0.02}
    geared = runner.prepare(scenario_from_mapping(data))
    assert bare.ts_bound == pytest.approx(0.684e-3, rel=1e-3)
    assert geared.ts_bound > 1.5 * bare.ts_bound
    m = geared.plant.model
    for name in ("wrist_2_joint", "wrist_3_joint"):
        joint = mujoco.mj_name2id(
            m, mujoco.mjtObj.mjOBJ_JOINT, name.replace("_joint", "_link_joint")
        )
        assert m.dof_armature[m.jnt_dofadr[joint]] == 0.02
    assert bare.plant.model.dof_armature.max() == 0.0
