"""The built-in ``tiago-paper-path-mujoco``: TIAGo from its URDF, on its own base in MuJoCo.

The scenario's base (casters, wheel bodies) is checked against the URDF read
independently, its sample time against the stable bound, and a short run through
:func:`pathfollow.runner.run_scenario` against what the full run reports.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow.errors import InputError
from pathfollow.robot.builtin_urdf import example_robot_data
from pathfollow.robot.urdf_tree import read_urdf
from pathfollow.runner import PLANT_COMPARISON_FIGURE, check_sample_time, prepare, run_scenario
from pathfollow.scenario import load_scenario, scenario_from_mapping
from pathfollow.viz.plant_comparison import plant_comparison_figure

NAME = "tiago-paper-path-mujoco"


def _variant(**sections):
    data = load_scenario(NAME).model_dump(exclude_none=True)
    for key, value in sections.items():
        data[key] = data.get(key, {}) | value
    return scenario_from_mapping(data)


def _in_footprint(tree, link: str) -> np.ndarray:
    """The placement (4, 4) of ``link`` in the URDF's root frame, along its joints."""
    by_child = {j.child: j for j in tree.joints}
    pose = np.eye(4)
    while link in by_child:
        joint = by_child[link]
        pose = joint.origin @ pose
        link = joint.parent
    assert link == tree.root
    return pose


def test_the_mujoco_base_is_tiagos_own():
    """Casters where the URDF's caster wheels touch the floor, of their radius; wheel
    bodies of the URDF's wheel mass and width."""
    tree = read_urdf(example_robot_data("tiago_description/robots/tiago_no_hand.urdf"))
    casters = sorted(name for name in tree.links if name.startswith("caster_") and "_2_" in name)
    assert len(casters) == 4
    spheres = []
    for name in casters:
        (shape,) = tree.shapes[name]
        assert shape.shape == "sphere"
        centre = _in_footprint(tree, name)[:3, 3]
        # The sphere rests on the floor (the root frame is on it).
        assert centre[2] == pytest.approx(shape.size[0], abs=1e-9)
        spheres.append((centre[0], centre[1], shape.size[0]))
    plant = load_scenario(NAME).plant
    given = sorted(zip(plant.caster_x, plant.caster_y, [plant.caster_radius] * 4, strict=True))
    np.testing.assert_allclose(given, sorted(spheres), atol=1e-9)
    wheel = tree.shapes["wheel_right_link"][0]
    assert plant.wheel_width == pytest.approx(wheel.size[1])
    assert plant.wheel_mass == pytest.approx(tree.inertials["wheel_right_link"].mass)


def test_its_sample_time_is_within_the_bound_and_a_larger_gain_is_refused():
    """At K_d = 30 the 1 ms sample time is half the bound 2 lambda_min(Q*)/K_d (the
    wrist's armature); the URDF's own TIAGo at the same gains is refused before it
    compiles."""
    setup = prepare(load_scenario(NAME))
    assert setup.scenario.controller.sample_time == 1e-3
    assert 1.9e-3 < setup.ts_bound < 2.1e-3 and check_sample_time(setup) is None
    with pytest.raises(InputError) as exc:
        check_sample_time(prepare(_variant(robot={"model": "tiago"})))
    assert exc.value.field == "controller.sample_time" and "armature" in str(exc.value)


@pytest.mark.slow
def test_a_short_tiago_mujoco_run_stands_rolls_and_stays_within_its_limits(tmp_path):
    """1.5 s of the scenario: it completes on MuJoCo with the URDF's effort limits (no
    input saturates, every demand within the governor's margin), both wheels stay on
    the floor without spinning, and the reduced-model twin runs beside it."""
    sc = _variant(simulation={"t_end": 1.5})
    # The run figures of a MuJoCo run are tests/sim/test_mujoco_scenario.py's; here the
    # comparison with the twin is drawn alone (below).
    run = run_scenario(sc, tmp_path / "tiago", figures=False, animation=False)
    summary = json.loads((run.out / "summary.json").read_text())
    assert summary["completed"], summary.get("failure")
    plant = summary["plant"]
    assert plant["kind"] == "mujoco" and plant["mujoco"]["caster_y"] == [-0.102, 0.102] * 2
    contacts, twin = plant["contacts"], plant["model_twin"]
    assert contacts["unstable_at"] is None and contacts["lift_off_s"] == 0.0
    assert contacts["peak_slip_lateral_m_s"] < 0.01
    # TIAGo's 65 kg: each wheel carries tens of newtons (the casters most of the rest).
    assert contacts["min_wheel_load_N"] > 20.0
    assert max(contacts["peak_roll_rad"], contacts["peak_pitch_rad"]) < 1e-3
    assert twin["completed"] and twin["max_end_effector_distance_m"] < 1e-3
    actuators = summary["actuators"]
    assert actuators["effort_limits"][:3] == [6.0, 6.0, 2000.0]
    assert max(actuators["saturated_s"]) == 0.0 and actuators["max_demand_ratio"] <= 0.9 + 1e-6
    assert summary["max_path_error"] < 1e-3
    records = np.load(run.out / "plant_contacts.npz")
    assert records["t"].size >= 3000 and records["normal_force"].shape[1] == 2
    result = run.result
    figure = plant_comparison_figure(
        result.twin.trajectory,
        result.trajectory,
        result.setup.plant.records(),
        tmp_path / PLANT_COMPARISON_FIGURE,
        model=result.setup.controller.model,
    )
    assert figure.stat().st_size > 10_000
