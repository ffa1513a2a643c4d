"""``[plant] kind = "mujoco"`` from a scenario: validation, the run, its files and numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow.errors import InputError
from pathfollow.runner import PLANT_COMPARISON_FIGURE, prepare, run_scenario
from pathfollow.scenario import load_scenario, scenario_from_mapping


def _mujoco(**sections):
    data = load_scenario("paper-k4-mujoco").model_dump(exclude_none=True)
    for key, value in sections.items():
        data[key] = data.get(key, {}) | value
    return scenario_from_mapping(data)


@pytest.mark.parametrize(
    ("sections", "field", "words"),
    [
        ({"controller": {"sample_time": 0.0}}, "plant.kind", "digital controller"),
        ({"plant": {"timestep": 3e-4}}, "plant.timestep", "must divide"),
    ],
)
def test_mujoco_plant_keys_are_checked_before_any_work(sections, field, words):
    with pytest.raises(InputError) as exc:
        prepare(_mujoco(**sections))
    assert exc.value.field == field and words in str(exc.value)


def test_mujoco_keys_need_kind_mujoco():
    data = load_scenario("paper-k4-payload").model_dump(exclude_none=True)
    data["plant"]["timestep"] = 1e-3
    with pytest.raises(InputError) as exc:
        scenario_from_mapping(data)
    assert exc.value.field == "plant.timestep" and "mujoco" in str(exc.value)


@pytest.mark.slow
def test_a_short_mujoco_run_writes_contacts_twin_and_figures(tmp_path):
    """1 s of paper-k4-mujoco: it completes, stays near the path (the approach is under
    way, so the bound is loose), and the folder has the contact records and the figure
    against the reduced model run at the same sample time."""
    sc = _mujoco(simulation={"t_end": 1.0})
    run = run_scenario(sc, tmp_path / "mj", animation=True)
    summary = json.loads((run.out / "summary.json").read_text())
    assert summary["completed"], summary.get("failure")
    plant = summary["plant"]
    assert plant["kind"] == "mujoco" and plant["mujoco"]["timestep"] == 5e-4
    contacts, twin = plant["contacts"], plant["model_twin"]
    assert contacts["unstable_at"] is None and contacts["lift_off_s"] == 0.0
    assert 0.0 < contacts["peak_slip_lateral_m_s"] < 0.05
    assert contacts["min_wheel_load_N"] > 10.0
    assert twin["completed"] and twin["max_end_effector_distance_m"] < 1e-2
    assert summary["max_path_error"] < 0.05
    records = np.load(run.out / "plant_contacts.npz")
    assert records["t"].size >= 1000 and records["slip_lateral"].shape[1] == 2
    assert (run.out / "figures" / PLANT_COMPARISON_FIGURE).is_file()
    assert (run.out / "animation.gif").is_file()
    assert "plant_contacts.npz" in summary["files"]
