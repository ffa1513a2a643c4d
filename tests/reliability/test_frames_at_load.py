"""Numerical faults caught at load time: a straight segment under the Frenet frame.

The Frenet frame is undefined where the curvature vanishes; ``runner.prepare`` must find
that before any simulation (via ``geometry.defects.check_frame``) and advise the Bishop
frame. The same geometry in 2D under the planar frame, which needs only r' != 0, runs.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _relhelp import BASE, PLANAR_STRAIGHT, STRAIGHT_2D, STRAIGHT_3D, mutate, run_cli

from pathfollow import runner
from pathfollow.errors import GeometryError
from pathfollow.scenario import scenario_from_mapping


def test_straight_segment_under_frenet_is_rejected_with_the_advice() -> None:
    sc = scenario_from_mapping(mutate(BASE, ("path.control_points", STRAIGHT_3D)))
    with pytest.raises(GeometryError) as exc:
        runner.prepare(sc)
    assert exc.value.field == "path.frame"
    assert 'frame = "bishop"' in exc.value.message
    # The straight piece is the first span: the defect is located at its start.
    assert "u = 0" in exc.value.message


def test_straight_segment_2d_under_frenet_also_suggests_planar() -> None:
    sc = scenario_from_mapping(mutate(BASE, ("path.control_points", STRAIGHT_2D)))
    with pytest.raises(GeometryError, match='"planar"'):
        runner.prepare(sc)


def test_same_path_under_planar_is_prepared() -> None:
    setup = runner.prepare(scenario_from_mapping(PLANAR_STRAIGHT))
    assert setup.path.dim == 2
    assert setup.controller.path.kind == "planar"
    assert setup.options.t_end == pytest.approx(0.05)


def test_straight_segment_under_bishop_is_prepared() -> None:
    pytest.importorskip("pathfollow.geometry.bishop")
    sc = scenario_from_mapping(
        mutate(BASE, ("path.control_points", STRAIGHT_3D), ("path.frame", "bishop"))
    )
    setup = runner.prepare(sc)
    assert setup.controller.path.kind == "bishop"


def test_path_command_reports_the_planar_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    points = "; ".join(",".join(str(c) for c in p) for p in STRAIGHT_2D)
    out = tmp_path / "geom"
    code, stdout, err = run_cli(
        ["path", "--points", points, "--frame", "planar", "--samples", "101", "--out", str(out)],
        capsys,
    )
    assert code == 0, err
    assert "zero curvature" in stdout  # the note where Frenet would fail
    knots = json.loads((out / "knots.json").read_text())
    assert knots["degree"] == 3


@pytest.mark.slow
def test_same_path_under_planar_runs(real_runs: SimpleNamespace) -> None:
    summary = json.loads((real_runs.first / "summary.json").read_text())
    assert summary["completed"] is True and summary["frame"] == "planar"
    with np.load(real_runs.first / "trajectory.npz") as f:
        t, d = f["t"], f["d"]
    assert t[-1] == pytest.approx(0.05) and np.all(np.isfinite(d))
