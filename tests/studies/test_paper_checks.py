"""The checks report.md states: each bound met by results that meet it, missed by ones that do
not, and report.md held to the saved results by verify_report."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from pathfollow.studies import paper_checks as pc


def _summary(case: str) -> dict[str, Any]:
    return {
        "status": "completed",
        "completed": True,
        "path": {"continuity_at_knots": [3, 3, 3] if case == "paper-k4" else [2, 2, 2, 2]},
        "max_path_error_after_approach": 1.2e-7,
        "final_path_error": 3e-9,
        "max_velocity_error_after_1s": 2e-6,
        "lyapunov_residual": {"median": 1e-11, "max": 1e-8, "samples": 133},
        "knot_control_jump": [0.01, 0.02, 0.004],
    }


def _spike_rows() -> list[dict[str, Any]]:
    rows = []
    for case, scale in (("Frenet k=3", 1.0), ("Frenet k=4", 1e-3), ("Bishop k=3", 1e-3)):
        variants = [(o, 1.0) for o in (0.0, 0.02, 0.05, 0.1)]
        variants += [(0.05, 2.0), (0.05, 4.0)] if case == "Frenet k=3" else []
        for offset, kd in variants:
            rows.append(
                {
                    "case": case,
                    "offset_m": offset,
                    "kd_scale": kd,
                    "sample_time_s": 0.0,
                    "knot_jump": scale * (1e-3 + 40.0 * offset),
                    "max_path_error_after_approach": 1e-7 + (1e-5 * offset if scale == 1 else 0),
                    "max_path_error_before_knot": 1e-7,
                    "knot_kick_m": (1e-3 * offset + 1e-9) / kd**0.8,
                    "recovery_s": 0.1,
                    "completed": True,
                }
            )
        for ts in (100e-6, 50e-6, 25e-6):
            rows.append(
                {
                    "case": case,
                    "offset_m": 0.05,
                    "kd_scale": 1.0,
                    "sample_time_s": ts,
                    "knot_jump": scale * 1e-2 / ts,
                    "completed": True,
                }
            )
    return rows


def _robustness_rows() -> list[dict[str, Any]]:
    def row(case: str, err: float, vector=(1.0, 0.0, 0.0)) -> dict[str, Any]:
        return {
            "case": case,
            "completed": True,
            "max_path_error_after_approach": err,
            "final_error_vector": list(vector),
        }

    return [
        row("payload 0 kg", 3e-8),
        row("payload 0.5 kg", 3.2e-4),
        row("payload 1 kg", 6.4e-4),
        row("masses -50 %", 3e-4, (-1.0, 0.1, 0.0)),
        row("masses -20 %", 1e-4),
        row("masses +20 %", 1.1e-4),
        row("masses +50 %", 2.9e-4, (1.0, 0.0, 0.1)),
        row("noise σ_q = 1e-05", 2e-6),
        row("noise σ_q = 0.0001", 2e-5),
    ]


def _torque_rows() -> list[dict[str, Any]]:
    def row(run: str, after: float, err: float, ratio: float | None) -> dict[str, Any]:
        return {
            "run": run,
            "completed": True,
            "max_abs_control_after_1s": after,
            "max_path_error_after_approach": err,
            "max_demand_ratio": ratio,
        }

    return [
        row("paper-k4", 3000.0, 1.2e-7, None),
        row("paper-k4-soft", 150.0, 9e-8, None),
        row("paper-k4-limits", 90.0, 1e-7, 0.95),
        row("paper-k4-limits-unlimited", 400.0, 1e-7, None),
    ]


def _all() -> tuple[dict[str, Any], list[dict], list[dict], list[dict]]:
    summaries = {c: _summary(c) for c in ("paper-k3", "paper-k4")}
    return summaries, _spike_rows(), _robustness_rows(), _torque_rows()


def test_results_within_every_bound_meet_every_check() -> None:
    checks = pc.paper_checks(*_all())
    assert len(checks) >= 35
    assert [c.name for c in checks if not c.met] == []
    # One row per claim: names are unique, so report.md can be compared row by row.
    assert len({c.name for c in checks}) == len(checks)
    # A '|' would split a cell of the markdown table.
    assert not [c for c in checks if "|" in f"{c.name}{c.value}{c.bound}"]


def _set(data: Any, path: tuple, value: Any) -> None:
    for key in path[:-1]:
        data = data[key]
    data[path[-1]] = value


def _index(rows: list[dict], **match: Any) -> int:
    return next(i for i, r in enumerate(rows) if all(r.get(k) == v for k, v in match.items()))


SPIKE, ROB, TORQ = 1, 2, 3
K3_OFF01 = {"case": "Frenet k=3", "offset_m": 0.1, "kd_scale": 1.0, "sample_time_s": 0.0}
BREAKS = [
    # (which part, path into it, value, the check that must then fail)
    (0, ("paper-k4", "max_path_error_after_approach"), 2e-6, "paper-k4: max ‖d − d_d‖ after"),
    (0, ("paper-k3", "path", "continuity_at_knots"), [2, 1], "paper-k3: path continuity"),
    (0, ("paper-k4", "lyapunov_residual", "median"), 1e-7, "paper-k4: Lyapunov residual"),
    (0, ("paper-k4", "knot_control_jump"), [0.01, 0.2], "paper-k4 (C3): largest control jump"),
    (0, ("paper-k3", "completed"), False, "paper-k3: run completed"),
    (0, ("paper-k3", "final_path_error"), float("nan"), "paper-k3: final"),
    (SPIKE, (K3_OFF01, "knot_jump"), 8.0, "knot spikes, Frenet k=3: knot jump at 0.1 m"),
    (SPIKE, (K3_OFF01, "knot_kick_m"), 1e-3, "knot spikes, Frenet k=3: path error kick"),
    (SPIKE, (K3_OFF01, "recovery_s"), None, "knot spikes: time back below"),
    (SPIKE, ({"case": "Bishop k=3", "sample_time_s": 25e-6}, "knot_jump"), 20.0, "Bishop k=3"),
    (ROB, ({"case": "payload 1 kg"}, "max_path_error_after_approach"), 9e-4, "at 1 kg / at 0.5"),
    (ROB, ({"case": "payload 0 kg"}, "completed"), False, "robustness, payload 0 kg"),
    (ROB, ({"case": "masses +50 %"}, "final_error_vector"), [-1.0, 0.0, 0.0], "cosine"),
    (ROB, ({"case": "noise σ_q = 0.0001"}, "max_path_error_after_approach"), 3e-6, "σ_q = 1e-4"),
    (TORQ, ({"run": "paper-k4-limits"}, "max_demand_ratio"), 1.2, "largest demand / effort"),
    (TORQ, ({"run": "paper-k4-soft"}, "max_abs_control_after_1s"), 2000.0, "published law /"),
]


@pytest.mark.parametrize(("part", "where", "value", "fails"), BREAKS, ids=lambda x: None)
def test_a_result_outside_its_bound_fails_its_check(part, where, value, fails) -> None:
    parts = list(copy.deepcopy(_all()))
    data = parts[part]
    if isinstance(where[0], dict):
        data = data[_index(data, **where[0])]
        where = where[1:]
    _set(data, where, value)
    failed = [c.name for c in pc.paper_checks(*parts) if not c.met]
    assert len(failed) >= 1 and all(fails in name for name in failed), failed


def test_parts_not_run_have_no_checks_and_missing_rows_fail() -> None:
    summaries = {"paper-k4": _summary("paper-k4")}
    names = [c.name for c in pc.paper_checks(summaries)]
    assert names and all(n.startswith("paper-k4") for n in names)
    # A study that ran without its rows (an empty table) cannot meet its checks.
    assert not any(c.met for c in pc.knot_spike_checks([]) if "every run" not in c.name)
    assert not any(c.met for c in pc.robustness_checks([]))


def test_the_table_reads_back_as_written() -> None:
    checks = pc.paper_checks(*_all())
    checks[3] = pc.Check(checks[3].name, "2e-06", checks[3].bound, False)
    text = "# r\n\n" + pc.render_checks(checks) + "\n\n## Next\n\n| a | b | c | yes |\n"
    assert pc.parse_checks(text) == checks
    assert f"{len(checks) - 1} of {len(checks)} checks met" in text
    assert pc.parse_checks("# no table\n") == []


def _write_folder(out: Path) -> None:
    """A finished paper folder with the synthetic results and their report.md."""
    summaries, spikes, robust, torques = _all()
    for case, s in summaries.items():
        (out / case).mkdir(parents=True)
        (out / case / "summary.json").write_text(json.dumps(s))
        for name in ("trajectory.npz", "report.html"):
            (out / case / name).write_bytes(b"x")
    for folder, name, rows in (
        ("knot-spikes", "knot-spikes.json", spikes),
        ("robustness", "robustness.json", robust),
        ("torques", "torques.json", torques),
    ):
        (out / folder).mkdir()
        (out / folder / name).write_text(json.dumps({"rows": rows}))
    (out / "fig.png").write_bytes(b"png")
    table = pc.render_checks(pc.paper_checks(summaries, spikes, robust, torques))
    (out / "report.md").write_text(f"# Report\n\n![](fig.png)\n\n{table}\n\n## Figures\n")


def test_verify_report_holds_report_md_to_the_saved_results(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    _write_folder(out)
    assert pc.verify_report(out) == []
    # A number in report.md that is not the run's own.
    md = out / "report.md"
    text = md.read_text(encoding="utf-8")
    md.write_text(text.replace("| 1.2e-07 | ≤ 1e-06 |", "| 1.1e-07 | ≤ 1e-06 |", 1))
    problems = pc.verify_report(out)
    assert len(problems) == 1 and "differ from the saved results" in problems[0]
    assert "report.md 1.1e-07" in problems[0]
    md.write_text(text)
    # A saved result outside its bound: report.md agrees, but the check is not met.
    s = json.loads((out / "paper-k4" / "summary.json").read_text())
    s["final_path_error"] = 5e-6
    (out / "paper-k4" / "summary.json").write_text(json.dumps(s))
    _rewrite_table(out)
    assert pc.verify_report(out) == [
        "not met: paper-k4: final ‖d − d_d‖ [m] = 5e-06 (bound ≤ 1e-06)"
    ]


def _rewrite_table(out: Path) -> None:
    table = pc.render_checks(pc.folder_checks(out, ("paper-k3", "paper-k4")))
    (out / "report.md").write_text(f"# Report\n\n![](fig.png)\n\n{table}\n")


def test_verify_report_names_missing_files(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    _write_folder(out)
    (out / "fig.png").unlink()
    (out / "paper-k3" / "report.html").unlink()
    problems = pc.verify_report(out)
    assert any("report.html: missing" in p for p in problems), problems
    assert any("links to fig.png" in p for p in problems), problems
    (out / "report.md").write_text("# Report without checks\n")
    assert pc.verify_report(out)[-1].endswith("no '## Checks' table")
    assert pc.verify_report(tmp_path / "nowhere") == [
        f"{tmp_path / 'nowhere' / 'report.md'}: missing"
    ]


def test_the_ci_check_passes_a_good_folder_and_fails_a_broken_one(tmp_path: Path) -> None:
    script = Path(__file__).resolve().parents[2] / ".ci" / "check_demo.py"
    out = tmp_path / "paper"
    _write_folder(out)
    ok = subprocess.run([sys.executable, script, out], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "checks met; files and links present" in ok.stdout
    (out / "paper-k4" / "report.html").unlink()
    bad = subprocess.run([sys.executable, script, out], capture_output=True, text=True)
    assert bad.returncode == 1
    assert "paper-k4" in bad.stderr and "report.html: missing" in bad.stderr
