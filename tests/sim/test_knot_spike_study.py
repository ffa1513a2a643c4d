"""The knot-spike study (issue 7) on a reduced grid: what makes the controls spike."""

from __future__ import annotations

import json

import pytest

from pathfollow.study import knot_spike_study

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("knot-spikes")
    result = knot_spike_study(out, offsets=(0.0, 0.05, 0.1), sample_times=(100e-6, 50e-6))
    return out, result["rows"]


def _rows(rows, case, **match):
    return [r for r in rows if r["case"] == case and all(r[k] == v for k, v in match.items())]


def test_writes_table_figure_and_json(study):
    out, rows = study
    assert json.loads((out / "knot-spikes.json").read_text())["rows"] == rows
    assert (out / "knot-spikes.png").stat().st_size > 10_000
    assert "| Frenet k=3 |" in (out / "knot-spikes.md").read_text()


def test_frenet_c2_jump_grows_with_offset_and_as_one_over_ts(study):
    _, rows = study
    cont = _rows(rows, "Frenet k=3", sample_time_s=0.0, kd_scale=1.0)
    jumps = [r["knot_jump"] for r in sorted(cont, key=lambda r: r["offset_m"])]
    assert jumps[0] < 0.01 < jumps[1] < jumps[2]  # on the path: continuous (exact zdot_ref)
    assert jumps[2] == pytest.approx(2 * jumps[1], rel=0.2)
    dig = {
        r["sample_time_s"]: r["knot_jump"]
        for r in _rows(rows, "Frenet k=3")
        if r["sample_time_s"] > 0
    }
    assert dig[50e-6] == pytest.approx(2 * dig[100e-6], rel=0.25)


def test_c3_path_and_bishop_frame_bounded_below_five_percent(study):
    _, rows = study
    ref = min(r["knot_jump"] for r in _rows(rows, "Frenet k=3", sample_time_s=50e-6))
    for case in ("Frenet k=4", "Bishop k=3"):
        for r in _rows(rows, case):
            assert r["completed"], r
            assert r["knot_jump"] <= 0.05 * ref, r


def test_all_follow_and_the_c2_kick_is_the_physical_one(study):
    _, rows = study
    for r in (r for r in rows if r["sample_time_s"] == 0.0):
        assert r["completed"], r
        # Before the knot every case holds the 1e-6 m.
        assert r["max_path_error_before_knot"] <= 1e-6, r
        assert r["recovery_s"] is not None and r["recovery_s"] <= 0.3, r
    for case in ("Frenet k=4", "Bishop k=3"):
        for r in _rows(rows, case, sample_time_s=0.0):
            assert r["max_path_error_after_approach"] <= 1e-6, r
    # Frenet on the C2 path: the desired point's velocity jumps, so the error takes a kick
    # proportional to |d| that shrinks as K_d grows (measured: 6.8e-5, 4.1e-5, 2.4e-5 m
    # at K_d x 1, 2, 4; slower than 1/K_d because the heavy platform modes' velocity error
    # decays at ~K_d / lambda(Q*), not much faster than K_k).
    k3 = {
        (r["offset_m"], r["kd_scale"]): r["knot_kick_m"]
        for r in _rows(rows, "Frenet k=3", sample_time_s=0.0)
    }
    assert k3[(0.1, 1.0)] == pytest.approx(2 * k3[(0.05, 1.0)], rel=0.2)
    assert k3[(0.05, 4.0)] < 0.7 * k3[(0.05, 2.0)] < 0.7 * 0.7 * k3[(0.05, 1.0)]
