"""The interactive HTML reports, opened in headless Chromium.

One short real run (paper-k4, 2 s) and one synthetic sweep folder (rows written with the
sweep's own schema and writers). Each page must load with no console error, render
something (a screenshot that is not blank), and react: the run's slider moves the robot
and the time markers; a click on a sweep point shows that variant's numbers and plots.

The browser is driven over the DevTools protocol on a pipe (``chromium_cdp``): no extra
Python package, and Debian's ``chromium`` is all CI needs. Screenshots go to
``$PATHFOLLOW_SCREENSHOTS`` (default: the test's temporary folder).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

# make test installs the [report] and [sweep] extras: a missing one is an error, not a skip.
import plotly  # noqa: F401
import pyarrow  # noqa: F401
import pytest
from chromium_cdp import Browser, chromium_path
from PIL import Image

from pathfollow.cli import main
from pathfollow.errors import InputError
from pathfollow.viz.html_report import (
    folder_kind,
    write_report,
    write_sweep_report,
)

CHROMIUM = chromium_path()
# CI installs Chromium and sets PATHFOLLOW_REQUIRE_BROWSER: there a missing browser fails.
if CHROMIUM is None and os.environ.get("PATHFOLLOW_REQUIRE_BROWSER"):
    raise RuntimeError("PATHFOLLOW_REQUIRE_BROWSER is set but chromium is not installed")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")


def _shots(tmp_path: Path) -> Path:
    folder = Path(os.environ.get("PATHFOLLOW_SCREENSHOTS", tmp_path / "screenshots"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _not_blank(png: Path) -> float:
    """The pixel standard deviation of a screenshot (0 for a blank page)."""
    pixels = np.asarray(Image.open(png).convert("L"), dtype=float)
    return float(pixels.std())


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 2 s run of paper-k4, without figures or animation."""
    from pathfollow.runner import run_scenario
    from pathfollow.scenario import load_scenario, scenario_from_mapping

    data = load_scenario("paper-k4").model_dump(exclude_none=True)
    data.setdefault("simulation", {})["t_end"] = 2.0
    out = tmp_path_factory.mktemp("run") / "paper-k4"
    run_scenario(scenario_from_mapping(data, "paper-k4"), out, figures=False, animation=False)
    return out


def _synthetic_sweep(out: Path) -> list[str]:
    """Six variants over controller.Kd x reference.offset: four completed (two with a saved
    trajectory), one diverged, one failed; written by the sweep's own writers."""
    from pathfollow.sweep.results import (
        failed_row,
        row_schema,
        summary_row,
        trajectory_bytes,
        write_rows,
        write_sweep_json,
        write_trajectory,
    )

    inputs = ("tau_R", "tau_L", "tau_1", "f_2", "tau_3")
    kd = [50.0, 200.0, 800.0, 50.0, 200.0, 800.0]
    offset = [[0.0, 0.0, 0.0]] * 3 + [[0.0, 0.05, 0.05]] * 3
    axes = {"controller.Kd": kd, "reference.offset": offset}
    schema = row_schema(axes, inputs)
    rows, ids = [], []
    rng = np.random.default_rng(0)
    for i, (k, off) in enumerate(zip(kd, offset, strict=True)):
        vid = f"{i:016x}"
        ids.append(vid)
        base = {"controller.Kd": k, "reference.offset": off, "variant": vid, "index": i}
        if i == 5:
            rows.append(base | failed_row("ValueError: a synthetic failure"))
            continue
        err = 1e-3 / k * (1 + 10 * off[1])
        summary = {
            "status": "diverged" if i == 4 else "completed",
            "t_end": 1.2 if i == 4 else 4.0,
            "failure": "diverged at t = 1.2 s" if i == 4 else None,
            "max_path_error": 10 * err,
            "max_path_error_after_approach": err,
            "final_path_error": err / 3,
            "max_velocity_error_after_1s": 1e-9 * k,
            "max_abs_control": [1.0 + j for j in range(5)],
            "max_abs_control_after_1s": [0.5 + j for j in range(5)],
            "knot_control_jump": [0.1 * k, 0.2],
            "lyapunov_residual": {"median": 1e-9, "max": 1e-6},
            "min_lambda_Q": 0.3,
            "min_sigma_L": 0.2,
            "solver": {"num_steps": 100 + i},
        }
        row = base | summary_row(summary, 1.2 if i == 4 else None, 3.4e-4, inputs)
        rows.append(row | {"wall_time_s": 1.0 + i, "batch": "b0", "worker": "local"})
        if i in (1, 2):
            t = np.linspace(0.0, 4.0, 4001)
            e = err * (1 + np.exp(-t))[:, None] * (1 + 0.1 * rng.standard_normal((t.size, 3)))
            traj = {
                "t": t,
                "q": np.zeros((t.size, 6)),
                "z": np.zeros((t.size, 5)),
                "controls": np.column_stack([np.sin(t * (j + 1)) for j in range(5)]),
                "z_ref": np.zeros((t.size, 5)),
                "d": e,
                "d_des": np.zeros((t.size, 3)),
                "path_param": t / 4.0,
            }
            write_trajectory(out, vid, trajectory_bytes(traj))
    write_rows(out, "b0", rows, schema)
    write_sweep_json(
        out,
        {
            "sweep": {"source": "synthetic", "name": "tiny", "base": "paper-k4", "chunk": 8},
            "name": "tiny",
            "axes": list(axes),
            "variants": len(rows),
            "status": "completed",
            "counts": {"completed": 4, "diverged": 1, "failed": 1},
            "summary": {"best": {"variant": ids[2], "values": {"controller.Kd": 800.0}}},
        },
    )
    return ids


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "tiny"
    out.mkdir()
    _synthetic_sweep(out)
    return out


