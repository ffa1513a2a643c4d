"""The run figures of the reference signals and the control errors.

:func:`plot_reference` draws ``d_d`` and ``z_ref`` (the paper's Fig. 6/13),
:func:`plot_errors` the errors ``e_d`` and ``e_z`` on a log scale and, over the first
second, a linear one (Fig. 7/14).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from pathfollow.viz.figure_common import (
    add_u_axis,
    component_colors,
    legend_cols,
    mark_times,
    marker_handles,
    mixed_units,
    robot_model,
    show_sparse_samples,
    span_text,
    unit_label,
    units_text,
)
from pathfollow.viz.style import load_trajectory, run_title

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["plot_errors", "plot_reference"]

# Below this |value| the log plots stop: double-precision noise, not a signal.
_LOG_FLOOR = 1e-16


def plot_reference(
    traj: Mapping[str, Any],
    *,
    model: MobileManipulator | None = None,
    knot_times: Sequence[float] = (),
    approach_duration: float | None = None,
    scenario_name: str = "",
) -> Figure:
    """Reference signals: desired offset ``d_d`` and reference velocities ``z_ref`` (Fig. 6/13).

    Three panels: ``d_d``, the platform's (wheels') entries of ``z_ref``, the arm joints'.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``t, path_param, d_des, z_ref``.
    model : MobileManipulator, optional
        The robot (sizes, names and units of ``z``); the reference robot by default.
    knot_times : sequence of float
        Drawn as dashed vertical lines.
    approach_duration : float, optional
        Length of the approach from ``t[0]``; its end is drawn as a dotted line.
    scenario_name : str
        Put in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = robot_model(model)
    lab = m.labels
    n_eta, n_z = int(m.n_eta), int(m.n_z)
    tr = load_trajectory(traj, sizes=(m.n_q, n_z))
    t, dd, zr = tr["t"], tr["d_des"], tr["z_ref"]
    colors = component_colors(max(n_z, 3))
    wheels, joints = list(range(n_eta)), list(range(n_eta, n_z))
    fig = Figure(figsize=(9.0, 8.5 if joints else 6.0), layout="constrained")
    axs = fig.subplots(3 if joints else 2, 1, sharex=True)
    ax_d, ax_w = axs[0], axs[1]
    for j in range(3):
        ax_d.plot(t, dd[:, j], color=colors[j], lw=1.3, label=f"$d_{{d,{j + 1}}}$")
    ax_d.set_ylabel("$d_d$ [m]")
    ax_d.set_title("(a) desired position with respect to the path, $d_d$", loc="left", fontsize=10)
    for j in wheels:
        ax_w.plot(
            t, zr[:, j], color=colors[j], lw=1.3, label=f"$z_{{ref,{j + 1}}} = {lab.z_tex[j]}$"
        )
    ax_w.set_ylabel(f"$z_{{ref,{span_text(1, n_eta)}}}$ [{units_text(lab.z_units[:n_eta])}]")
    ax_w.set_title(
        "(b) reference velocities $z_{ref}$ (kinematic law, eq. 26): wheels",
        loc="left",
        fontsize=10,
    )
    if joints:
        ax_j = axs[2]
        for j in joints:
            ax_j.plot(
                t,
                zr[:, j],
                color=colors[j],
                lw=1.3,
                label=f"$z_{{ref,{j + 1}}} = {lab.z_tex[j]}$ [{unit_label(lab.z_units[j])}]",
            )
        ax_j.set_ylabel(
            f"$z_{{ref,{span_text(n_eta + 1, n_z)}}}$ [{units_text(lab.z_units[n_eta:])}]"
        )
        ax_j.set_title("(c) reference velocities $z_{ref}$: arm joints", loc="left", fontsize=10)
    markers = marker_handles(t, knot_times, approach_duration)
    for ax in axs:
        mark_times(ax, t, knot_times, approach_duration)
        ax.grid(alpha=0.3)
        lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        ax.legend(
            handles=lines + (markers if ax is ax_d else []),
            fontsize=8,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            ncols=legend_cols(len(lines)),
        )
    add_u_axis(ax_d, t, tr["path_param"])
    axs[-1].set_xlabel("time $t$ [s]")
    if t.size > 1:
        axs[-1].set_xlim(t[0], t[-1])
    fig.suptitle(run_title(scenario_name, "reference signals"))
    show_sparse_samples(fig)
    return fig


