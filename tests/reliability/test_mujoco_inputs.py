"""MuJoCo plant settings held to the scenario file's contract (issue 30): a bad setting is
one line naming its ``plant.*`` field, exit 2, at validation (before anything is built or
compiled); MuJoCo's own warnings never reach stderr and MuJoCo leaves no
``MUJOCO_LOG.TXT`` in the working directory.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from _relhelp import BASE, assert_one_line_error, listing, mutate, run_cli, write_scenario
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pathfollow import runner

pytest.importorskip("mujoco", reason="the mujoco extra is not installed")

from pathfollow.sim.mujoco_model import MAX_STEPS, MAX_STEPS_PER_SAMPLE

FAST = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
LOG = "MUJOCO_LOG.TXT"
TS = 1e-3


def mujoco_scenario(**plant: Any) -> dict[str, Any]:
    """The short base scenario on a MuJoCo plant with a 1 ms controller."""
    return mutate(
        BASE,
        ("controller.sample_time", TS),
        ("controller.Kd", 50.0),
        ("plant", {"kind": "mujoco", **plant}),
    )


_COUNTER = [0]


def run_invalid(
    folder: Path, data: dict[str, Any], capsys: pytest.CaptureFixture[str], field: str
) -> str:
    """``pathfollow run`` of ``data``: exit 2, one line naming ``field``, nothing written
    (no result folder, no MuJoCo log)."""
    _COUNTER[0] += 1
    scenario = write_scenario(folder, data, f"s{_COUNTER[0]}.toml")
    before = listing(folder)
    code, out, err = run_cli(["run", str(scenario), "--out", str(folder / "out")], capsys)
    assert code == 2, err
    line = assert_one_line_error(err, field)
    assert "WARNING" not in out + err, "MuJoCo's own warning reached the terminal"
    assert listing(folder) == before, "an invalid input wrote files"
    assert not (folder / LOG).exists()
    return line


def _must_not_simulate(setup: object) -> None:
    raise AssertionError("an invalid input reached the simulation")


@pytest.fixture(autouse=True)
def _in_tmp(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # The working directory is where MuJoCo would drop its log.
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(runner.pipeline, "run_setup", _must_not_simulate)


@FAST
@given(per_sample=st.integers(MAX_STEPS_PER_SAMPLE + 1, 10**9))
def test_too_many_mujoco_steps_per_sample_is_refused(
    per_sample: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = run_invalid(
        tmp_path, mujoco_scenario(timestep=TS / per_sample), capsys, "plant.timestep"
    )
    assert "steps per controller sample" in line and str(MAX_STEPS_PER_SAMPLE) in line


@FAST
@given(per_sample=st.integers(1, MAX_STEPS_PER_SAMPLE))
def test_a_whole_number_of_steps_per_sample_within_the_bound_is_accepted(
    per_sample: int, tmp_path: Path
) -> None:
    from pathfollow.scenario import scenario_from_mapping

    # t_end = 0.05 s: the run's total stays under MAX_STEPS for every such timestep.
    scenario = scenario_from_mapping(mujoco_scenario(timestep=TS / per_sample))
    assert scenario.plant is not None


def test_too_many_mujoco_steps_in_the_run_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t_end = 2.0 * MAX_STEPS * 1e-6
    data = mutate(mujoco_scenario(timestep=1e-6), ("simulation.t_end", t_end))
    line = run_invalid(tmp_path, data, capsys, "plant.timestep")
    assert f"{MAX_STEPS:.0e}" in line and "shorter run" in line


def test_a_timestep_that_does_not_divide_the_sample_time_is_refused_at_load(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert "divide" in run_invalid(
        tmp_path, mujoco_scenario(timestep=3e-4), capsys, "plant.timestep"
    )


def test_mujoco_with_a_continuous_controller_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = mutate(mujoco_scenario(), ("controller.sample_time", 0.0))
    assert "sample_time" in run_invalid(tmp_path, data, capsys, "plant.kind")


@FAST
@given(
    torsional=st.floats(0.0, 10.0),
    rolling=st.floats(0.0, 10.0),
)
def test_zero_sliding_friction_names_plant_friction_not_the_sample_time(
    torsional: float, rolling: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = run_invalid(
        tmp_path, mujoco_scenario(friction=[0.0, torsional, rolling]), capsys, "plant.friction"
    )
    assert "friction[0] > 0" in line and "sample_time" not in line


@FAST
@given(
    solref=st.tuples(st.floats(-1.0, 1.0), st.floats(-10.0, 10.0)).filter(
        lambda s: not ((s[0] > 0 and s[1] > 0) or (s[0] < 0 and s[1] <= 0))
    )
)
def test_solref_of_mixed_signs_or_a_zero_time_constant_is_refused(
    solref: tuple[float, float], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_invalid(tmp_path, mujoco_scenario(solref=list(solref)), capsys, "plant.solref")


@FAST
@given(index=st.integers(0, 4), value=st.sampled_from([-1.0, 0.0, 1.0, 1.5]))
def test_solimp_out_of_mujocos_ranges_is_refused(
    index: int, value: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    solimp = [0.9, 0.95, 0.001, 0.5, 2.0]
    solimp[index] = value
    valid = (0 < solimp[0] < 1, 0 < solimp[1] < 1, solimp[2] > 0, 0 < solimp[3] < 1, solimp[4] >= 1)
    if all(valid):
        return  # e.g. power = 1.0 or 1.5: a valid sigmoid
    run_invalid(tmp_path, mujoco_scenario(solimp=solimp), capsys, "plant.solimp")


def _plant(friction: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> Any:
    from pathfollow.robot import unicycle_rpr
    from pathfollow.sim.mujoco_plant import MujocoPlant
    from pathfollow.sim.mujoco_settings import MujocoSettings

    plant = MujocoPlant(unicycle_rpr(), MujocoSettings(friction=friction), record=True)
    plant.reset(np.array([0.0, 0.0, 1.57, 0.78, 1.0, 1.57]), np.zeros(5))
    return plant


def test_mujoco_warnings_are_captured_not_printed_nor_logged(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    plant = _plant()
    capfd.readouterr()
    # A non-finite input: MuJoCo warns (and would print it and write MUJOCO_LOG.TXT).
    plant.step(np.array([np.inf, 0.0, 0.0, 0.0, 0.0]), TS)
    out, err = capfd.readouterr()
    assert plant.warnings and "Nan, Inf or huge value" in plant.warnings[0]
    assert out == "" and err == ""
    assert not (tmp_path / LOG).exists()
    import mujoco

    assert mujoco.get_mju_user_warning() is None, "the handler outlived the step"


def test_a_mujoco_instability_is_blamed_on_the_plant_settings_not_the_sample_time() -> None:
    from pathfollow.sim.options import DigitalOptions

    host = SimpleNamespace(
        unstable_at=0.004,
        warnings=["Nan, Inf or huge value in QACC at DOF 6. The simulation is unstable."],
    )
    options = DigitalOptions(t_end=1.0, sample_time=TS, output_rate=1000.0)
    setup = SimpleNamespace(options=options, plant=host, ts_bound=3.4e-3, u0=0.0)
    raw = SimpleNamespace(t_fail=0.005, status="diverged")
    traj = {"t": np.array([0.0, 0.005]), "path_param": np.array([0.0, 1e-3])}
    message = runner.failure_message(setup, raw, traj)  # type: ignore[arg-type]
    assert "MuJoCo found the simulation unstable at t = 0.004 s" in message
    assert "QACC at DOF 6" in message and "plant.timestep" in message
    assert "controller.sample_time" not in message and "lambda_min" not in message
