"""Bad URDF files held to the scenario file's contract (issue 30): exit 2, one line on
stderr naming the file, the joint or link and the attribute, no traceback, nothing written.

Both routes are tried: ``pathfollow robot FILE`` and ``pathfollow run`` of a scenario with
``model = "urdf"``. Nothing here compiles a closed loop (``runner.run_setup`` is replaced by
a failure: an input wrongly accepted would otherwise start a run).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _relhelp import BASE, assert_one_line_error, listing, mutate, run_cli, write_scenario
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pathfollow import runner
from pathfollow.robot import to_urdf
from pathfollow.robot.urdf_robot import MAX_ACTUATED, urdf_robot
from pathfollow.robot.urdf_tree import MAX_URDF_LINKS

#: Hypothesis reuses the test's folders across examples: every example writes its own file.
FAST = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

INERTIA = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>'


def _joint(
    name: str,
    parent: str,
    child: str,
    *,
    xyz: str = "0 0 0.1",
    rpy: str = "0 0 0",
    axis: str = "0 0 1",
    lower: str = "-1",
    upper: str = "1",
    effort: str = "10",
    velocity: str = "2",
) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
        f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
        f'<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="{velocity}"/>'
        "</joint>"
    )


def _link(name: str, *, mass: str = "1", com: str = "0 0 0.05", ixx: str = "0.01") -> str:
    inertia = INERTIA.replace('ixx="0.01"', f'ixx="{ixx}"')
    return (
        f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
        f"{inertia}</inertial></link>"
    )


def wheeled(n: int, leaf_first: bool = False, **first: str) -> str:
    """A differential-drive base carrying a chain of ``n`` revolute joints ``j0 ... j{n-1}``
    (links ``l0 ...``); ``first`` overrides attributes of joint ``j0`` (``xyz``, ``axis``,
    ``lower``, ...) or of link ``l0`` (``mass``, ``com``, ``ixx``)."""
    link_keys = {"mass", "com", "ixx"}
    links = [
        '<link name="base_footprint"/>',
        '<link name="platform"><inertial><mass value="30"/><inertia ixx="1" ixy="0" ixz="0" '
        'iyy="1" iyz="0" izz="1.5"/></inertial></link>',
        '<link name="wheel_right_link"/>',
        '<link name="wheel_left_link"/>',
    ]
    joints = [
        '<joint name="base_joint" type="fixed"><parent link="base_footprint"/>'
        '<child link="platform"/></joint>',
        '<joint name="wheel_right_joint" type="continuous"><parent link="platform"/>'
        '<child link="wheel_right_link"/><origin xyz="0 -0.3 0.1"/><axis xyz="0 1 0"/></joint>',
        '<joint name="wheel_left_joint" type="continuous"><parent link="platform"/>'
        '<child link="wheel_left_link"/><origin xyz="0 0.3 0.1"/><axis xyz="0 1 0"/></joint>',
    ]
    for i in range(n):
        over = first if i == 0 else {}
        links.append(_link(f"l{i}", **{k: v for k, v in over.items() if k in link_keys}))
        joints.append(
            _joint(
                f"j{i}",
                "platform" if i == 0 else f"l{i - 1}",
                f"l{i}",
                **{k: v for k, v in over.items() if k not in link_keys},
            )
        )
    if leaf_first:
        links, joints = links[::-1], joints[::-1]
    return '<robot name="chain">' + "".join(links + joints) + "</robot>\n"


_COUNTER = [0]


def write_urdf(folder: Path, text: str) -> Path:
    _COUNTER[0] += 1
    path = folder / f"robot{_COUNTER[0]}.urdf"
    path.write_text(text, encoding="utf-8")
    return path


def robot_cmd(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code, _, err = run_cli(["robot", str(path), "--end-effector", "l1"], capsys)
    return code, err


def _must_not_simulate(setup: object) -> None:
    raise AssertionError("an invalid input reached the simulation")


@pytest.fixture(autouse=True)
def _no_runs(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(runner.pipeline, "run_setup", _must_not_simulate)


def urdf_scenario(folder: Path, urdf: Path, **plant: object) -> Path:
    """``pathfollow run``'s scenario for the wheeled two-joint robot of ``urdf``."""
    data = mutate(
        BASE,
        ("robot", {"model": "urdf", "urdf": str(urdf), "end_effector": "l1", "q0": [0.0] * 5}),
    )
    if plant:
        data["plant"] = dict(plant)
    return write_scenario(folder, data, f"{urdf.stem}.toml")