def _log_abs(
    ax: Axes, t: np.ndarray, e: np.ndarray, labels: Sequence[str], colors: Sequence[str]
) -> None:
    """|e| on a log scale, clipped at the float64 noise floor so zeros do not vanish."""
    for j in range(e.shape[1]):
        ax.semilogy(
            t, np.maximum(np.abs(e[:, j]), _LOG_FLOOR), color=colors[j], lw=0.9, label=labels[j]
        )
    top = max(float(np.abs(e).max()), 10 * _LOG_FLOOR)
    ax.set_ylim(max(_LOG_FLOOR, float(np.maximum(np.abs(e), _LOG_FLOOR).min()) / 3), top * 3)
    ax.grid(alpha=0.3, which="major")


def plot_errors(
    traj: Mapping[str, Any],
    *,
    model: MobileManipulator | None = None,
    knot_times: Sequence[float] = (),
    approach_duration: float | None = None,
    zoom_s: float = 1.0,
    scenario_name: str = "",
) -> Figure:
    """Path-following errors ``e_d = d_d - d`` and velocity errors ``e_z = z - z_ref`` (Fig. 7/14).

    Left column: ``|e|`` on a log scale over the whole run (they span ~1 m down to ~1e-10);
    right column: the signed errors on a linear scale over the first ``zoom_s`` seconds.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``t, d, d_des, z, z_ref``.
    model : MobileManipulator, optional
        The robot (sizes, names and units of ``z``); the reference robot by default.
    knot_times : sequence of float
        Drawn as dashed vertical lines.
    approach_duration : float, optional
        End of the approach, drawn as a dotted line.
    zoom_s : float
        Length of the linear zoom from ``t[0]``.
    scenario_name : str
        Put in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = robot_model(model)
    lab = m.labels
    n_z = int(m.n_z)
    tr = load_trajectory(traj, sizes=(m.n_q, n_z))
    t = tr["t"]
    e_d = tr["d_des"] - tr["d"]
    e_z = tr["z"] - tr["z_ref"]
    zoom = t <= t[0] + zoom_s
    colors = component_colors(max(n_z, 3))
    lab_d = [f"$e_{{d,{j + 1}}}$" for j in range(3)]
    lab_z = [f"$e_{{z,{j + 1}}}$ (${lab.z_tex[j]}$)" for j in range(n_z)]
    # Up to a handful of entries the zoom's legend fits inside it; more go beside it.
    outside = n_z > 6

    fig = Figure(figsize=(12.5 if outside else 11.0, 7.5), layout="constrained")
    axs = fig.subplots(2, 2, gridspec_kw={"width_ratios": [2.2, 1.0]})
    rows = (
        (e_d, lab_d, "path-following errors $e_d = d_d - d$", "m", "m"),
        (
            e_z,
            lab_z,
            "velocity errors $e_z = z - z_{ref}$",
            mixed_units(lab.z_units, "e_z"),
            units_text(lab.z_units),
        ),
    )
    for row, (e, labels, name, unit, unit_short) in enumerate(rows):
        ax_log, ax_lin = axs[row]
        tag = "(a)" if row == 0 else "(b)"
        _log_abs(ax_log, t, e, labels, colors)
        mark_times(ax_log, t, knot_times, approach_duration)
        ax_log.set_ylabel(f"$|e|$ [{unit}]")
        ax_log.set_title(f"{tag} {name}, whole run (log scale)", loc="left", fontsize=10)
        if t.size > 1:
            ax_log.set_xlim(t[0], t[-1])
        for j in range(e.shape[1]):
            ax_lin.plot(t[zoom], e[zoom, j], color=colors[j], lw=1.1, label=labels[j])
        # Right-aligned: a scientific-notation offset text sits at the top left.
        ax_lin.set_title(f"first {zoom_s:g} s (linear)", loc="right", fontsize=10)
        ax_lin.set_ylabel(f"$e$ [{unit_short}]")
        ax_lin.grid(alpha=0.3)
        ax_lin.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        if outside and row == 1:
            ax_lin.legend(
                fontsize=8,
                loc="center left",
                bbox_to_anchor=(1.02, 0.5),
                ncols=legend_cols(e.shape[1]),
            )
        else:
            ax_lin.legend(fontsize=8, loc="best", ncols=1)
    axs[0, 0].legend(
        handles=[*axs[0, 0].get_lines()[:3], *marker_handles(t, knot_times, approach_duration)],
        fontsize=8,
        loc="upper right",
        ncols=2,
    )
    axs[1, 1].set_xlabel("time $t$ [s]")
    axs[1, 0].set_xlabel("time $t$ [s]")
    fig.suptitle(run_title(scenario_name, "control errors"))
    show_sparse_samples(fig)
    return fig
