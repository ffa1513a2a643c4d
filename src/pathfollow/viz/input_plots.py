"""The run figures of the inputs: the controls over the run, and zoomed at the knots.

:func:`plot_controls` (the paper's Fig. 9a/15) draws one panel per unit of the inputs,
with the effort limits and, where the plant saturated them, the demanded torques;
:func:`plot_controls_knots` (Fig. 9b) zooms on the knots where the controls jump most.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from pathfollow.sim.trajectory_analysis import (
    check_effort_limits,
    demanded_controls,
    largest_jumps,
    robust_range,
)
from pathfollow.viz.figure_common import (
    KNOT_STYLE,
    LEGEND_ROWS,
    clip_note,
    component_colors,
    input_groups,
    input_kind,
    legend_cols,
    mark_times,
    marker_handles,
    robot_model,
    show_sparse_samples,
    unit_label,
)
from pathfollow.viz.style import load_trajectory, run_title

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["MAX_KNOT_ZOOMS", "plot_controls", "plot_controls_knots"]

#: Knots plot_controls_knots zooms on at most.
MAX_KNOT_ZOOMS = 12
# Effort limits in the input's own colour (the legend shows one neutral "limit" entry), and
# the demanded torque where the plant clipped it: thin and dotted, under the delivered one.
# Long dashes, heavier than the knots' short grey ones, so the two never read alike.
_LIMIT_STYLE: dict[str, Any] = {"ls": (0, (7, 3)), "lw": 1.3, "alpha": 0.9, "zorder": 1}
_DEMANDED_STYLE: dict[str, Any] = {"ls": ":", "lw": 0.8, "zorder": 1}
# Demanded and delivered differ by more than this (relative to the limit): saturated.
_SATURATION_TOL = 1e-9


def _draw_limits(
    ax: Axes,
    t: np.ndarray,
    cols: Sequence[int],
    limits: np.ndarray | None,
    demanded: Mapping[int, np.ndarray],
    colors: Sequence[str],
) -> list[Line2D]:
    """The ``±limit`` lines of the inputs ``cols`` and their saturated demands, in their
    colours; returns the legend entries (one "limit", one "demanded") for what was drawn.

    The lines are labelled ``_limit <j>`` / ``_demanded <j>`` (hidden from legends) so that
    a reader of the figure can find them.
    """
    if limits is None:
        return []
    handles = []
    limited = [j for j in cols if np.isfinite(limits[j])]
    if limited:
        handles.append(Line2D([], [], color="0.3", label="limit", **_LIMIT_STYLE))
    for value in sorted({float(limits[j]) for j in limited}):
        same = [j for j in limited if limits[j] == value]
        # Inputs with equal limits share the line: their dashes take turns (each colour
        # shows, none hides the others), and the line is named at its right end.
        on, off = _LIMIT_STYLE["ls"][1]
        period = (on + off) * len(same)
        for k, j in enumerate(same):
            dashes = (k * (on + off), (on, period - on))
            for sign in (1.0, -1.0):
                ax.axhline(
                    sign * value,
                    color=colors[j],
                    label=f"_limit {j}",
                    **{**_LIMIT_STYLE, "ls": dashes},
                )
    shown = [j for j in cols if j in demanded]
    for j in shown:
        ax.plot(t, demanded[j], color=colors[j], label=f"_demanded {j}", **_DEMANDED_STYLE)
    if shown:
        handles.append(Line2D([], [], color="0.3", label="demanded (saturated)", **_DEMANDED_STYLE))
    return handles


def _label_limits(
    ax: Axes, cols: Sequence[int], limits: np.ndarray | None, colors: Sequence[str]
) -> None:
    """Name the inputs of each ``+limit`` line at its right end (once the y-range is set).

    Limits closer than a text line (4 % of the y-range) share one label, bottom to top:
    ``"limits of u_8 (3); u_1, u_2 (6)"``, so that labels never overprint each other.
    """
    if limits is None:
        return
    limited = [j for j in cols if np.isfinite(limits[j])]
    values = sorted({float(limits[j]) for j in limited})
    lo, hi = ax.get_ylim()
    clusters: list[list[float]] = []
    for v in values:
        if clusters and v - clusters[-1][-1] < 0.04 * (hi - lo):
            clusters[-1].append(v)
        else:
            clusters.append([v])
    for cluster in clusters:
        parts = []
        for v in cluster:
            names = ", ".join(f"$u_{{{j + 1}}}$" for j in limited if limits[j] == v)
            parts.append(names if len(cluster) == 1 else f"{names} ({v:.3g})")
        same = [j for j in limited if limits[j] in cluster]
        ax.text(
            0.995,
            cluster[-1],
            ("limit of " if len(cluster) == 1 else "limits of ") + "; ".join(parts),
            transform=ax.get_yaxis_transform(),
            ha="right",
            va="bottom",
            fontsize=7,
            color=colors[same[0]] if len(same) == 1 else "0.25",
        )


def _with_limits(
    lim: tuple[float, float] | None, y: np.ndarray, limits: np.ndarray
) -> tuple[float, float] | None:
    """y-limits that hold the finite ``±limits`` with a small margin, and the data ``y``
    (or only its part ``lim`` kept, when that cut an initial transient); None without any
    finite limit (autoscale, as without limits)."""
    finite = limits[np.isfinite(limits)]
    if finite.size == 0:
        return lim
    top = float(finite.max())
    lo, hi = lim if lim is not None else (float(np.min(y)), float(np.max(y)))
    lo, hi = min(lo, -top), max(hi, top)
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad


def plot_controls(
    traj: Mapping[str, Any],
    *,
    model: MobileManipulator | None = None,
    knot_times: Sequence[float] = (),
    approach_duration: float | None = None,
    skip_s: float = 1.0,
    scenario_name: str = "",
    effort_limits: Sequence[float] | None = None,
) -> Figure:
    """Control signals (eq. 27): torques in one panel, forces (prismatic joints) in another
    (Fig. 9a/15).

    One panel per unit of the inputs (a robot without prismatic joints has one). When the
    initial transient is several times larger than anything after ``skip_s``, the y-limits
    follow the rest of the run (so knot spikes stay readable) and the clipped peak is
    written in the panel.

    With ``effort_limits``, each limited input's ``±limit`` is a dashed line in its colour
    (the y-range always includes them) and, where the plant saturated the law's torque
    (``controls_demanded`` differs from ``controls``), the demanded one is drawn thin and
    dotted in the same colour. Without them the figure is the one of a run without limits.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``t, controls`` and, with limits, ``controls_demanded``
        (N, n_z) if present.
    model : MobileManipulator, optional
        The robot (sizes, names and units of ``u``); the reference robot by default.
    knot_times : sequence of float
        Drawn as dashed vertical lines.
    approach_duration : float, optional
        End of the approach, drawn as a dotted line.
    skip_s : float
        Length of the initial transient ignored when scaling.
    scenario_name : str
        Put in the title.
    effort_limits : sequence of float, length n_z, optional
        One limit per input (N m or N), ``inf`` for an unlimited one.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        When ``effort_limits`` has not one positive entry per input.
    """
    m = robot_model(model)
    lab = m.labels
    limits = None if effort_limits is None else check_effort_limits(effort_limits, m)
    tr = load_trajectory(traj, sizes=(m.n_q, m.n_z))
    t, u = tr["t"], tr["controls"]
    # Only saturated inputs get their demand drawn: elsewhere it is the delivered curve.
    shown_demand: dict[int, np.ndarray] = {}
    if limits is not None:
        dem = demanded_controls(tr)
        scale = np.where(np.isfinite(limits), limits, 1.0)
        for j in range(int(m.n_z)):
            if np.any(np.abs(dem[:, j] - u[:, j]) > _SATURATION_TOL * scale[j]):
                shown_demand[j] = dem[:, j]
    colors = component_colors(max(int(m.n_z), 3))
    groups = input_groups(lab.u_units)
    ratios = [1.4] + [1.0] * (len(groups) - 1)
    fig = Figure(figsize=(10.0, 4.0 + 3.0 * (len(groups) - 1)), layout="constrained")
    axs = np.atleast_1d(
        fig.subplots(len(groups), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    )
    markers = marker_handles(t, knot_times, approach_duration)
    for k, (ax, (unit, cols)) in enumerate(zip(axs, groups, strict=True)):
        for j in cols:
            ax.plot(t, u[:, j], color=colors[j], lw=1.0, label=f"$u_{{{j + 1}}} = {lab.u_tex[j]}$")
        title, ylabel = input_kind(unit, len(cols))
        ax.set_ylabel(ylabel)
        ax.set_title(f"({chr(ord('a') + k)}) {title}", loc="left", fontsize=10)
        mark_times(ax, t, knot_times, approach_duration)
        ax.grid(alpha=0.3)
        extra = _draw_limits(ax, t, cols, limits, shown_demand, colors)
        scaled = u[:, cols]
        demanded_cols = [shown_demand[j] for j in cols if j in shown_demand]
        if demanded_cols:
            scaled = np.column_stack([scaled, *demanded_cols])
        lim = robust_range(t, scaled, t[0] + skip_s, margin=0.08)
        if limits is not None:
            lim = _with_limits(lim, scaled, limits[cols])
        if lim is not None:
            ax.set_ylim(*lim)
            clip_note(ax, t, u[:, cols], [lab.u_tex[j] for j in cols], unit_label(unit))
        _label_limits(ax, cols, limits, colors)
        lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        ax.legend(
            handles=lines + extra + markers,
            fontsize=8,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            ncols=legend_cols(len(lines)),
        )
    axs[-1].set_xlabel("time $t$ [s]")
    if t.size > 1:
        axs[-1].set_xlim(t[0], t[-1])
    fig.suptitle(run_title(scenario_name, "control signals $u$"))
    show_sparse_samples(fig)
    return fig


def plot_controls_knots(
    traj: Mapping[str, Any],
    *,
    model: MobileManipulator | None = None,
    knot_times: Sequence[float] = (),
    knot_params: Sequence[float] | None = None,
    window_s: float = 0.3,
    max_cols: int = 4,
    scenario_name: str = "",
) -> Figure:
    """Zooms of every control around each knot, so a jump there is visible (Fig. 9b).

    One column per knot (wrapping after ``max_cols``), each with the torques above and the
    forces of the prismatic joints below (one panel per unit of the inputs), over
    ``t_k ± window_s`` clipped to the run.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``t, controls``.
    model : MobileManipulator, optional
        The robot (sizes, names and units of ``u``); the reference robot by default.
    knot_times : sequence of float
        Knot crossing times; a knot outside the run gets an empty, labelled cell.
    knot_params : sequence of float, optional
        The knots' u values, shown in the cell titles.
    window_s : float
        Half-width of each zoom.
    max_cols : int
        Cells per row.
    scenario_name : str
        Put in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = robot_model(model)
    lab = m.labels
    tr = load_trajectory(traj, sizes=(m.n_q, m.n_z))
    t, u = tr["t"], tr["controls"]
    colors = component_colors(max(int(m.n_z), 3))
    groups = input_groups(lab.u_units)
    all_knots = [float(k) for k in knot_times]
    # A path fitted to waypoints has dozens of knots: zoom on those the controls jump most at.
    chosen = largest_jumps(t, u, all_knots, MAX_KNOT_ZOOMS)
    knots = [all_knots[i] for i in chosen]
    if knot_params is not None:
        knot_params = [knot_params[i] for i in chosen if i < len(knot_params)]
    n = max(len(knots), 1)
    ncols = min(n, max_cols)
    nrows = -(-n // ncols)
    cell_h = 4.2 if len(groups) > 1 else 3.0
    fig = Figure(figsize=(3.1 * ncols + 1.6, cell_h * nrows + 0.6), layout="constrained")
    if not knots:
        fig.set_size_inches(6.0, 2.5)
        ax = fig.add_subplot()
        ax.text(0.5, 0.5, "the path has no interior knots", ha="center", va="center")
        ax.set_axis_off()
        fig.suptitle(run_title(scenario_name, "controls at the knots"))
        return fig
    grid = fig.add_gridspec(nrows, ncols)
    ratios = [1.4] + [1.0] * (len(groups) - 1)
    for k, tk in enumerate(knots):
        cell = grid[k // ncols, k % ncols].subgridspec(
            len(groups), 1, height_ratios=ratios, hspace=0.0
        )
        axs = [fig.add_subplot(cell[0])]
        axs += [fig.add_subplot(cell[i], sharex=axs[0]) for i in range(1, len(groups))]
        u_txt = (
            f", u = {knot_params[k]:g}" if knot_params is not None and k < len(knot_params) else ""
        )
        axs[0].set_title(f"knot {chosen[k] + 1}: t = {tk:.3g} s{u_txt}", fontsize=9)
        lo, hi = tk - window_s, tk + window_s
        sel = (t >= lo) & (t <= hi)
        for ax in axs:
            ax.axvline(tk, **KNOT_STYLE)
            # Shade the part of the window the run does not cover (a knot near its edge).
            if t[0] > lo:
                ax.axvspan(lo, min(t[0], hi), color="0.9", lw=0, zorder=-1)
            if t[-1] < hi:
                ax.axvspan(max(t[-1], lo), hi, color="0.9", lw=0, zorder=-1)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        axs[0].set_xlim(lo, hi)
        if not sel.any():
            for ax in axs:
                ax.text(
                    0.5,
                    0.5,
                    "outside the run",
                    ha="center",
                    va="center",
                    transform=ax.transAxes,
                    color="0.4",
                )
                ax.set_yticks([])
        else:
            for ax, (_, cols) in zip(axs, groups, strict=True):
                for j in cols:
                    ax.plot(t[sel], u[sel, j], color=colors[j], lw=1.1)
                # Absolute values read better than an offset when comparing two sides.
                ax.yaxis.get_major_formatter().set_useOffset(False)
        for ax in axs[:-1]:
            ax.tick_params(labelbottom=False)
        axs[-1].set_xlabel("t [s]", fontsize=8)
        if k % ncols == 0:
            for ax, (unit, cols) in zip(axs, groups, strict=True):
                ax.set_ylabel(input_kind(unit, len(cols))[1], fontsize=8)
    handles = [
        Line2D([], [], color=colors[j], lw=1.5, label=f"$u_{{{j + 1}}} = {lab.u_tex[j]}$")
        for j in range(int(m.n_z))
    ] + [Line2D([], [], label="knot", **KNOT_STYLE)]
    fig.legend(
        handles=handles,
        loc="outside right center",
        fontsize=8,
        ncols=-(-len(handles) // (2 * LEGEND_ROWS)),
    )
    some = (
        f", the {len(knots)} of {len(all_knots)} with the largest jumps"
        if len(knots) < len(all_knots)
        else ""
    )
    fig.suptitle(run_title(scenario_name, f"controls around the knots (±{window_s:g} s){some}"))
    show_sparse_samples(fig)
    return fig
