"""Every invalid input: exit 2, exactly one line on stderr naming the field, no traceback,
and nothing written (issue 6).

Most cases run in-process through ``pathfollow.cli.main``; a few go through the installed
console script to check the real entry point.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import pytest
from _relhelp import (
    BASE,
    DELETE,
    PAPER_POINTS,
    STRAIGHT_2D,
    STRAIGHT_3D,
    assert_one_line_error,
    entry_point,
    listing,
    mutate,
    run_cli,
    toml_dumps,
    write_scenario,
)

from pathfollow import runner
from pathfollow.errors import InputError
from pathfollow.scenario import load_scenario

Builder = Callable[[Path], list[str]]


class Case(NamedTuple):
    """One invalid input: how to build the command line, and what its error must name."""

    id: str
    build: Builder
    field: str
    also: str = ""  # a further fragment the message must contain (a hint, the value)


def scn(*changes: tuple[str, object], base: dict = BASE) -> Builder:
    """``pathfollow run FILE --out OUT`` for the base scenario with ``changes``."""

    def build(tmp: Path) -> list[str]:
        file = write_scenario(tmp, mutate(base, *changes))
        return ["run", str(file), "--out", str(tmp / "out")]

    return build


def raw(content: bytes | str, name: str = "scenario.toml") -> Builder:
    """``pathfollow run FILE`` for a file with exactly ``content``."""

    def build(tmp: Path) -> list[str]:
        file = tmp / name
        if isinstance(content, bytes):
            file.write_bytes(content)
        else:
            file.write_text(content, encoding="utf-8")
        return ["run", str(file), "--out", str(tmp / "out")]

    return build


def argv(*args: str) -> Builder:
    """A literal command line; ``{tmp}`` is replaced by the test's folder."""
    return lambda tmp: [a.replace("{tmp}", str(tmp)) for a in args]


def out_is(kind: str) -> Builder:
    """A valid scenario with ``--out`` pointing at a file, or under one."""

    def build(tmp: Path) -> list[str]:
        file = write_scenario(tmp, BASE)
        blocker = tmp / "blocker.txt"
        blocker.write_text("not a folder")
        out = blocker if kind == "file" else blocker / "sub" / "out"
        return ["run", str(file), "--out", str(out)]

    return build


nan, inf = float("nan"), float("inf")
P = PAPER_POINTS
KNOTS_OK = [0, 0, 0, 0, 4, 8, 12, 16, 20, 20, 20, 20]

