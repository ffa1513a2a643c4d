"""The robustness study on a short horizon and three of its cases; report.md's section.

The slow tests run real closed loops (paper-k4 over 6.5 s: the approach and half a second
after it), one of each kind. The whole study's numbers (error linear in the payload, mass
errors both ways, noise) are checked where ``pathfollow paper`` produces them
(:mod:`pathfollow.studies.paper_checks`: the Checks table of report.md). The last test replaces
the runs by synthetic rows and checks what the report writes and links.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest
from rich.console import Console

from pathfollow.errors import InputError
from pathfollow.studies import paper_report, robustness, robustness_cases, robustness_table
from pathfollow.studies.paper_layout import ROBUSTNESS_FOLDER

T_END = 6.5
#: One case of each kind of run: the nominal and a loaded mismatched plant (continuous), a
#: noisy digital controller.
LABELS = ("payload 0 kg", "payload 1 kg", "noise σ_q = 1e-05")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    cases = robustness_cases.select_cases(*LABELS)
    result = robustness.robustness_study(out, console=Console(quiet=True), t_end=T_END, cases=cases)
    return out, {r["case"]: r for r in result["rows"]}, result


def _e(row: dict[str, Any]) -> float:
    assert row["completed"] and not row["diverged"], row
    return row["max_path_error_after_approach"]


@pytest.mark.slow
def test_files_are_written_and_agree(study) -> None:
    out, rows, result = study
    assert list(rows) == list(LABELS)
    data = json.loads((out / "robustness.json").read_text(encoding="utf-8"))
    assert data["rows"] == result["rows"]
    assert data["t_end_s"] == T_END
    md = (out / "robustness.md").read_text(encoding="utf-8")
    assert md.strip() == result["markdown"].strip()
    assert f"t ∈ [0, {T_END:g}] s" in md  # the horizon is stated
    assert "![robustness](robustness.png)" in md
    for label in LABELS:
        assert f"| {label} |" in md
    assert (out / "robustness.png").stat().st_size > 20_000
    for r in rows.values():
        assert r["t_end_s"] == pytest.approx(T_END)
        assert len(r["max_abs_control"]) == 5 and all(v > 0 for v in r["max_abs_control"])


@pytest.mark.slow
def test_each_kind_of_run_measures_what_it_perturbs(study) -> None:
    """The study's physics over all its cases is checked where it runs (report.md's Checks)."""
    _, rows, _ = study
    assert _e(rows["payload 0 kg"]) <= 1e-6  # the nominal run, through the mismatched plant
    assert _e(rows["payload 1 kg"]) > 1e-5  # no integral action: a steady error
    noisy = rows["noise σ_q = 1e-05"]
    assert 1e-7 < _e(noisy) < 1e-2
    assert noisy["controller"].startswith("digital") and noisy["sample_loop_gain_q0"] < 2


def test_bad_horizon_and_unknown_case_are_input_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="approach plus 1 s"):
        robustness.robustness_study(tmp_path, t_end=5.5)
    with pytest.raises(InputError, match="unknown case"):
        robustness_cases.select_cases("payload 3 kg")


def _fake_row(case: robustness_cases.Case, t_end: float) -> dict[str, Any]:
    base = {"payload": 6.4e-4, "mass": 3e-4, "gain": 3.2e-4, "digital": 1e-10}
    err = base.get(case.group, 1e-5) * (case.value if case.group == "payload" else 1.0)
    if case.group == "payload" and case.value == 0:
        err = 3e-8
    if case.group == "gain" and "K_k" in case.label:
        err = 3.3e-4
    done = case.group != "delay" or case.value < 2
    return {
        "case": case.label,
        "group": case.group,
        "value": case.value,
        "controller": "digital" if case.digital else "continuous",
        "status": "completed" if done else "diverged",
        "completed": done,
        "diverged": not done,
        "t_end_s": t_end if done else 7.0,
        "t_end_planned_s": t_end,
        "max_path_error_after_approach": err,
        "final_path_error": err / 2,
        "max_path_error": 1e-3 if done else 0.5,
        "final_error_vector": [err / 2, 0.0, 0.0],
        "max_abs_control": [100.0, 90.0, 10.0, 950.0, 70.0],
        "max_abs_control_after_approach": [10.0, 9.0, 1.0, 95.0, 7.0],
        "Kk": [50.0] * 3,
        "Kd": [500.0] * 5,
        "plant": {"matches_model": False, "payload_kg": 1.0},
        "simulate_wall_time_s": 1.0,
        "wall_time_s": 1.5,
    }


def test_report_section_links_exist_and_quotes_the_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(robustness, "run_case", _fake_row)
    result = robustness.robustness_study(tmp_path / ROBUSTNESS_FOLDER, Console(quiet=True))
    md = result["markdown"]
    # The reading quotes the rows: 1 kg error, the gain ratios (0.52 and 0.50).
    assert "6.4e-04" not in md and "0.00064 m" in md
    assert "doubling K_d multiplies it by 0.50" in md and "doubling K_k multiplies it by 0.52" in md
    assert "**yes** (diverged" in md  # the synthetic 2-sample delay
    ratios = robustness_table.gain_ratios(result["rows"])
    assert ratios == pytest.approx({"K_k": 0.515625, "K_d": 0.5})
    summary = {
        "scenario": "paper-k4",
        "path": {"continuity_at_knots": [3], "knots": [5.0]},
        "max_path_error_after_approach": 3e-8,
        "final_path_error": 1e-10,
        "max_velocity_error_after_1s": 1e-6,
        "max_abs_control_after_1s": [1.0] * 5,
        "max_abs_control": [1.0] * 5,
        "knot_control_jump": [0.1],
        "lyapunov_residual": {"median": 1e-12, "max": 1e-9},
        "solver": {"num_steps": 1},
        "wall_time_s": 1.0,
    }
    path = paper_report.write_report_md(
        tmp_path, {"paper-k4": summary}, None, False, 1.0, robustness=result
    )
    text = path.read_text(encoding="utf-8")
    assert "## Robustness" in text
    targets = [t for t in re.findall(r"\]\(([^)\s]+)\)", text) if not urlsplit(t).scheme]
    ours = [t for t in targets if t.startswith(f"{ROBUSTNESS_FOLDER}/")]
    assert {f"{ROBUSTNESS_FOLDER}/{f}" for f in ("robustness.png", "robustness.md")} <= set(ours)
    assert all((tmp_path / t).is_file() for t in ours), ours
