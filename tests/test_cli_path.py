"""``pathfollow path`` end to end: the files it writes and its one-line input errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pathfollow.cli import main
from pathfollow.cli.path_cmd import CSV_COLUMNS
from pathfollow.geometry.arclength import ArcLength
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.continuity import analyze_continuity, curvature_torsion

PAPER = [[1, 0, 1], [2, 0, 0], [2, 2, 0], [3, 3, 1], [4, 2, 0], [6, 0, 0], [5, 1, 1], [2, 0.5, 0.5]]
FIGURES = ("path.png", "frames.png", "curvature-torsion.png")


def run(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def read_geometry(folder: Path):
    lines = (folder / "geometry.csv").read_text().splitlines()
    assert lines[0].startswith("# ") and "[m]" in lines[0]
    assert lines[1] == ",".join(CSV_COLUMNS)
    rows = list(csv.reader(lines[2:]))
    return {c: np.array([float(r[i]) for r in rows]) for i, c in enumerate(CSV_COLUMNS)}


def frames_of(cols):
    return np.stack(
        [np.stack([cols[f"{a}{c}"] for c in "xyz"], axis=1) for a in "TNB"], axis=2
    )  # (N, 3, 3), columns T, N, B


def test_paper_k3_writes_every_file(tmp_path, capsys):
    out = tmp_path / "k3"
    code, stdout, err = run(["path", "paper-k3", "--out", str(out), "--samples", "501",
                             "--figure", "orders"], capsys)  # fmt: skip
    assert code == 0, err
    for name in [*FIGURES, "bspline-orders.png"]:
        assert (out / "figures" / name).stat().st_size > 10_000
    cols = read_geometry(out)
    path = BSplinePath.from_control_points(PAPER, 3, (0.0, 20.0))
    assert cols["u"].size == 501 and cols["u"][0] == 0.0 and cols["u"][-1] == 20.0
    assert cols["s"][-1] == pytest.approx(ArcLength(path).length, rel=1e-12)
    assert np.all(np.diff(cols["s"]) > 0)
    xyz = np.stack([cols[c] for c in "xyz"], axis=1)
    np.testing.assert_allclose(xyz, path(cols["u"]), atol=1e-13)
    kappa, tau = curvature_torsion(path, cols["u"])
    np.testing.assert_allclose(cols["curvature"], kappa, rtol=1e-12)
    np.testing.assert_allclose(cols["torsion"], tau, rtol=1e-10, atol=1e-12)
    S = frames_of(cols)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", S, S), np.broadcast_to(np.eye(3), S.shape),
                               atol=1e-12)  # fmt: skip
    doc = json.loads((out / "knots.json").read_text())
    assert doc == json.loads(analyze_continuity(path).to_json())
    assert [k["value"] for k in doc["knots"]] == [4.0, 8.0, 12.0, 16.0]
    assert [k["continuity"] for k in doc["knots"]] == [2, 2, 2, 2]
    assert "C2 at 4 knots: torsion jumps up to" in " ".join(stdout.split())
    assert "length 11.1139" in stdout


def test_points_2d_default_folder_and_planar_frame(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    pts = "0,0; 1,2; 3,3; 4,1; 5,-1; 7,0; 8,2"
    code, stdout, err = run(["path", "--points", pts, "--samples", "201"], capsys)
    assert code == 0, err
    out = tmp_path / "results" / "points" / "geometry"
    for name in FIGURES:
        assert (out / "figures" / name).is_file()
    cols = read_geometry(out)
    assert np.all(cols["z"] == 0.0) and np.all(cols["torsion"] == 0.0)
    np.testing.assert_allclose(frames_of(cols)[:, :, 2], np.tile([0, 0, 1.0], (201, 1)), atol=0)
    assert cols["curvature"].min() < 0 < cols["curvature"].max()  # signed, S-shaped
    text = " ".join(stdout.split())  # rich wraps long lines
    assert "frame planar" in text and "fit for the planar-frame controller" in text
    doc = json.loads((out / "knots.json").read_text())
    assert doc["degree"] == 3 and len(doc["knots"]) == 3


def test_toml_scenario_with_overrides(tmp_path, capsys):
    scen = tmp_path / "mine.toml"
    scen.write_text(
        'name = "mine"\n[path]\ncontrol_points = ' + json.dumps(PAPER) + "\n"
        'degree = 3\ndomain = [0.0, 20.0]\nframe = "frenet"\n[robot]\nmodel = "unicycle-rpr"\n'
    )
    out = tmp_path / "o"
    code, stdout, err = run(["path", str(scen), "--degree", "4", "--samples", "21",
                             "--out", str(out)], capsys)  # fmt: skip
    assert code == 0, err
    doc = json.loads((out / "knots.json").read_text())
    assert doc["degree"] == 4 and [k["value"] for k in doc["knots"]] == [5.0, 10.0, 15.0]
    assert "fit for the Frenet-based controller" in " ".join(stdout.split())


RAGGED = "[path]\ncontrol_points = [[0, 0, 0], [1, 0], [2, 1, 0], [3, 0, 1]]\n"
NAN_TOML = "[path]\ncontrol_points = [[0, 0, 0], [1, nan, 0], [2, 1, 0], [3, 0, 1]]\n"
TYPO = "[path]\ncontol_points = [[0, 0, 0], [1, 1, 0], [2, 1, 0], [3, 0, 1]]\n"

ERRORS = {
    "too-few-points": (["--points", "0,0,0; 1,0,0; 2,1,0", "--degree", "3"],
                       "path.control_points", "needs at least 4 control points"),
    "nan-points": (["--points", "0,0,0; nan,0,0; 2,1,0; 3,1,1"], "--points", "non-finite"),
    "nan-toml": (NAN_TOML, "path.control_points", "non-finite"),
    "decreasing-knots": (["paper-k3", "--knots", "0,0,0,0,8,4,12,16,20,20,20,20"],
                         "path.knots", "non-decreasing"),
    "knot-count": (["paper-k3", "--knots", "0 0 0 0 4 8 12 20 20 20 20"], "path.knots",
                   "needs 12 values"),
    "reversed-domain": (["paper-k3", "--domain", "20", "0"], "path.domain", "increasing"),
    "mixed-dimensions": (["--points", "0,0,0; 1,1; 2,1,0; 3,0,1"], "--points",
                         "same number of coordinates"),
    "ragged-toml": (RAGGED, "path.control_points", "same number of coordinates"),
    "unparsable": (["--points", "0,0,0; 1,a,0; 2,1,0; 3,0,1"], "--points", "'a' is not a number"),
    "no-separator": (["--points", "0,0,0,1,1,0"], "--points", "2 or 3 coordinates"),
    "unknown-key": (TYPO, "path.contol_points", "did you mean 'control_points'?"),
    "unknown-scenario": (["paper-k5"], "scenario", "did you mean 'paper-k4'?"),
    "bad-frame": (["paper-k3", "--frame", "frenett"], "--frame", "did you mean 'frenet'?"),
    "planar-3d": (["paper-k3", "--frame", "planar"], "path.frame", "needs 2D control points"),
    "inflection": (["--points", "0,0; 1,2.5; 3,-1; 4.5,0.5", "--frame", "frenet"], "path.frame",
                   "the Frenet frame is undefined at u = 0.537149"),
    "repeated-points": (["--points", "0,0; 1,1; 1,1; 1,1; 4,1; 5,3"], "path.control_points",
                        "r'(u) vanishes at u = 0.333333 "),
    "both-inputs": (["paper-k3", "--points", "0,0;1,1"], "--points", "not both"),
    "neither": ([], "scenario", "give a SCENARIO"),
    "samples": (["paper-k3", "--samples", "1"], "--samples", ">= 2"),
    "figure": (["paper-k3", "--figure", "order"], "--figure", "did you mean 'orders'?"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(ERRORS))
def test_invalid_input_is_one_line_and_writes_nothing(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args, field, fragment = ERRORS[case]
    if isinstance(args, str):
        (tmp_path / "bad.toml").write_text(args)
        args = ["bad.toml"]
    out = tmp_path / "out"
    code, stdout, err = run(["path", *args, "--out", str(out)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {field}: "), lines[0]
    assert fragment in lines[0]
    assert "Traceback" not in err and stdout == ""
    assert not out.exists() and not (tmp_path / "results").exists()


def test_console_script_exit_code_and_single_line(tmp_path):
    exe = Path(sys.executable).with_name("pathfollow")
    proc = subprocess.run(
        [str(exe), "path", "--points", "1,0; 2,1,1; 3,0; 4,4", "--out", str(tmp_path / "x")],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: --points: all points need the same number of coordinates: point 0 has 2, "
        "point 1 ('2,1,1') has 3"
    ]
    assert not (tmp_path / "x").exists()