def test_folder_kinds_and_a_folder_that_is_neither(tmp_path, sweep_folder):
    assert folder_kind(sweep_folder) == "sweep"
    assert folder_kind(tmp_path) is None
    with pytest.raises(InputError) as exc:
        write_report(tmp_path)
    assert "neither a run folder" in str(exc.value)
    with pytest.raises(SystemExit) as stop:
        main(["report", str(tmp_path / "missing")])
    assert stop.value.code == 2


def test_the_sweep_report_is_self_contained_and_small(sweep_folder):
    path = write_sweep_report(sweep_folder)
    text = path.read_text(encoding="utf-8")
    # Offline: the bundle is inlined once, no script or stylesheet is fetched.
    from plotly.offline import get_plotlyjs

    assert "<script src=" not in text and text.count(get_plotlyjs()[:300]) == 1
    payload = json.loads(text.split('id="sweep-data">', 1)[1].split("</script>", 1)[0])
    assert len(payload["rows"]) == 6 and len(payload["trajectories"]) == 2
    assert all(len(tr["t"]) <= 500 for tr in payload["trajectories"].values())
    assert payload["inputs"][:2] == ["tau_R", "tau_L"]
    assert not list(sweep_folder.glob(".*.tmp"))


@pytest.mark.slow
@needs_chromium
def test_the_run_report_loads_renders_and_its_slider_moves_the_robot(run_folder, tmp_path):
    assert CHROMIUM is not None
    with pytest.raises(SystemExit) as done:
        main(["report", str(run_folder)])
    assert done.value.code == 0
    page = run_folder / "report.html"
    shots = _shots(tmp_path)
    with Browser(CHROMIUM, 1300, 900) as browser:
        browser.open(page.as_uri())
        browser.wait_for(
            "(() => { const gd = document.getElementById('run-figure');"
            " return !!(gd && gd._fullLayout && document.querySelector('.slider-rail-rect')); })()"
        )
        browser.pump(1.0)
        assert browser.console_errors() == []
        before = browser.screenshot(shots / "run-report.png")
        assert _not_blank(before) > 10.0
        state = (
            "(() => { const gd = document.getElementById('run-figure');"
            " const tip = gd.data.find(d => d.name === 'end effector');"
            " const now = gd.data.filter(d => d.name === 'now');"
            " return {active: gd.layout.sliders[0].active, tip: [tip.x[0], tip.y[0]],"
            " marker: now.map(d => d.x[0])}; })()"
        )
        start = browser.evaluate(state)
        # A real click on the slider's rail, 70 % along: plotly animates to that frame.
        rail = browser.evaluate(
            "(() => { const el = document.querySelector('.slider-rail-rect');"
            " el.scrollIntoView({block: 'center'}); const r = el.getBoundingClientRect();"
            " return [r.left, r.top, r.width, r.height]; })()"
        )
        browser.click(rail[0] + 0.7 * rail[2], rail[1] + rail[3] / 2)
        moved = browser.wait_for(
            f"(() => {{ const s = {state}; return s.active > 0 && s.marker[0] > 0 ? s : null; }})()"
        )
        browser.pump(0.5)
        assert browser.console_errors() == []
        after = browser.screenshot(shots / "run-report-slider.png")
    assert moved["active"] > 50
    assert moved["tip"] != start["tip"]  # the robot moved
    assert all(m > 1.0 for m in moved["marker"]) and all(m == 0 for m in start["marker"])
    a = np.asarray(Image.open(before).convert("L"), float)
    b = np.asarray(Image.open(after).convert("L"), float)
    assert a.shape == b.shape and np.abs(a - b).mean() > 0.05