CASES: list[Case] = [
    # --- the scenario file itself
    Case("file-missing", argv("run", "{tmp}/nope.toml", "--out", "{tmp}/out"), "scenario"),
    Case("builtin-typo", argv("run", "paper-k5", "--out", "{tmp}/out"), "scenario", "paper-k"),
    Case("file-is-folder", argv("run", "{tmp}", "--out", "{tmp}/out"), "scenario", "folder"),
    Case("not-toml", raw("[path\ncontrol_points = 1\n"), "scenario", "not valid TOML"),
    Case("not-utf8", raw(b"name = '\xff\xfe'\n"), "scenario", "UTF-8"),
    Case("empty-file", raw(""), "path", "required"),
    Case("nested-too-deep", raw("x = " + "[" * 5000 + "]" * 5000), "scenario", "deeply"),
    # --- unknown keys, at every level, with the nearest valid key
    Case("unknown-top", scn(("nmae", "x")), "nmae", "'name'"),
    Case("unknown-path", scn(("path.contol_points", 1)), "path.contol_points", "control_points"),
    Case(
        "unknown-robot-param",
        scn(("robot.params", {"wheel_radios": 0.1})),
        "robot.params.wheel_radios",
        "wheel_radius",
    ),
    Case(
        "unknown-approach",
        scn(("reference.approach", {"duraton": 1.0})),
        "reference.approach.duraton",
        "duration",
    ),
    Case("unknown-controller", scn(("controller.Kp", 3.0)), "controller.Kp"),
    Case("unknown-simulation", scn(("simulation.outputrate", 1.0)), "simulation.outputrate"),
    # --- wrong types
    Case("string-for-int", scn(("path.degree", "3")), "path.degree", "integer"),
    Case("float-for-int", scn(("path.degree", 3.5)), "path.degree", "integer"),
    Case("bool-for-number", scn(("reference.udot", True)), "reference.udot", "number"),
    Case("string-for-number", scn(("controller.Kd", "big")), "controller.Kd", "number"),
    Case("table-for-list", scn(("path.control_points", {"a": 1})), "path.control_points"),
    Case("number-for-table", scn(("simulation", 5)), "simulation", "table"),
    Case("number-for-string", scn(("name", 5)), "name", "string"),
    Case("float-for-max-steps", scn(("simulation.max_steps", 1.5)), "simulation.max_steps"),
    Case("unknown-frame", scn(("path.frame", "frenett")), "path.frame", "'frenet'"),
    Case("unknown-solver", scn(("simulation.solver", "euler")), "simulation.solver"),
    Case("unknown-model", scn(("robot.model", "ur5")), "robot.model", "unicycle-rpr"),
    # --- shapes and dimensions
    Case(
        "ragged-points",
        scn(("path.control_points", [[0, 0, 0], [1, 1], *P])),
        "path.control_points",
    ),
    Case(
        "four-coords", scn(("path.control_points", [[*p, 0.0] for p in P])), "path.control_points"
    ),
    Case("no-points", scn(("path.control_points", [])), "path.control_points", "none"),
    Case("q0-length", scn(("robot.q0", [0.0, 0.0, 0.0])), "robot.q0", "6"),
    Case("z0-length", scn(("robot.z0", [0.0] * 4)), "robot.z0", "5"),
    Case("Kk-two", scn(("controller.Kk", [1.0, 2.0])), "controller.Kk", "3"),
    Case("Kd-four", scn(("controller.Kd", [1.0, 2.0, 3.0, 4.0])), "controller.Kd", "5"),
    Case("offset-two", scn(("reference.offset", [0.0, 0.0])), "reference.offset", "3"),
    Case("domain-three", scn(("path.domain", [0.0, 1.0, 2.0])), "path.domain", "2"),
    # --- NaN and infinities (TOML's nan/inf literals)
    Case("nan-point", scn(("path.control_points", [[0, 0, nan], *P])), "path.control_points[0][2]"),
    Case("inf-domain", scn(("path.domain", [0.0, inf])), "path.domain[1]", "finite"),
    Case("nan-param", scn(("robot.params", {"link1_mass": nan})), "robot.params.link1_mass"),
    Case("nan-q0", scn(("robot.q0", [0, 0, 0, 0, 0, nan])), "robot.q0[5]"),
    Case("nan-t_end", scn(("simulation.t_end", nan)), "simulation.t_end"),
    Case("inf-gain", scn(("controller.Kk", [1.0, inf, 1.0])), "controller.Kk", "finite"),
    # --- degree, control points, knots
    Case("degree-too-high", scn(("path.degree", 8)), "path.control_points", "path.degree = 8"),
    Case("degree-zero", scn(("path.degree", 0)), "path.degree", ">= 1"),
    Case("knots-length", scn(("path.knots", KNOTS_OK[:-1])), "path.knots", "12"),
    Case(
        "knots-order", scn(("path.knots", [0, 0, 0, 0, 8, 4, 12, 16, 20, 20, 20, 20])), "path.knots"
    ),
    Case(
        "knots-multiplicity",
        scn(("path.knots", [0, 0, 0, 0, 8, 8, 8, 8, 20, 20, 20, 20])),
        "path.knots",
        "multiplicity",
    ),
    Case("knots-empty-domain", scn(("path.knots", [0.0] * 12)), "path.knots", "empty"),
    Case(
        "knots-vs-domain",
        scn(("path.knots", KNOTS_OK), ("path.domain", [0.0, 10.0])),
        "path.domain",
        "knots",
    ),
    Case(
        "repeated-first-point",
        scn(("path.control_points", [P[0], *P])),
        "path.control_points",
        "vanishes",
    ),
    Case("all-points-equal", scn(("path.control_points", [[1, 1, 1]] * 6)), "path.control_points"),
    Case("domain-reversed", scn(("path.domain", [20.0, 0.0])), "path.domain", "a < b"),
    Case("domain-empty", scn(("path.domain", [1.0, 1.0])), "path.domain"),
    # --- frames that the path cannot carry
    Case(
        "straight-frenet-3d",
        scn(("path.control_points", STRAIGHT_3D)),
        "path.frame",
        'frame = "bishop"',
    ),
    Case(
        "straight-frenet-2d",
        scn(("path.control_points", STRAIGHT_2D)),
        "path.frame",
        "planar",
    ),
    Case("planar-in-3d", scn(("path.frame", "planar")), "path.frame", "2D"),
    # --- gains, rates, tolerances, times that must be positive
    Case("Kk-zero", scn(("controller.Kk", 0.0)), "controller.Kk", "> 0"),
    Case("Kd-negative-entry", scn(("controller.Kd", [1, 2, 3, 4, -5])), "controller.Kd", "[4]"),
    Case("udot-zero", scn(("reference.udot", 0.0)), "reference.udot", "> 0"),
    Case("udot-negative", scn(("reference.udot", -0.5)), "reference.udot"),
    Case("rtol-zero", scn(("simulation.rtol", 0.0)), "simulation.rtol"),
    Case("atol-negative", scn(("simulation.atol", -1e-9)), "simulation.atol"),
    Case("sample-time-negative", scn(("controller.sample_time", -1e-3)), "controller.sample_time"),
    Case("sample-time-too-long", scn(("controller.sample_time", 0.1)), "controller.sample_time"),
    Case("output-rate-zero", scn(("simulation.output_rate", 0.0)), "simulation.output_rate"),
    Case("t_end-zero", scn(("simulation.t_end", 0.0)), "simulation.t_end"),
    Case(
        "too-few-samples",
        scn(("simulation.t_end", 1e-4)),
        "simulation.output_rate",
        "fewer than 2",
    ),
    Case(
        "too-many-samples",
        scn(("simulation.t_end", DELETE), ("reference.udot", 1e-9)),
        "simulation.output_rate",
        "reference.udot",
    ),
    Case(
        "approach-zero",
        scn(("reference.approach", {"kind": "quintic", "duration": 0.0})),
        "reference.approach.duration",
    ),
    Case(
        "plant-step-tiny",
        scn(("controller.sample_time", 1e-3), ("simulation.plant_step", 1e-12)),
        "simulation.plant_step",
    ),
    # --- robot parameters that are not physical
    Case(
        "negative-mass",
        scn(("robot.params", {"platform_mass": -1.0})),
        "robot.params.platform_mass",
    ),
    Case("zero-wheel", scn(("robot.params", {"wheel_radius": 0.0})), "robot.params.wheel_radius"),
    Case(
        "negative-inertia",
        scn(("robot.params", {"link1_inertia": -0.1})),
        "robot.params.link1_inertia",
    ),
    # --- a name that would escape results/
    Case("name-escapes", scn(("name", "../../etc")), "name", "results/<name>"),
    # --- the output folder
    Case("out-is-file", out_is("file"), "--out", "is a file"),
    Case("out-under-file", out_is("under"), "--out", "is a file"),
    # --- usage errors from typer
    Case("run-no-argument", argv("run"), "scenario"),
    Case("unknown-option", argv("run", "paper-k3", "--bogus"), "--bogus"),
    Case("unknown-command", argv("nosuchcommand"), "nosuchcommand"),
    Case("option-without-value", argv("run", "paper-k3", "--out"), "--out"),
    Case("bad-flag-value", argv("path", "paper-k3", "--samples", "abc"), "--samples"),
    # --- pathfollow path
    Case("points-ragged", argv("path", "--points", "0,0,0; 1,1", "--out", "{tmp}/out"), "--points"),
    Case(
        "points-not-numbers", argv("path", "--points", "a,b; c,d", "--out", "{tmp}/out"), "--points"
    ),
    Case(
        "points-too-few",
        argv("path", "--points", "0,0; 1,1; 2,0", "--degree", "3", "--out", "{tmp}/out"),
        "path.control_points",
        "path.degree = 3",
    ),
    Case(
        "path-domain-reversed",
        argv("path", "paper-k3", "--domain", "1", "0", "--out", "{tmp}/out"),
        "path.domain",
    ),
    Case(
        "path-samples-one",
        argv("path", "paper-k3", "--samples", "1", "--out", "{tmp}/out"),
        "--samples",
    ),
    Case(
        "path-frame-bogus",
        argv("path", "paper-k3", "--frame", "serret", "--out", "{tmp}/out"),
        "--frame",
    ),
    Case(
        "path-knots-short",
        argv("path", "paper-k3", "--knots", "0,0,0,0,1,1,1,1", "--out", "{tmp}/out"),
        "path.knots",
    ),
    Case(
        "path-straight-frenet",
        argv("path", "--points", "0,0,0; 1,0,0; 2,0,0; 3,0,0; 4,1,1", "--out", "{tmp}/out"),
        "path.frame",
        "bishop",
    ),
]


