"""What one closed-loop run writes: every run figure, the paper's Fig. 5-11 and 13-15.

:func:`write_run_figures` draws the figures of :data:`RUN_FIGURE_NAMES` (and, for a
governed run, :data:`GOVERNED_FIGURE_NAMES`) and saves each one atomically, so a reader
(or a re-run interrupted half way) never sees a truncated PNG. The figures themselves are
in :mod:`pathfollow.viz.path_plots` (path, frames, curvature and torsion),
:mod:`pathfollow.viz.error_plots` (reference signals, errors),
:mod:`pathfollow.viz.input_plots` (controls, controls at the knots) and
:mod:`pathfollow.viz.speed_plots` (the speed governor); each ``plot_*`` function takes a
trajectory mapping and returns a :class:`matplotlib.figure.Figure`.

Figures are built on :class:`~matplotlib.figure.Figure` directly, not through pyplot: no
global figure registry (nothing to close, nothing leaks across calls) and no GUI backend
is ever selected, whatever backend the caller's process uses.

Trajectory arrays (N samples)::

    t (N), q (N,n_q), z (N,n_z), controls (N,n_z), z_ref (N,n_z), d (N,3), d_des (N,3),
    path_param (N), p (N,3), r (N,3), S (N,3,3) (columns T, N, B), curvature (N),
    torsion (N) (for a Bishop frame: k1, k2).

A run with actuator limits also has ``controls_demanded`` (N,n_z), the law's torques
before the plant saturated them (``controls`` is what was delivered), and a governed run
``speed_factor`` (N), the governor's ``s`` in [0, 1];
:func:`pathfollow.viz.speed_plots.plot_speed` draws it.

The robot's sizes and the names and units of ``q``, ``z`` and ``u`` come from its model
(``model.labels``, see :class:`pathfollow.robot.description.RobotLabels`): one curve per
entry, panels grouped by kind (wheels and arm joints, torques and forces), whatever the
robot. Without a model the figures are those of the reference robot.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pathfollow.sim.trajectory_analysis import (
    check_effort_limits,
    governed_knot_times,
    is_governed,
)
from pathfollow.viz.error_plots import plot_errors, plot_reference
from pathfollow.viz.figure_common import robot_model, save_figure
from pathfollow.viz.input_plots import plot_controls, plot_controls_knots
from pathfollow.viz.path_plots import plot_curvature_torsion, plot_frames, plot_path_3d
from pathfollow.viz.robot_drawing import write_snapshot
from pathfollow.viz.speed_plots import plot_speed
from pathfollow.viz.style import DPI, load_trajectory

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["GOVERNED_FIGURE_NAMES", "RUN_FIGURE_NAMES", "write_run_figures"]

RUN_FIGURE_NAMES: tuple[str, ...] = (
    "path-3d.png",
    "frames.png",
    "curvature-torsion.png",
    "reference.png",
    "errors.png",
    "controls.png",
    "controls-knots.png",
)
#: Written after :data:`RUN_FIGURE_NAMES` only for a governed run (a ``speed_factor`` that
#: is not all 1): ``speed.png``, the speed factor, the path parameter against the nominal
#: one and how close the inputs came to their limits
#: (:func:`~pathfollow.viz.speed_plots.plot_speed`). A separate tuple because every run
#: writes :data:`RUN_FIGURE_NAMES`, in that order.
GOVERNED_FIGURE_NAMES: tuple[str, ...] = ("speed.png",)


def write_run_figures(
    traj: Mapping[str, Any],
    out_dir: str | os.PathLike[str],
    *,
    knot_times: Sequence[float],
    knot_params: Sequence[float] | None = None,
    approach_duration: float | None = None,
    scenario_name: str = "",
    frame: str = "frenet",
    path_xyz: np.ndarray | None = None,
    path_u: np.ndarray | None = None,
    model: MobileManipulator | None = None,
    snapshots: bool = True,
    dpi: float = DPI,
    effort_limits: Sequence[float] | None = None,
    governor_margin: float | None = None,
    nominal_rate: float | None = None,
    ramp: float = 0.0,
) -> list[Path]:
    """Write every figure of one run into ``out_dir``.

    A governed run (``speed_factor`` not all 1) also gets ``speed.png``
    (:data:`GOVERNED_FIGURE_NAMES`, :func:`~pathfollow.viz.speed_plots.plot_speed`), and
    its knots are marked where the run crossed them (``path_param`` reaching
    ``knot_params``, :func:`~pathfollow.sim.trajectory_analysis.governed_knot_times`), not
    at ``knot_times``: the governor delays the crossings.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        The arrays of ``trajectory.npz`` (see the module docstring). A partial run (shorter
        than the path) is fine.
    out_dir : path-like
        Created if missing.
    knot_times : sequence of float
        Times at which the path crosses an interior knot.
    knot_params : sequence of float, optional
        The knots' parameter values u.
    approach_duration : float, optional
        Length of the approach phase of ``d_d``.
    scenario_name : str
        Shown in every title.
    frame : str
        ``"frenet"``, ``"bishop"`` or ``"planar"``: names ``curvature``/``torsion``.
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The dense desired path; defaults to the run's frame origins ``r``.
    path_u : numpy.ndarray, shape (M,), optional
        Parameter values of ``path_xyz`` (knots beyond a partial run still get marked).
    model : MobileManipulator, optional
        The robot that ran: its sizes and the names and units of ``q``, ``z`` and ``u``
        label the figures, its frames and shapes draw ``robot-snapshots.png``. None means
        the reference robot.
    snapshots : bool
        Also write ``robot-snapshots.png`` (the robot at five instants).
    dpi : float
        Resolution of every PNG.
    effort_limits : sequence of float, length n_z, optional
        The actuators' limits (``inf`` for an unlimited input), drawn in ``controls.png``
        and ``speed.png``; None for a run without limits.
    governor_margin : float, optional
        The governor's margin (fraction of the limits it keeps to), for ``speed.png``.
    nominal_rate : float, optional
        The path speed ``udot`` after the soft start, for ``speed.png``'s ``u_nom``.
    ramp : float
        Length of the soft start (s), for ``u_nom``.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of :data:`RUN_FIGURE_NAMES`, then ``speed.png``
        for a governed run, then the snapshot.

    Raises
    ------
    ValueError
        When ``effort_limits`` has not one positive entry per input (checked before any
        file is written).
    """
    m = robot_model(model)
    limits = None if effort_limits is None else check_effort_limits(effort_limits, m)
    tr = load_trajectory(traj, sizes=(m.n_q, m.n_z))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    knots = list(knot_times)
    governed = is_governed(tr)
    if governed and knot_params is not None and len(knot_params) == len(knots):
        knots = governed_knot_times(tr["t"], tr["path_param"], knot_params, knots, nominal_rate)
    xyz = None if path_xyz is None else np.asarray(path_xyz, dtype=float)
    common = {"scenario_name": scenario_name}
    robot = {"model": m, **common}
    builders = {
        "path-3d.png": lambda: plot_path_3d(
            tr, path_xyz=xyz, knot_times=knots, knot_params=knot_params, path_u=path_u, **common
        ),
        "frames.png": lambda: plot_frames(tr, path_xyz=xyz, frame=frame, **common),
        "curvature-torsion.png": lambda: plot_curvature_torsion(
            tr, knot_times=knots, frame=frame, **common
        ),
        "reference.png": lambda: plot_reference(
            tr, knot_times=knots, approach_duration=approach_duration, **robot
        ),
        "errors.png": lambda: plot_errors(
            tr, knot_times=knots, approach_duration=approach_duration, **robot
        ),
        "controls.png": lambda: plot_controls(
            tr,
            knot_times=knots,
            approach_duration=approach_duration,
            effort_limits=limits,
            **robot,
        ),
        "controls-knots.png": lambda: plot_controls_knots(
            tr, knot_times=knots, knot_params=knot_params, **robot
        ),
    }
    if governed:
        builders["speed.png"] = lambda: plot_speed(
            tr,
            effort_limits=limits,
            margin=governor_margin,
            nominal_rate=nominal_rate,
            ramp=ramp,
            knot_times=knots,
            path_end=None if path_u is None else float(np.max(path_u)),
            **robot,
        )
    written = [save_figure(build(), out / name, dpi=dpi) for name, build in builders.items()]
    if snapshots:
        written.append(
            write_snapshot(
                tr,
                out / "robot-snapshots.png",
                model=m,
                path_xyz=xyz,
                scenario_name=scenario_name,
                frame=frame,
                dpi=dpi,
            )
        )
    return written
