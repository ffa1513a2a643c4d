"""The robustness study on a short horizon and a subset of its cases; report.md's section.

The slow tests run real closed loops (paper-k4 over 6.5 s: the approach and half a second
after it). The last test replaces the runs by synthetic rows and checks what the report
writes and links.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pytest
from rich.console import Console

from pathfollow import report, robustness
from pathfollow.errors import InputError

T_END = 6.5
LABELS = (
    "payload 0 kg",
    "payload 0.5 kg",
    "payload 1 kg",
    "masses -50 %",
    "masses -20 %",
    "masses +20 %",
    "masses +50 %",
    "noise σ_q = 1e-05",
    "noise σ_q = 0.0001",
)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    cases = robustness.select_cases(*LABELS)
    result = robustness.robustness_study(out, console=Console(quiet=True), t_end=T_END, cases=cases)
    return out, {r["case"]: r for r in result["rows"]}, result


def _e(row: dict[str, Any]) -> float:
    assert row["completed"] and not row["diverged"], row
    return row["max_path_error_after_approach"]


@pytest.mark.slow
def test_files_are_written_and_agree(study) -> None:
    out, rows, _ = study
    assert list(rows) == list(LABELS)
    data = json.loads((out / "robustness.json").read_text(encoding="utf-8"))
    assert [r["case"] for r in data["rows"]] == list(LABELS)
    assert data["t_end_s"] == T_END
    md = (out / "robustness.md").read_text(encoding="utf-8")
    assert f"t ∈ [0, {T_END:g}] s" in md  # the horizon is stated
    assert "| payload 1 kg |" in md and "![robustness](robustness.png)" in md
    assert (out / "robustness.png").stat().st_size > 20_000
    for r in rows.values():
        assert r["t_end_s"] == pytest.approx(T_END)
        assert len(r["max_abs_control"]) == 5 and all(v > 0 for v in r["max_abs_control"])


@pytest.mark.slow
def test_zero_payload_reproduces_the_nominal_run_and_error_grows_with_mass(study) -> None:
    _, rows, _ = study
    e0, e05, e1 = (_e(rows[f"payload {m} kg"]) for m in ("0", "0.5", "1"))
    assert e0 <= 1e-6
    assert e0 < e05 < e1
    # No integral action: a constant unmodelled load leaves an error linear in the load.
    assert e05 > 1e-5
    assert e1 == pytest.approx(2 * e05, rel=0.1)


@pytest.mark.slow
def test_mass_errors_push_the_error_both_ways_and_grow_with_the_error(study) -> None:
    _, rows, _ = study
    err = {x: _e(rows[f"masses {x} %"]) for x in ("-50", "-20", "+20", "+50")}
    assert min(err["-50"], err["+50"]) > max(err["-20"], err["+20"])
    assert min(err.values()) > 1e-5  # far above the nominal run's error
    # Too light and too heavy a model: opposite steady errors.
    lo = np.asarray(rows["masses -50 %"]["final_error_vector"])
    hi = np.asarray(rows["masses +50 %"]["final_error_vector"])
    assert float(lo @ hi) < -0.5 * np.linalg.norm(lo) * np.linalg.norm(hi)


@pytest.mark.slow
def test_noise_error_grows_with_sigma(study) -> None:
    _, rows, _ = study
    small, large = _e(rows["noise σ_q = 1e-05"]), _e(rows["noise σ_q = 0.0001"])
    assert 1e-7 < small < large
    assert large > 3 * small
    # Noisy measurements, noisy torques: the peaks after the approach grow too.
    peak = [max(rows[k]["max_abs_control_after_approach"]) for k in LABELS[-2:]]
    assert peak[0] < peak[1]


def test_bad_horizon_and_unknown_case_are_input_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="approach plus 1 s"):
        robustness.robustness_study(tmp_path, t_end=5.5)
    with pytest.raises(InputError, match="unknown case"):
        robustness.select_cases("payload 3 kg")


def _fake_row(case: robustness.Case, t_end: float) -> dict[str, Any]:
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
    result = robustness.robustness_study(tmp_path / report.ROBUSTNESS_FOLDER, Console(quiet=True))
    md = result["markdown"]
    # The reading quotes the rows: 1 kg error, the gain ratios (0.52 and 0.50).
    assert "6.4e-04" not in md and "0.00064 m" in md
    assert "doubling K_d multiplies it by 0.50" in md and "doubling K_k multiplies it by 0.52" in md
    assert "**yes** (diverged" in md  # the synthetic 2-sample delay
    assert robustness.gain_ratios(result["rows"]) == pytest.approx({"K_k": 0.515625, "K_d": 0.5})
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
    path = report.render_paper_report(
        tmp_path, {"paper-k4": summary}, None, False, 1.0, robustness=result
    )
    text = path.read_text(encoding="utf-8")
    assert "## Robustness" in text
    targets = [t for t in re.findall(r"\]\(([^)\s]+)\)", text) if not urlsplit(t).scheme]
    ours = [t for t in targets if t.startswith(f"{report.ROBUSTNESS_FOLDER}/")]
    assert {f"{report.ROBUSTNESS_FOLDER}/{f}" for f in ("robustness.png", "robustness.md")} <= set(
        ours
    )
    assert all((tmp_path / t).is_file() for t in ours), ours
