"""A URDF robot through the unchanged closed loop: the reference robot, exported as a
wheeled URDF and loaded back through the URDF route, follows paper-k4 as the hand-written
model does (same states, same torques, to the solver's rounding)."""

from __future__ import annotations

import numpy as np
import pytest

import pathfollow  # noqa: F401
from pathfollow import runner
from pathfollow.robot.urdf import to_urdf
from pathfollow.scenario import load_scenario, scenario_from_mapping

T_END = 0.3


@pytest.mark.slow
def test_urdf_route_runs_the_reference_robot_like_the_hand_written_model(tmp_path):
    path = tmp_path / "unicycle_rpr.urdf"
    path.write_text(to_urdf(base="wheels"))
    data = load_scenario("paper-k4").model_dump(exclude_none=True)
    data["simulation"]["t_end"] = T_END
    own = scenario_from_mapping(data)
    data["robot"] = data["robot"] | {
        "model": "urdf",
        "urdf": str(path),
        "end_effector": "end_effector",
        "params": {},
    }
    urdf = scenario_from_mapping(data)
    a = runner.run_setup(runner.prepare(own))
    b = runner.run_setup(runner.prepare(urdf))
    assert a.summary["completed"] and b.summary["completed"]
    # Different arithmetic (geometric Jacobians, Newton-Euler Coriolis terms, a wheel
    # armature of zero) under the same adaptive solver: equal to its tolerance.
    for key, atol in (("q", 1e-9), ("z", 1e-7), ("controls", 1e-4), ("p", 1e-9)):
        np.testing.assert_allclose(b.trajectory[key], a.trajectory[key], rtol=0, atol=atol)
    assert b.summary["solver"]["num_steps"] == pytest.approx(
        a.summary["solver"]["num_steps"], rel=0.05
    )