def run_scenario(folder: Path, scenario: Path, capsys: pytest.CaptureFixture[str]) -> str:
    before = listing(folder)
    code, _, err = run_cli(["run", str(scenario), "--out", str(folder / "out")], capsys)
    assert code == 2, err
    assert listing(folder) == before, "an invalid input wrote files"
    return err


NOT_FINITE = st.sampled_from(["nan", "inf", "-inf", "1e999"])

JOINT_ATTRIBUTES = {
    "xyz": ("<origin xyz>", lambda v: f"0 {v} 0.1"),
    "rpy": ("<origin rpy>", lambda v: f"{v} 0 0"),
    "axis": ("<axis xyz>", lambda v: f"0 0 {v}"),
    "lower": ("<limit lower>", str),
    "upper": ("<limit upper>", str),
    "effort": ("<limit effort>", str),
    "velocity": ("<limit velocity>", str),
}
LINK_ATTRIBUTES = {
    "mass": ("<mass value>", str),
    "com": ("<inertial><origin xyz>", lambda v: f"0 0 {v}"),
    "ixx": ("<inertia ixx>", str),
}


@FAST
@given(key=st.sampled_from(sorted(JOINT_ATTRIBUTES)), value=NOT_FINITE)
def test_a_non_finite_joint_number_names_file_joint_and_attribute(
    key: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    attribute, form = JOINT_ATTRIBUTES[key]
    path = write_urdf(tmp_path, wheeled(2, **{key: form(value)}))
    code, err = robot_cmd(path, capsys)
    assert code == 2, err
    line = assert_one_line_error(err, "urdf joint 'j0'")
    assert path.name in line and attribute in line and "finite" in line


@FAST
@given(key=st.sampled_from(sorted(LINK_ATTRIBUTES)), value=NOT_FINITE)
def test_a_non_finite_link_number_names_file_link_and_attribute(
    key: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    attribute, form = LINK_ATTRIBUTES[key]
    path = write_urdf(tmp_path, wheeled(2, **{key: form(value)}))
    code, err = robot_cmd(path, capsys)
    assert code == 2, err
    line = assert_one_line_error(err, "urdf link 'l0'")
    assert path.name in line and attribute in line


FINITE = st.floats(-1e6, 1e6, allow_nan=False)


@FAST
@given(lower=FINITE, upper=FINITE)
def test_joint_limits_are_ordered(
    lower: float, upper: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_urdf(tmp_path, wheeled(2, lower=repr(lower), upper=repr(upper)))
    code, err = robot_cmd(path, capsys)
    if lower <= upper:
        assert code == 0, err
        return
    assert code == 2, err
    line = assert_one_line_error(err, "urdf joint 'j0'")
    assert "<limit lower>" in line and "swap" in line and ".." not in line


@FAST
@given(which=st.sampled_from(["effort", "velocity"]), value=st.floats(-1e9, -1e-9))
def test_negative_effort_and_velocity_limits_are_refused(
    which: str, value: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_urdf(tmp_path, wheeled(2, **{which: repr(value)}))
    code, err = robot_cmd(path, capsys)
    assert code == 2, err
    line = assert_one_line_error(err, "urdf joint 'j0'")
    assert f"<limit {which}>" in line and "negative" in line


def test_a_zero_effort_limit_is_accepted_as_urdf_files_write_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # ROS URDFs (Romeo's in example-robot-data: 50 joints) write effort="0" for "unknown".
    code, err = robot_cmd(write_urdf(tmp_path, wheeled(2, effort="0")), capsys)
    assert code == 0, err


def test_a_long_chain_listed_leaf_first_is_walked_without_recursion(tmp_path: Path) -> None:
    n = MAX_URDF_LINKS - 10  # far deeper than Python's recursion limit allows a recursion
    path = write_urdf(tmp_path, wheeled(n, leaf_first=True))
    model = urdf_robot(path, end_effector=f"l{n - 1}", actuated=["j0", "j1", f"j{n - 1}"])
    # q follows the file's order (leaf first); each frame hangs from the right one.
    assert model.joint_names == (f"j{n - 1}", "j1", "j0")
    assert model.parents == (2, 3, 0)


def test_a_chain_with_too_many_actuated_joints_is_refused_before_compiling(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_urdf(tmp_path, wheeled(MAX_ACTUATED + 1, leaf_first=True))
    code, _, err = run_cli(["robot", str(path)], capsys)
    assert code == 2, err
    line = assert_one_line_error(err, "robot.urdf")
    assert f"{MAX_ACTUATED + 1} actuated joints" in line and "robot.actuated" in line
    assert "RecursionError" not in err


def test_a_urdf_with_too_many_links_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_urdf(tmp_path, wheeled(MAX_URDF_LINKS))
    code, _, err = run_cli(["robot", str(path)], capsys)
    assert code == 2, err
    assert str(MAX_URDF_LINKS) in assert_one_line_error(err, "robot.urdf")


@pytest.mark.parametrize(
    ("change", "field", "attribute"),
    [
        ({"xyz": "0 nan 0.1"}, "urdf joint 'j0'", "<origin xyz>"),
        ({"lower": "1", "upper": "-1"}, "urdf joint 'j0'", "<limit lower>"),
        ({"effort": "-5"}, "urdf joint 'j0'", "<limit effort>"),
        ({"mass": "inf"}, "urdf link 'l0'", "<mass value>"),
    ],
    ids=["nan-origin", "limits-reversed", "negative-effort", "inf-mass"],
)
def test_run_of_a_bad_urdf_is_one_line_naming_the_urdf_not_q0(
    change: dict[str, str],
    field: str,
    attribute: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    urdf = write_urdf(tmp_path, wheeled(2, **change))
    err = run_scenario(tmp_path, urdf_scenario(tmp_path, urdf), capsys)
    line = assert_one_line_error(err, field)
    assert attribute in line and "robot.q0" not in line
    assert "Warning" not in err  # NumPy's RuntimeWarnings


def test_run_of_a_too_large_urdf_robot_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = write_urdf(tmp_path, wheeled(MAX_ACTUATED + 1))
    err = run_scenario(tmp_path, urdf_scenario(tmp_path, urdf), capsys)
    assert "actuated joints" in assert_one_line_error(err, "robot.urdf")


@pytest.mark.parametrize("key", ["mass", "wheel_radius", "mount_z"])
def test_plant_params_on_a_urdf_robot_with_its_own_base_blame_plant_params(
    key: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = write_urdf(tmp_path, wheeled(2))
    scenario = urdf_scenario(tmp_path, urdf, params={key: 0.5})
    err = run_scenario(tmp_path, scenario, capsys)
    line = assert_one_line_error(err, f"plant.params.{key}")
    assert "robot.base" not in line and "only gravity" in line


def test_plant_params_gravity_on_a_urdf_robot_is_accepted(tmp_path: Path) -> None:
    from pathfollow.scenario import load_scenario, robot_model

    urdf = write_urdf(tmp_path, wheeled(2))
    scenario = load_scenario(urdf_scenario(tmp_path, urdf, params={"gravity": 9.0}))
    plant = runner.assembly._plant(scenario, robot_model(scenario))
    assert float(plant.model.gravity()[2]) == pytest.approx(-9.0)


def test_the_reference_robot_urdf_still_reads(tmp_path: Path) -> None:
    path = write_urdf(tmp_path, to_urdf(base="wheels"))
    assert urdf_robot(path, end_effector="end_effector").n_m == 3
