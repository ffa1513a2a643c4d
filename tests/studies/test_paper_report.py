"""report.md: every figure and file it links to is where the writers put it.

The runs and the study's simulations are replaced by synthetic numbers; everything that
names or writes a file (the report, the study's writers, the run figures, Fig. 3) is the
real code.
"""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pytest
from rich.console import Console

from pathfollow import runner
from pathfollow.sim.io import write_json_atomic, write_npz_atomic
from pathfollow.studies import (
    knot_spikes,
    paper,
    paper_report,
    robustness,
    robustness_cases,
    torques,
)
from pathfollow.studies.paper_layout import (
    KNOT_SPIKE_FOLDER,
    PAPER_CASES,
    ROBUSTNESS_FOLDER,
    TORQUE_FOLDER,
)
from pathfollow.viz.run_figures import write_run_figures

KNOT_TIMES = [8.0, 16.0]


def _trajectory(n: int = 200) -> dict[str, np.ndarray]:
    """Arrays shaped like a run's ``trajectory.npz`` (plausible, not solved)."""
    t = np.linspace(0.0, 20.0, n)
    u = 0.5 * t
    r = np.column_stack([np.cos(0.3 * u), np.sin(0.3 * u), 1.0 + 0.05 * u])
    d_des = np.outer(np.exp(-t), [0.0, 0.1, 0.1])
    d = d_des + np.outer(np.exp(-3.0 * t), [1e-3, -1e-3, 2e-3])
    q = np.column_stack([r[:, 0] - 0.5, r[:, 1], 0.3 * u, 0.1 * np.sin(t), 0.2 + 0 * t, t / 40])
    z = np.column_stack([np.sin(t + k) for k in range(5)])
    return {
        "t": t,
        "q": q,
        "z": z,
        "controls": z + 0.1 * np.sign(t[:, None] - KNOT_TIMES[0]),
        "z_ref": z + np.exp(-t)[:, None] * 1e-3,
        "d": d,
        "d_des": d_des,
        "path_param": u,
        "p": r + d,
        "r": r,
        "S": np.broadcast_to(np.eye(3), (n, 3, 3)).copy(),
        "curvature": 0.3 + 0.01 * u,
        "torsion": 0.05 * np.sign(u - 4.0),
    }


def _summary(name: str) -> dict[str, Any]:
    return {
        "scenario": name,
        "path": {"continuity_at_knots": [2, 2], "knots": [4.0, 8.0]},
        "max_path_error_after_approach": 3e-9,
        "final_path_error": 1e-10,
        "max_velocity_error_after_1s": 2e-6,
        "max_abs_control_after_1s": [1.0, 2.0, 3.0, 4.0, 5.0],
        "max_abs_control": [10.0, 20.0, 30.0, 40.0, 50.0],
        "knot_control_jump": [0.1, float("nan")],
        "lyapunov_residual": {"median": 1e-12, "max": 1e-9},
        "solver": {"num_steps": 3632},
        "wall_time_s": 1.5,
        "robot": {"model": "unicycle-rpr", "inputs": ["tau_R", "tau_L", "tau_1", "f_2", "tau_3"]},
    }


def _fake_run_scenario(scenario: str, out: Path, *, figures: bool, animation: bool, stage=None):
    # Writes the run figures where write_results puts them (<out>/figures).
    assert figures
    write_run_figures(_trajectory(), out / "figures", knot_times=KNOT_TIMES, scenario_name=scenario)
    summary = _summary(scenario) | {"t_end": 40.0, "completed": True}
    write_npz_atomic(out / "trajectory.npz", _trajectory())
    write_json_atomic(out / "summary.json", summary)
    return SimpleNamespace(result=SimpleNamespace(summary=summary), out=out)


def _study_rows(label: str, continuous: bool) -> list[dict[str, Any]]:
    rows = []
    for i, x in enumerate((0.0, 0.05) if continuous else (100e-6, 50e-6)):
        rows.append(
            {
                "case": label,
                "controller": "continuous, exact" if continuous else "digital, backward difference",
                "offset_m": x if continuous else 0.05,
                "kd_scale": 1.0,
                "sample_time_s": 0.0 if continuous else x,
                "knot_time_s": 8.0,
                "knot_jump": 1e-3 * (i + 1),
                "max_path_error_after_approach": 1e-9 if continuous else None,
                "max_path_error_before_knot": 1e-9 if continuous else None,
                "knot_kick_m": 1e-6 if continuous else None,
                "recovery_s": 0.01 if continuous else None,
                "completed": True,
                "steps": 100,
            }
        )
    return rows


def _torque_case(scenario, folder: Path) -> Path:
    """A torque-study run: synthetic arrays and summary where run_scenario writes them."""
    traj = _trajectory()
    n = len(traj["t"])
    limited = scenario.robot.effort_limits is not None
    dip = 0.1 * np.exp(-((traj["t"] - 10.0) ** 2)) if limited else np.zeros(n)
    traj["speed_factor"] = 1.0 - dip
    summary = _summary(scenario.name) | {"t_end": 20.0, "completed": True}
    if limited:
        traj["controls_demanded"] = traj["controls"]
        summary["actuators"] = {"saturated_s": [0.0] * 5, "max_demand_ratio": 0.9}
        summary["governor"] = {"min_speed_factor": float(traj["speed_factor"].min())}
    folder.mkdir(parents=True, exist_ok=True)
    write_npz_atomic(folder / "trajectory.npz", traj)
    write_json_atomic(folder / "summary.json", summary)
    return folder


