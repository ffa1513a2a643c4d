"""Where ``pathfollow paper`` puts things: its cases and the folders beside report.md."""

from __future__ import annotations

#: The paper's two cases, each in a folder of its name.
PAPER_CASES: tuple[str, ...] = ("paper-k3", "paper-k4")
#: Fig. 3, beside report.md.
ORDERS_FIGURE = "fig3-bspline-orders.png"
#: The knot-spike study's folder, beside report.md.
KNOT_SPIKE_FOLDER = "knot-spikes"
#: The robustness study's folder, beside report.md.
ROBUSTNESS_FOLDER = "robustness"
#: The torque study's folder (redundancy, soft start, limits), beside report.md.
TORQUE_FOLDER = "torques"