@pytest.mark.slow
@needs_chromium
def test_the_sweep_report_loads_and_a_click_shows_the_variant(sweep_folder, tmp_path):
    assert CHROMIUM is not None
    page = write_sweep_report(sweep_folder)
    shots = _shots(tmp_path)
    with Browser(CHROMIUM, 1300, 900) as browser:
        browser.open(page.as_uri())
        browser.wait_for(
            "document.querySelectorAll('#sweep-scatter .point').length >= 5"
            " && !!document.querySelector('#sweep-parcoords .main-svg')"
        )
        browser.pump(1.0)
        assert browser.console_errors() == []
        shot = browser.screenshot(shots / "sweep-report.png")
        assert _not_blank(shot) > 10.0
        # Click a completed point that has a trajectory (row 2 is the second completed).
        xy = browser.evaluate(
            "(() => { const pts = [...document.querySelectorAll('#sweep-scatter .point')];"
            " const gd = document.getElementById('sweep-scatter');"
            " const el = pts.find(p => p.__data__ && gd.data[0].customdata[p.__data__.i] === 2);"
            " el.scrollIntoView({block: 'center'});"
            " const r = el.getBoundingClientRect();"
            " return [r.left + r.width / 2, r.top + r.height / 2]; })()"
        )
        browser.click(*xy)
        browser.wait_for("document.querySelector('#detail h3') !== null")
        browser.wait_for("!!document.querySelector('#detail-plot .main-svg')")
        detail = browser.evaluate("document.getElementById('detail').innerText")
        # A table row click shows a variant without a trajectory, saying so.
        browser.evaluate("document.querySelector('#variants tbody tr[data-row=\"5\"]').click()")
        failed = browser.evaluate("document.getElementById('detail').innerText")
        browser.evaluate("document.querySelector('#variants tbody tr[data-row=\"1\"]').click()")
        browser.wait_for("!!document.querySelector('#detail-plot .main-svg')")
        browser.evaluate("document.getElementById('detail').scrollIntoView()")
        browser.pump(0.5)
        assert browser.console_errors() == []
        browser.screenshot(shots / "sweep-report-click.png")
    assert "0000000000000002" in detail and "completed" in detail
    assert "failed" in failed and "No trajectory saved" in failed


@pytest.mark.parametrize(
    ("governor", "says"),
    [
        (
            {"arrived": True, "arrival_time": 21.39, "nominal_arrival_time": 21.0},
            "arrived at 21.39 s",
        ),
        ({"arrived": False, "arrival_time": None, "nominal_arrival_time": 13.0}, "did not arrive"),
    ],
)
def test_the_summary_table_says_whether_a_governed_run_arrived(governor, says) -> None:
    from pathfollow.viz.html_report.run_page import _summary_table

    gov = {"min_speed_factor": 0.5, "time_of_min_speed_factor": 2.0, **governor}
    table = _summary_table({"status": "completed", "governor": gov}, ["tau_R"], ["N m"])
    assert f"{says} (nominal {governor['nominal_arrival_time']:g} s)" in table
    assert "arrival – s" not in table and "arrival None" not in table
