"""From a scenario to a finished run: set-up, simulation, metrics and result files.

:func:`prepare` turns a validated :class:`~pathfollow.scenario.Scenario` into immutable
objects (path, frame, robot, plant, controller, options;
:mod:`pathfollow.runner.assembly`, checked against each other by
:mod:`pathfollow.runner.checks`); :func:`run_setup` runs the loop and evaluates every
output (:mod:`pathfollow.runner.execution`, summarized by
:mod:`pathfollow.runner.summaries`); :func:`write_results` writes the result folder
(docs/results.md) atomically, ``summary.json`` last (:mod:`pathfollow.runner.results`;
figures and animation by :mod:`pathfollow.runner.artefacts`); :func:`run_scenario` does
all of it for ``pathfollow run`` (:mod:`pathfollow.runner.pipeline`).
"""

from __future__ import annotations

from pathfollow.runner.artefacts import PLANT_COMPARISON_FIGURE
from pathfollow.runner.assembly import (
    GOVERNED_HORIZON,
    Setup,
    check_sample_time,
    effort_limits,
    prepare,
    start_state,
)
from pathfollow.runner.checks import (
    MAX_OUTPUT_SAMPLES,
    MAX_PLANT_SUBSTEPS,
    path_length,
    sample_time_bound,
)
from pathfollow.runner.execution import (
    LIMITED_KEYS,
    TRAJECTORY_KEYS,
    RunResult,
    device_info,
    run_outputs,
    run_setup,
    twin_summary,
)
from pathfollow.runner.pipeline import ProgressSink, ScenarioRun, StageHook, run_scenario
from pathfollow.runner.results import write_partial, write_results
from pathfollow.runner.summaries import (
    IMPLAUSIBLE_CONTROL,
    IMPLAUSIBLE_VELOCITY,
    contact_summary,
    failure_message,
    implausible,
    plant_summary,
    profile_summary,
    robot_summary,
    run_outcome,
    run_summary,
    solver_summary,
)

__all__ = [
    "GOVERNED_HORIZON",
    "IMPLAUSIBLE_CONTROL",
    "IMPLAUSIBLE_VELOCITY",
    "LIMITED_KEYS",
    "MAX_OUTPUT_SAMPLES",
    "MAX_PLANT_SUBSTEPS",
    "PLANT_COMPARISON_FIGURE",
    "TRAJECTORY_KEYS",
    "ProgressSink",
    "RunResult",
    "ScenarioRun",
    "Setup",
    "StageHook",
    "check_sample_time",
    "contact_summary",
    "device_info",
    "effort_limits",
    "failure_message",
    "implausible",
    "path_length",
    "plant_summary",
    "prepare",
    "profile_summary",
    "robot_summary",
    "run_outcome",
    "run_outputs",
    "run_scenario",
    "run_setup",
    "run_summary",
    "sample_time_bound",
    "solver_summary",
    "start_state",
    "twin_summary",
    "write_partial",
    "write_results",
]
