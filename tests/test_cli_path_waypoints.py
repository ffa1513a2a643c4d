"""``pathfollow path`` and ``pathfollow run`` on paths given by waypoints."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from pathfollow.cli import main
from pathfollow.geometry.waypoints import fit_path

HELIX = [[2 * np.cos(s), np.sin(s), 0.3 * s] for s in np.linspace(0.0, 2 * np.pi, 30)]


def run(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out, err = capsys.readouterr()
    return exc.value.code, " ".join(out.split()), err


def _scenario(folder: Path, path: dict) -> Path:
    lines = ['name = "wp"', "[path]"]
    for key, value in path.items():
        lines.append(f"{key} = {json.dumps(value)}")
    file = folder / "wp.toml"
    file.write_text("\n".join(lines) + "\n")
    return file


def test_path_reports_the_fit_and_overlays_the_waypoints(tmp_path, capsys):
    rng = np.random.default_rng(3)
    noisy = (np.array(HELIX) + rng.normal(0.0, 0.01, (30, 3))).tolist()
    (tmp_path / "demo.csv").write_text(
        "x,y,z\n" + "".join(f"{x!r},{y!r},{z!r}\n" for x, y, z in noisy)
    )
    file = _scenario(tmp_path, {"waypoints_file": "demo.csv", "fit": "smooth", "smoothing": 0.02})
    out = tmp_path / "geo"
    code, text, err = run(["path", str(file), "--out", str(out)], capsys)
    assert code == 0, err
    expected = fit_path({"waypoints": noisy, "fit": "smooth", "smoothing": 0.02, "frame": "frenet"})
    n = len(expected.path.control_points)
    assert f"fit (smooth) of 30 waypoints from demo.csv: {n} control points, degree 5" in text
    found = re.search(r"largest distance from a waypoint (\S+) m at waypoint (\d+)", text)
    assert float(found[1]) == pytest.approx(expected.max_distance, rel=1e-2)
    assert int(found[2]) == expected.worst
    knots = json.loads((out / "knots.json").read_text())
    assert len(knots["knots"]) == n - 6 and all(k["continuity"] == 4 for k in knots["knots"])
    assert "fit for the Frenet-based controller" in text
    assert (out / "figures" / "path.png").stat().st_size > 10_000


def test_path_on_the_warehouse_route_says_where_it_is_straight(tmp_path, capsys):
    code, text, err = run(["path", "tiago-warehouse", "--out", str(tmp_path / "g")], capsys)
    assert code == 0, err
    assert "fit (corners) of 5 waypoints from path.waypoints" in text
    assert (
        "straight (zero curvature: Frenet undefined, use the planar or Bishop frame) on u in [0,"
        in text
    )
    assert "fit for the planar-frame controller" in text
    # The corners are cut by r (sqrt 2 - 1) for r = 0.5 m.
    assert "largest distance from a waypoint 0.208 m" in text


def test_path_degree_override_applies_to_the_fit(tmp_path, capsys):
    file = _scenario(tmp_path, {"waypoints": HELIX})
    code, text, err = run(
        ["path", str(file), "--degree", "3", "--out", str(tmp_path / "g")], capsys
    )
    assert code == 0, err
    assert "degree 3" in text and "torsion jumps" in text


def test_a_bad_degree_for_the_waypoints_is_one_line(tmp_path, capsys):
    file = _scenario(tmp_path, {"waypoints": HELIX[:4]})
    code, _, err = run(["path", str(file), "--out", str(tmp_path / "g")], capsys)
    assert code == 2
    assert err.strip().splitlines() == [
        "error: path.waypoints: path.degree = 5 needs at least 6 waypoints to interpolate, got 4"
    ]


@pytest.mark.slow
def test_run_follows_a_path_from_waypoints(tmp_path, capsys):
    file = tmp_path / "wp-run.toml"
    file.write_text(
        f'name = "wp-run"\n[path]\nwaypoints = {json.dumps(HELIX)}\n'
        '[robot]\nmodel = "unicycle-rpr"\n[reference]\nudot = 0.5\n'
        "[simulation]\noutput_rate = 200.0\nt_end = 0.05\n"
    )
    out = tmp_path / "out"
    code, _, err = run(
        ["run", str(file), "--out", str(out), "--no-figures", "--no-animation"], capsys
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    expected = fit_path({"waypoints": HELIX}).path
    assert summary["path"]["degree"] == 5
    assert summary["path"]["domain"] == pytest.approx(list(expected.domain), rel=1e-12)


def test_the_knot_zooms_of_a_fitted_path_show_the_largest_jumps():
    from pathfollow.sim.trajectory_analysis import largest_jumps
    from pathfollow.viz.input_plots import MAX_KNOT_ZOOMS

    t = np.linspace(0.0, 10.0, 1001)
    knots = [0.25 * (i + 1) for i in range(30)]
    u = np.zeros((t.size, 2))
    for size, tk in zip([3.0, 1.0, 2.0], [knots[4], knots[20], knots[11]], strict=True):
        u[t > tk, 0] += size  # steps at three knots
    chosen = largest_jumps(t, u, knots, 2)
    assert chosen == [4, 11]
    assert largest_jumps(t, u, knots[:5], MAX_KNOT_ZOOMS) == [0, 1, 2, 3, 4]
    assert len(largest_jumps(t, u, knots, MAX_KNOT_ZOOMS)) == MAX_KNOT_ZOOMS == 12
