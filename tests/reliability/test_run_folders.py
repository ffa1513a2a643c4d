"""Run folders describe their run (issue 30): the resolved scenario is saved in the folder
and everything that reports the run rebuilds it from there, never from a built-in of the
same name; a missing, truncated, damaged or foreign file is one line naming it and the
fix (re-run the scenario), exit 2, no traceback and nothing written.

The folders are written by the real writer (:func:`pathfollow.runner.write_results`,
through :func:`pathfollow.runner.run_scenario` where the scenario's own robot matters)
with a synthetic trajectory: only the slow test at the end runs a closed loop.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from _relhelp import (
    BASE,
    PAPER_POINTS,
    assert_one_line_error,
    listing,
    mutate,
    run_cli,
    synthetic_trajectory,
    temp_files,
    write_scenario,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pathfollow import runner
from pathfollow.errors import InputError
from pathfollow.run_folder import (
    ROBOT_FILE,
    SCENARIO_FILE,
    read_run_scenario,
    read_summary,
    read_trajectory,
    save_scenario,
)
from pathfollow.scenario import builtin_names, load_scenario, scenario_from_mapping
from pathfollow.viz.html_report import run_page

#: A one-joint arm (the shape of tests/robot/test_urdf_model.py's): inputs tau_R, tau_L,
#: tau_shoulder, n_q = 4; nothing like paper-k4's unicycle-rpr.
ARM_URDF = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"><inertial><mass value="2"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="upper"><inertial><origin xyz="0 0 0.25"/><mass value="1.5"/>
    <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.001"/></inertial></link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/></joint>
  <joint name="tool" type="fixed"><parent link="upper"/><child link="tip"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/></joint>
</robot>
"""
#: The paper's polygon moved by (10, -5, 0.2): the same shape, elsewhere.
USER_POINTS = [[x + 10.0, y - 5.0, z + 0.2] for x, y, z in PAPER_POINTS]
#: A user's scenario that calls itself paper-k4, on another path with another robot.
USER_PAPER_K4: dict[str, Any] = mutate(
    BASE,
    ("name", "paper-k4"),
    ("path.control_points", USER_POINTS),
    ("robot", {"model": "urdf", "urdf": "arm.urdf", "end_effector": "tip",
               "q0": [10.0, -5.0, 0.0, 0.5]}),
)  # fmt: skip


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _trajectory(n: int, n_q: int, n_u: int) -> dict[str, np.ndarray]:
    """Arrays shaped like a run of a robot with ``n_q`` coordinates and ``n_u`` inputs."""
    t = np.linspace(0.0, 0.05, n)
    rng = np.random.default_rng(1)
    return {
        "t": t,
        "q": np.column_stack([10.0 + t, -5.0 + t, *([0.1 * t] * (n_q - 2))]),
        "z": rng.standard_normal((n, n_u)),
        "controls": rng.standard_normal((n, n_u)),
        "d": 1e-3 * rng.standard_normal((n, 3)),
        "d_des": np.zeros((n, 3)),
        "p": np.column_stack([10.0 + t, -5.0 + t, 0.9 + 0 * t]),
        "r": np.column_stack([10.0 + t, -5.0 + t, 1.0 + 0 * t]),
        "path_param": 0.5 * t,
    }


def _summary(name: str, inputs: list[str]) -> dict[str, Any]:
    return {
        "scenario": name,
        "completed": True,
        "status": "completed",
        "t_end": 0.05,
        "robot": {"model": "?", "inputs": inputs, "input_units": ["N m"] * len(inputs)},
    }


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    """A run folder of the short reference-robot scenario (named ``short``), written by
    the real writer: run-scenario.toml, trajectory.npz, summary.json."""
    scenario = scenario_from_mapping(BASE)
    result = runner.RunResult(
        SimpleNamespace(scenario=scenario),  # type: ignore[arg-type]
        synthetic_trajectory(11, 0),
        _summary(scenario.name, ["tau_R", "tau_L", "tau_1", "f_2", "tau_3"]),
        None,  # type: ignore[arg-type]
    )
    out = tmp_path / "run"
    runner.write_results(result, out, figures=False, animation=False)
    return out