def _robustness_row(case: robustness_cases.Case, t_end: float) -> dict[str, Any]:
    return {
        "case": case.label,
        "group": case.group,
        "value": case.value,
        "controller": "digital" if case.digital else "continuous",
        "status": "completed",
        "completed": True,
        "diverged": False,
        "t_end_s": t_end,
        "max_path_error_after_approach": 1e-4 * (1.0 + case.value),
        "final_path_error": 1e-4,
        "max_path_error": 1e-3,
        "final_error_vector": [1e-4, 0.0, 0.0],
        "max_abs_control": [1.0] * 5,
        "max_abs_control_after_approach": [1.0] * 5,
        "plant": {"payload_kg": 1.0},
        "wall_time_s": 1.0,
    }


@pytest.fixture
def no_simulations(monkeypatch: pytest.MonkeyPatch) -> None:
    """The report's and the studies' simulations replaced by synthetic results."""
    # In this process: a second process would not see the replacements.
    monkeypatch.setenv("PATHFOLLOW_SIDE_PROCESS", "0")
    monkeypatch.setattr(robustness, "run_case", _robustness_row)
    monkeypatch.setattr(torques, "run_case", _torque_case)
    monkeypatch.setattr(runner, "run_scenario", _fake_run_scenario)
    monkeypatch.setattr(knot_spikes, "_first_knot_setup", lambda name: (None, 8.0))
    monkeypatch.setattr(
        knot_spikes, "_continuous_rows", lambda label, *args: _study_rows(label, continuous=True)
    )
    monkeypatch.setattr(
        knot_spikes, "_digital_rows", lambda label, *args: _study_rows(label, continuous=False)
    )


def _link_targets(markdown: str) -> list[str]:
    """Targets of the inline links and images, ``[text](target)`` / ``![alt](target)``."""
    return re.findall(r"\]\(([^)\s]+)\)", markdown)


@pytest.mark.slow
def test_every_relative_link_of_report_md_exists(tmp_path: Path, no_simulations: None) -> None:
    out = tmp_path / "paper"
    summaries = paper.run_paper_study(out, animation=False, console=Console(quiet=True))
    assert set(summaries) == set(PAPER_CASES)
    text = (out / "report.md").read_text(encoding="utf-8")
    targets = [t for t in _link_targets(text) if not urlsplit(t).scheme]
    # Fig. 3, every case's figures, and the study's figure.
    assert len(targets) >= 2 + 8 * len(summaries)
    missing = [t for t in targets if not (out / t).is_file()]
    assert not missing, f"report.md links to files that do not exist: {missing}"
    assert any(t.startswith(f"{KNOT_SPIKE_FOLDER}/") for t in targets)
    assert f"{ROBUSTNESS_FOLDER}/robustness.png" in targets
    for figure in (torques.REDUNDANCY_FIGURE, torques.LIMITS_FIGURE):
        assert f"{TORQUE_FOLDER}/{figure}" in targets


def test_study_links_are_rebased_onto_its_folder(tmp_path: Path) -> None:
    md = "![knot spikes](knot-spikes.png), [table](sub/t.md), [web](https://example.org/x)"
    path = paper_report.write_report_md(
        tmp_path, {"paper-k3": _summary("paper-k3")}, {"markdown": md, "rows": []}, False, 1.0
    )
    text = path.read_text(encoding="utf-8")
    folder = KNOT_SPIKE_FOLDER
    assert f"![knot spikes]({folder}/knot-spikes.png)" in text
    assert f"[table]({folder}/sub/t.md)" in text
    assert "[web](https://example.org/x)" in text


def test_the_inputs_are_named_from_the_cases_models(tmp_path: Path) -> None:
    assert paper_report.unicode_name("tau_R") == "τ_R" and paper_report.unicode_name("f_2") == "f_2"
    assert paper_report.unicode_name("taurus") == "taurus"
    summaries = {"paper-k3": _summary("paper-k3"), "paper-k4": _summary("paper-k4")}
    text = paper_report.write_report_md(tmp_path, summaries, None, False, 1.0).read_text("utf-8")
    # From the summaries' robot.inputs: the reference robot's names, as always.
    assert "| max \\|u\\| after 1 s (τ_R, τ_L, τ_1, f_2, τ_3) |" in text
    # Never from a built-in scenario of the same name: a robot that named its inputs
    # otherwise keeps its names.
    mine = {"paper-k4": _summary("paper-k4") | {"robot": {"inputs": ["tau_R", "tau_L", "tau_a"]}}}
    text = paper_report.write_report_md(tmp_path, mine, None, False, 1.0).read_text("utf-8")
    assert "| max \\|u\\| after 1 s (τ_R, τ_L, τ_a) |" in text
    other = {"paper-k3": ("tau_R", "tau_L", "tau_1"), "paper-k4": ("tau_R", "tau_L")}
    text = paper_report.write_report_md(
        tmp_path, summaries, None, False, 1.0, controls=other
    ).read_text("utf-8")
    assert "| max \\|u\\| after 1 s (in the order of each robot's u) |" in text
