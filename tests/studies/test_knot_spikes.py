"""The knot-spike study's machinery on one case and a reduced grid.

The whole study (three cases, four offsets, three sample times, K_d scaled by 2 and 4) runs
in ``pathfollow paper``; its numbers are checked there (:mod:`pathfollow.studies.paper_checks`,
the "Checks" table of report.md, which ``make demo`` and CI require to be met). Here: the
same code path writes the table, the figure and the JSON, and they agree.
"""

from __future__ import annotations

import json

import pytest

from pathfollow.errors import InputError
from pathfollow.studies.knot_spikes import knot_spike_study

pytestmark = pytest.mark.slow

OFFSETS = (0.0, 0.05)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("knot-spikes")
    result = knot_spike_study(
        out, offsets=OFFSETS, sample_times=(100e-6,), cases=("Frenet k=3",), kd_scales=(2.0,)
    )
    return out, result


def test_writes_table_figure_and_json_that_agree(study):
    out, result = study
    rows = result["rows"]
    assert json.loads((out / "knot-spikes.json").read_text())["rows"] == rows
    assert (out / "knot-spikes.png").stat().st_size > 10_000
    md = (out / "knot-spikes.md").read_text()
    assert md.strip() == result["markdown"].strip()
    # One line of the table per run, in the order of the rows.
    lines = [ln for ln in md.splitlines() if ln.startswith("| Frenet k=3 |")]
    assert len(lines) == len(rows) == len(OFFSETS) + 1 + 1  # offsets, K_d x 2, one Ts
    assert [(r["controller"], r["offset_m"], r["kd_scale"]) for r in rows] == [
        ("continuous, exact", 0.0, 1.0),
        ("continuous, exact", 0.05, 1.0),
        ("continuous, exact", 0.05, 2.0),
        ("digital, backward difference", 0.05, 1.0),
    ]
    for r, line in zip(rows, lines, strict=True):
        assert f"{r['knot_jump']:.3g}" in line


def test_rows_measure_the_knot_of_a_completed_run(study):
    _, result = study
    for r in result["rows"]:
        assert r["completed"], r
        assert r["knot_time_s"] > 0 and r["steps"] > 0
        assert r["knot_jump"] >= 0
    on_path, off = (r for r in result["rows"][:2])
    # With the exact zdot_ref the controls are continuous on the path, not off it.
    assert on_path["knot_jump"] < 0.01 < off["knot_jump"]
    assert on_path["max_path_error_before_knot"] <= 1e-6


def test_an_unknown_case_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="Frenet k=5"):
        knot_spike_study(tmp_path, cases=("Frenet k=5",))