# -- the saved scenario -----------------------------------------------------------------


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_reads_back_equal_from_its_saved_file(tmp_path: Path, name: str) -> None:
    scenario = load_scenario(name)
    (written,) = save_scenario(scenario, tmp_path)
    assert written == tmp_path / SCENARIO_FILE
    assert load_scenario(written) == scenario


_floats = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    points=st.lists(st.lists(_floats, min_size=3, max_size=3), min_size=4, max_size=9),
    kk=st.one_of(
        st.floats(min_value=1e-300, max_value=1e300),
        st.lists(st.floats(min_value=1e-300, max_value=1e300), min_size=3, max_size=3),
    ),
    limits=st.lists(
        st.one_of(st.floats(min_value=5e-324, max_value=1e308), st.just(math.inf)),
        min_size=5,
        max_size=5,
    ),
    description=st.text(max_size=40),
)
def test_any_scenario_reads_back_equal_from_its_saved_file(
    points: list[list[float]], kk: Any, limits: list[float], description: str
) -> None:
    """Numbers survive bit for bit (repr, inf), text any character TOML can hold."""
    data = mutate(
        BASE,
        ("path.control_points", points),
        ("controller.Kk", kk),
        ("robot.effort_limits", limits),
        ("description", description),
    )
    try:
        scenario = scenario_from_mapping(data)
    except InputError:
        return  # e.g. fewer points than the degree needs: nothing to save
    with tempfile.TemporaryDirectory() as folder:
        (written,) = save_scenario(scenario, folder)
        assert load_scenario(written) == scenario


def test_a_urdf_robot_is_copied_and_the_copy_is_what_the_saved_scenario_names(
    tmp_path: Path,
) -> None:
    """A relative robot.urdf is resolved beside its scenario file; the run folder gets a
    copy, so the original can be edited, moved or deleted afterwards."""
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "arm.urdf").write_text(ARM_URDF)
    scenario = load_scenario(write_scenario(tmp_path / "mine", USER_PAPER_K4, "mine.toml"))
    out = tmp_path / "run"
    written = save_scenario(scenario, out)
    assert [p.name for p in written] == [ROBOT_FILE, SCENARIO_FILE]
    assert (out / ROBOT_FILE).read_text() == ARM_URDF
    assert f'urdf = "{ROBOT_FILE}"' in (out / SCENARIO_FILE).read_text()
    shutil.rmtree(tmp_path / "mine")
    back = load_scenario(out / SCENARIO_FILE)
    assert back.robot.urdf == str((out / ROBOT_FILE).resolve())
    assert back.model_copy(update={"robot": scenario.robot}) == scenario


# -- the report uses the run's own scenario ---------------------------------------------


def _user_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``run_scenario`` of the user's paper-k4 (simulation replaced by a synthetic
    trajectory of its robot's sizes); then its scenario file and URDF are deleted."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "arm.urdf").write_text(ARM_URDF)
    file = write_scenario(mine, USER_PAPER_K4, "paper-k4.toml")

    def simulate(setup: runner.Setup) -> runner.RunResult:
        model = setup.controller.model
        summary = _summary("paper-k4", list(model.labels.u))
        traj = _trajectory(11, model.n_q, len(model.labels.u))
        return runner.RunResult(setup, traj, summary, None)  # type: ignore[arg-type]

    monkeypatch.setattr(runner.pipeline, "run_setup", simulate)
    out = tmp_path / "paper-k4"
    runner.run_scenario(file, out, figures=False, animation=False)
    shutil.rmtree(mine)
    return out


