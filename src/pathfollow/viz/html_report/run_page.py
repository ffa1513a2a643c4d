"""A run folder's ``report.html`` (:func:`write_run_report`): the run's figure with its
slider, below a table of the run's headline numbers."""

from __future__ import annotations

import html
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pathfollow import run_folder
from pathfollow.errors import InputError
from pathfollow.sim.io import write_text_atomic
from pathfollow.viz.html_report.common import (
    REPORT_NAME,
    _bundle_script,
    _fmt,
    _plotly,
    folder_kind,
    page_html,
)
from pathfollow.viz.html_report.run_figure import _input_labels, _run_figure

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator
    from pathfollow.scenario import Scenario

#: Slider positions of a run report: enough for smooth scrubbing, few enough that the
#: page stays a few MB (each frame carries the robot's segments).
DEFAULT_FRAMES = 150


def _summary_table(summary: Mapping[str, Any], names: Sequence[str], units: Sequence[str]) -> str:
    """The headline numbers of a run as an HTML table."""
    rows: list[tuple[str, str]] = [
        ("status", str(summary.get("status", "?"))),
        ("t_end (s)", _fmt(summary.get("t_end"))),
        ("max path error (m)", _fmt(summary.get("max_path_error"))),
        ("max path error after the approach (m)",
         _fmt(summary.get("max_path_error_after_approach"))),
        ("final path error (m)", _fmt(summary.get("final_path_error"))),
        ("max velocity error after 1 s", _fmt(summary.get("max_velocity_error_after_1s"))),
    ]  # fmt: skip
    peaks = summary.get("max_abs_control_after_1s")
    if isinstance(peaks, list) and len(peaks) == len(names):
        rows.append(
            (
                "max |u| after 1 s",
                ", ".join(
                    f"{n} {_fmt(v)}{' ' + u if u else ''}"
                    for n, v, u in zip(names, peaks, units, strict=True)
                ),
            )
        )
    gov = summary.get("governor")
    if isinstance(gov, dict):
        arrival = (
            f"arrived at {_fmt(gov.get('arrival_time'))} s"
            if gov.get("arrived", gov.get("arrival_time") is not None)
            else "did not arrive"
        )
        rows.append(
            (
                "speed governor",
                f"slowest {_fmt(gov.get('min_speed_factor'))} at t = "
                f"{_fmt(gov.get('time_of_min_speed_factor'))} s; {arrival} "
                f"(nominal {_fmt(gov.get('nominal_arrival_time'))} s)",
            )
        )
    if summary.get("failure"):
        rows.append(("failure", str(summary["failure"])))
    body = "".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in rows)
    return f'<table class="num">{body}</table>'


def write_run_report(
    folder: str | os.PathLike[str],
    *,
    scenario: Scenario | None = None,
    model: MobileManipulator | None = None,
    path_xyz: np.ndarray | None = None,
    frames: int = DEFAULT_FRAMES,
) -> Path:
    """Write ``folder/report.html``: the run in 3D with a time slider, and its time plots.

    Parameters
    ----------
    folder
        A run folder (docs/results.md): ``summary.json`` and ``trajectory.npz`` (or
        ``trajectory.partial.npz`` for a failed run).
    scenario
        The run's scenario (the runner has it). Without it, the one saved in the folder
        (:func:`pathfollow.run_folder.read_run_scenario`): never a built-in scenario of
        the same name.
    model
        The controller's model, for the drawing and the names and units; default
        :func:`pathfollow.scenario.robot_model` of the scenario.
    path_xyz
        The dense desired path, shape (M, 3); default the scenario's path sampled at
        2000 parameter values, else the frame origins ``r`` of the trajectory (the part
        of the path that was followed).
    frames
        Slider positions (evenly spaced samples of the run).

    Returns
    -------
    pathlib.Path
        ``folder/report.html``, written atomically.

    Raises
    ------
    InputError
        ``folder`` is not a run folder; it has no saved scenario (written by an earlier
        pathfollow); a file is missing, damaged or another run's (its SHA-256 is not the
        one in ``summary.json``); the robot cannot be built. One line, naming the file and
        the fix (re-run the scenario).
    PathfollowError
        plotly is not installed.
    """
    _plotly()
    f = Path(folder)
    if folder_kind(f) != "run":
        raise InputError("DIR", f"'{f}' is not a run folder (summary.json and trajectory.npz)")
    summary = run_folder.read_summary(f)
    if scenario is None and (model is None or path_xyz is None):
        # Never a built-in of the same name: a user's "paper-k4" may be another path on
        # another robot.
        scenario = run_folder.read_run_scenario(f, summary)
    _, tr = run_folder.read_trajectory(f, summary)
    if model is None and scenario is not None:
        from pathfollow.scenario import robot_model

        try:
            model = robot_model(scenario)
        except InputError as exc:
            # e.g. a built-in URDF robot without example-robot-data installed.
            raise InputError("DIR", f"the run's robot cannot be built: {exc}") from None
    if path_xyz is None:
        path_xyz = _scenario_path(scenario) if scenario is not None else None
    if path_xyz is None:
        path_xyz = np.asarray(tr.get("r", tr["p"]), dtype=float)

    fig = _run_figure(tr, summary, model=model, path_xyz=np.asarray(path_xyz, float), frames=frames)
    n_u = int(np.asarray(tr["controls"]).reshape(tr["t"].size, -1).shape[1])
    names, units = _input_labels(model, summary, n_u)
    name = str(summary.get("scenario", f.name))
    robot = summary.get("robot")
    robot_name = (robot.get("model") if isinstance(robot, dict) else None) or (
        "" if model is None else type(model).__name__
    )
    div = fig.to_html(
        full_html=False,
        include_plotlyjs=False,
        div_id="run-figure",
        config={"responsive": True, "displaylogo": False},
        auto_play=False,
    )
    body = (
        f"<h1>{html.escape(name)}</h1>"
        f"<p class='sub'>pathfollow {html.escape(str(summary.get('version', '')))}"
        f"{' · robot ' + html.escape(str(robot_name)) if robot_name else ''}"
        f" · {tr['t'].size} samples, t = {tr['t'][0]:.3g}…{tr['t'][-1]:.4g} s. "
        "Drag the slider (or ▶) to move the robot; the dotted lines below mark the same "
        "time, dashed grey lines the knot crossings.</p>"
        f"{_summary_table(summary, names, units)}{_bundle_script()}{div}"
    )
    page = page_html(html.escape(f"{name}: pathfollow run report"), body)
    return write_text_atomic(f / REPORT_NAME, page)


def _scenario_path(scenario: Scenario) -> np.ndarray | None:
    """The scenario's desired path at 2000 parameter values (as the run figures draw it)."""
    from pathfollow.geometry.bspline import BSplinePath

    ps = scenario.path
    try:
        path = BSplinePath.from_control_points(
            ps.control_points, ps.degree, ps.domain, ps.knots, ps.height, weights=ps.weights
        )
    except (InputError, ValueError):
        return None
    a, b = path.domain
    return np.asarray(path.evaluate(np.linspace(a, b, 2000), embed=True), dtype=float)