def _must_not_simulate(setup: object) -> None:
    raise AssertionError("an invalid input reached the simulation")


def test_the_table_is_large_and_distinct() -> None:
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids))
    assert len(CASES) >= 30


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_invalid_input_is_one_line_exit_2_and_writes_nothing(
    case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # Default output folders (results/...) are relative: keep them inside tmp_path.
    monkeypatch.chdir(tmp_path)
    # An input wrongly accepted would start a minutes-long simulation: fail at once instead.
    monkeypatch.setattr(runner.pipeline, "run_setup", _must_not_simulate)
    args = case.build(tmp_path)
    before = listing(tmp_path)
    code, _, err = run_cli(args, capsys)
    assert code == 2, err
    line = assert_one_line_error(err, case.field)
    assert case.also in line, f"{case.also!r} not in: {line}"
    assert listing(tmp_path) == before, "an invalid input wrote files"
    assert not (tmp_path / "out").exists()
    assert not (tmp_path / "results").exists()


def test_debug_flag_shows_the_traceback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = write_scenario(tmp_path, mutate(BASE, ("path.degree", 0)))
    code, _, err = run_cli(["run", str(file), "--debug"], capsys)
    assert code == 2
    assert "Traceback" in err and "path.degree" in err.splitlines()[-1]


def test_no_arguments_prints_the_help_and_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli([], capsys)
    assert code == 0, err
    assert "Usage" in out and "run" in out and "path" in out
    assert not err.strip()


def test_unreadable_scenario_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    file = write_scenario(tmp_path, BASE)
    if os.geteuid() != 0:
        file.chmod(0)
    else:
        # root reads any file whatever its mode: make the read itself fail instead.
        def refuse(self: Path) -> bytes:
            raise PermissionError(13, "Permission denied", str(self))

        monkeypatch.setattr(Path, "read_bytes", refuse)
    code, _, err = run_cli(["run", str(file), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    line = assert_one_line_error(err, "scenario")
    assert "cannot read" in line and "Permission denied" in line


def test_not_writable_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = write_scenario(tmp_path, BASE)
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        out = locked / "out"
    elif Path("/proc/self").is_dir():
        # root may write to any folder of a normal file system; /proc refuses new files
        # even to root, which check_out_dir must find by trying, not by os.access.
        out = Path("/proc/pathfollow-reliability-test")
    else:
        pytest.skip("running as root without /proc: no folder refuses writes to root")
    code, _, err = run_cli(["run", str(file), "--out", str(out)], capsys)
    assert code == 2
    assert "not writable" in assert_one_line_error(err, "--out")
    assert not out.exists()


def test_api_raises_input_error_a_value_error(tmp_path: Path) -> None:
    file = write_scenario(tmp_path, mutate(BASE, ("controller.Kd", [1.0, 2.0, -3.0])))
    with pytest.raises(InputError) as exc:
        load_scenario(file)
    assert isinstance(exc.value, ValueError)
    assert exc.value.field == "controller.Kd" and "[2]" in exc.value.message


def test_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    file = tmp_path / "bom.toml"
    file.write_bytes(b"\xef\xbb\xbf" + toml_dumps(BASE).encode())
    assert load_scenario(file).name == "short"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "code", "field"),
    [
        (["run", "{tmp}/missing.toml"], 2, "scenario"),
        (["run", "paper-k3", "--bogus"], 2, "--bogus"),
        (["nosuchcommand"], 2, "nosuchcommand"),
        (["run"], 2, "scenario"),
        ([], 0, None),
    ],
    ids=["missing-file", "unknown-option", "unknown-command", "no-scenario", "no-arguments"],
)
def test_real_entry_point(args: list[str], code: int, field: str | None, tmp_path: Path) -> None:
    cmd = [*entry_point(), *(a.replace("{tmp}", str(tmp_path)) for a in args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == code, proc.stderr
    if code == 0:
        assert "Usage" in proc.stdout and not proc.stderr.strip()
    else:
        assert_one_line_error(proc.stderr, field)
    assert listing(tmp_path) == {}


@pytest.mark.slow
def test_real_entry_point_geometry_error(tmp_path: Path) -> None:
    file = write_scenario(tmp_path, mutate(BASE, ("path.control_points", STRAIGHT_3D)))
    proc = subprocess.run(
        [*entry_point(), "run", str(file)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert proc.returncode == 2
    assert 'frame = "bishop"' in assert_one_line_error(proc.stderr, "path.frame")
    assert listing(tmp_path) == {"scenario.toml": file.stat().st_size}


@pytest.mark.parametrize("where", ["under-a-file", "not-writable"])
def test_path_command_refuses_a_bad_out_folder(
    where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "blocker.txt"
    blocker.write_text("not a folder")
    if where == "under-a-file":
        out = blocker / "sub"
    elif os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        out = locked / "out"
    else:
        out = Path("/proc/pathfollow-reliability-test")
    code, _, err = run_cli(["path", "paper-k3", "--samples", "11", "--out", str(out)], capsys)
    assert code == 2, err
    assert_one_line_error(err, "--out")