@pytest.mark.slow
def test_a_user_scenario_named_like_a_builtin_is_reported_with_its_own_path_and_robot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = _user_run(tmp_path, monkeypatch)
    seen: dict[str, Any] = {}
    real_figure = run_page._run_figure

    def spy(tr: Any, summary: Any, **kw: Any) -> Any:
        seen.update(kw)
        return real_figure(tr, summary, **kw)

    monkeypatch.setattr(run_page, "_run_figure", spy)
    code, _, err = run_cli(["report", str(out)], capsys)
    assert code == 0, err
    # The user's robot (a one-joint arm from the copied URDF), not unicycle-rpr ...
    assert seen["model"].labels.u == ("tau_R", "tau_L", "tau_shoulder")
    assert seen["model"].n_q == 4
    # ... on the user's path: a clamped B-spline starts at its first control point.
    np.testing.assert_allclose(seen["path_xyz"][0], USER_POINTS[0], atol=1e-12)
    builtin_start = load_scenario("paper-k4").path.control_points[0]
    assert np.linalg.norm(seen["path_xyz"][0] - np.asarray(builtin_start)) > 5.0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "tau_shoulder" in page and '"name":"robot skeleton"' in page


def test_an_old_folder_without_its_scenario_is_refused_not_drawn_as_the_builtin(
    run_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The folder's summary names paper-k4, a built-in: that is no reason to use it."""
    summary = json.loads((run_dir / "summary.json").read_text())
    summary["scenario"] = "paper-k4"
    del summary["files"][SCENARIO_FILE]
    (run_dir / "summary.json").write_text(json.dumps(summary))
    (run_dir / SCENARIO_FILE).unlink()
    before = listing(run_dir)
    code, _, err = run_cli(["report", str(run_dir)], capsys)
    line = assert_one_line_error(err, "DIR")
    assert code == 2
    assert f"has no {SCENARIO_FILE}" in line and "cannot be reported" in line
    assert f"re-run the scenario: pathfollow run SCENARIO --out {run_dir}" in line
    assert listing(run_dir) == before


# -- damaged, missing and foreign files -------------------------------------------------


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _flip(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _foreign_trajectory(path: Path) -> None:
    # A complete, loadable trajectory of another run (a second run killed before its
    # summary): the folder then mixes two runs.
    np.savez(path, **synthetic_trajectory(11, 7, seed=3))


def _edit_summary(change: Any) -> Any:
    def edit(path: Path) -> None:
        path.write_text(json.dumps(change(json.loads(path.read_text()))))

    return edit


DAMAGES = {
    "trajectory-truncated": ("trajectory.npz", _truncate),
    "trajectory-byte-flipped": ("trajectory.npz", _flip),
    "trajectory-empty": ("trajectory.npz", lambda p: p.write_bytes(b"")),
    "trajectory-garbage": ("trajectory.npz", lambda p: p.write_bytes(b"\x93NUMPY garbage" * 9)),
    "trajectory-missing": ("trajectory.npz", Path.unlink),
    "trajectory-another-runs": ("trajectory.npz", _foreign_trajectory),
    "summary-truncated": ("summary.json", _truncate),
    "summary-not-an-object": ("summary.json", lambda p: p.write_text("[1, 2]")),
    "summary-nested-too-deeply": ("summary.json", lambda p: p.write_text("[" * 100_000)),
    "summary-not-utf8": ("summary.json", lambda p: p.write_bytes(b"\xff\xfe{}")),
    "summary-missing": ("summary.json", Path.unlink),
    "summary-files-not-a-table": (
        SCENARIO_FILE,
        _edit_summary(lambda s: s | {"files": ["trajectory.npz"]}),
    ),
    # summary.json lists it: this folder is no earlier build's, the file was removed.
    "scenario-missing": (SCENARIO_FILE, Path.unlink),
    "scenario-truncated": (SCENARIO_FILE, _truncate),
    "scenario-edited": (
        SCENARIO_FILE,
        lambda p: p.write_text(p.read_text().replace("Kk = 50.0", "Kk = 5.0")),
    ),
}


@pytest.mark.parametrize("case", list(DAMAGES))
def test_a_damaged_file_is_one_line_naming_it_and_the_fix(
    run_dir: Path, case: str, capsys: pytest.CaptureFixture[str]
) -> None:
    name, damage = DAMAGES[case]
    target = run_dir / ("summary.json" if case.startswith("summary-files") else name)
    damage(target)
    before = listing(run_dir)
    code, out, err = run_cli(["report", str(run_dir)], capsys)
    line = assert_one_line_error(err, "DIR")
    assert code == 2 and out == ""
    assert f"'{run_dir / name}'" in line, line
    assert "re-run the scenario: pathfollow run " in line and f"--out {run_dir}" in line
    if name == SCENARIO_FILE:
        # A damaged saved scenario is no way to re-run: the user's own file is.
        assert f"pathfollow run SCENARIO --out {run_dir}" in line
    else:
        # The saved scenario is intact: the fix names it.
        assert f"pathfollow run {run_dir / SCENARIO_FILE} --out" in line
    assert listing(run_dir) == before, "a refused report wrote a file"
    assert not temp_files(run_dir)


def test_a_damaged_copy_of_the_urdf_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = _user_run(tmp_path, monkeypatch)
    (out / ROBOT_FILE).write_text(ARM_URDF.replace('effort="30"', 'effort="3000"'))
    code, _, err = run_cli(["report", str(out)], capsys)
    line = assert_one_line_error(err, "DIR")
    assert code == 2 and f"'{out / ROBOT_FILE}' is damaged or not this run's" in line
    assert not (out / "report.html").exists()


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cut=st.one_of(st.none(), st.integers(min_value=0)),
    flips=st.lists(st.tuples(st.integers(min_value=0), st.integers(1, 255)), max_size=4),
)
def test_any_damage_of_the_npz_loads_the_same_arrays_or_is_one_input_error(
    cut: int | None, flips: list[tuple[int, int]]
) -> None:
    """np.load's every failure (BadZipFile, EOFError, a bad CRC, ...) becomes the one
    line, even where summary.json vouches for the damaged file (its SHA-256 updated)."""
    original = synthetic_trajectory(9, 0)
    with tempfile.TemporaryDirectory() as folder:
        f = Path(folder)
        np.savez(f / "trajectory.npz", **original)
        data = bytearray((f / "trajectory.npz").read_bytes())
        for pos, mask in flips:
            data[pos % len(data)] ^= mask
        if cut is not None:
            data = data[: cut % (len(data) + 1)]
        (f / "trajectory.npz").write_bytes(bytes(data))
        summary = {
            "completed": True,
            "files": {"trajectory.npz": {"sha256": _sha(f / "trajectory.npz")}},
        }
        try:
            _, arrays = read_trajectory(f, summary)
        except InputError as exc:
            assert exc.field == "DIR" and "trajectory.npz' " in exc.message
            assert "\n" not in str(exc)
            return
        # Loaded: only the bytes zip does not check (a time stamp, ...) were touched.
        for key in ("t", "q", "controls", "d", "d_des", "p"):
            np.testing.assert_array_equal(arrays[key], original[key])


def test_the_readers_accept_the_folder_the_writer_wrote(run_dir: Path) -> None:
    summary = read_summary(run_dir)
    assert read_run_scenario(run_dir, summary) == scenario_from_mapping(BASE)
    path, arrays = read_trajectory(run_dir, summary)
    assert path == run_dir / "trajectory.npz" and arrays["t"].shape == (11,)


# -- a real run ---------------------------------------------------------------------------


@pytest.mark.slow
def test_a_real_run_saves_its_scenario_and_reports_from_it(
    real_runs: SimpleNamespace, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for folder in (real_runs.first, real_runs.second):
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["files"][SCENARIO_FILE]["sha256"] == _sha(folder / SCENARIO_FILE)
        assert load_scenario(folder / SCENARIO_FILE) == load_scenario(real_runs.scenario)
    copy = tmp_path / "moved"
    shutil.copytree(real_runs.second, copy)  # a folder moved away from its scenario file
    code, out, err = run_cli(["report", str(copy)], capsys)
    assert code == 0, err
    assert out.strip() == str(copy / "report.html")
