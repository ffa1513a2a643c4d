"""Interactive, self-contained HTML reports of a run folder and of a sweep folder.

``report.html`` opens in any browser with no network: the plotly bundle is inlined once
and every number the page shows is embedded in it.

* A run (:func:`write_run_report`): the desired and the performed end-effector path in 3D
  with the robot (line segments of :class:`~pathfollow.viz.robot_drawing.RobotDrawer`)
  at the time of a slider, and below it, in the same figure so that the one slider drives
  everything, the paper's plots: the path error ``|d - d_d|`` (log), the inputs (one
  panel per unit) and, for a governed run, the speed factor, each with a time marker that
  moves with the robot.
* A sweep (:func:`write_sweep_report`): parallel coordinates of the swept keys and the
  main metrics coloured by status, a scatter of any swept key against any metric, and a
  table of every variant; a click on a point or a row shows that variant's numbers and,
  when its ``trajectories/<variant>.npz`` was saved, its path error and inputs.

Needs the ``report`` extra (``pip install 'pathfollow[report]'``: plotly).

The run's page is :mod:`~pathfollow.viz.html_report.run_page` (its figure
:mod:`~pathfollow.viz.html_report.run_figure`, the robot's 3D traces
:mod:`~pathfollow.viz.html_report.scene`), the sweep's
:mod:`~pathfollow.viz.html_report.sweep_page` (its figures
:mod:`~pathfollow.viz.html_report.sweep_figures`); what they share is
:mod:`~pathfollow.viz.html_report.common`. The page template and the sweep page's script
are package data (``assets/page.html``, ``assets/sweep.js``).
"""

from __future__ import annotations

from pathfollow.viz.html_report.common import REPORT_NAME, folder_kind, report_available
from pathfollow.viz.html_report.dispatch import write_report
from pathfollow.viz.html_report.run_page import write_run_report
from pathfollow.viz.html_report.sweep_page import write_sweep_report

__all__ = [
    "REPORT_NAME",
    "folder_kind",
    "report_available",
    "write_report",
    "write_run_report",
    "write_sweep_report",
]
