"""The figure that sets a run with actuator limits and the speed governor against the same
run without them.

:func:`limits_comparison_figure` draws the speed factor, the path parameter and the
arrival times, how close the inputs come to their limits, and the path error. The
trajectories are mappings with the arrays of ``trajectory.npz`` (see
:mod:`pathfollow.viz.run_figures`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from pathfollow.sim.trajectory_analysis import (
    arrival_time,
    check_effort_limits,
    demand_ratios,
    speed_factor,
)
from pathfollow.viz.comparison_common import ENVELOPE_WINDOWS, path_error_envelopes
from pathfollow.viz.figure_common import (
    MARGIN_STYLE,
    OVER_LIMIT_SHADE,
    RATIO_LIMIT_STYLE,
    component_colors,
    save_figure,
)
from pathfollow.viz.style import DPI, load_trajectory, run_title

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["limits_comparison_figure"]

# The inputs drawn in the demand-ratio panel, closest to their limits first.
_TOP_INPUTS = 3
# The limited run and the unlimited one in limits_comparison_figure: colour, line style.
_LIMITED = ("tab:blue", "-")
_UNLIMITED = ("0.3", "--")


def _ratio_legend(
    ax: Axes, inputs: Sequence[int], labels: Sequence[str], colors: Sequence[str], names: Any
) -> None:
    handles: list[Any] = [Line2D([], [], color=colors[j], lw=1.5, label=labels[j]) for j in inputs]
    # Grey, and said to be line styles: the limit is the black solid line.
    handles += [
        Line2D([], [], color="0.55", ls=_LIMITED[1], lw=1.2, label=f"{names[0]} (line style)"),
        Line2D([], [], color="0.55", ls=_UNLIMITED[1], lw=1.2, label=f"{names[1]} (line style)"),
    ]
    handles += [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    handles.append(Patch(label="above: saturated", **OVER_LIMIT_SHADE))
    ax.legend(handles=handles, fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))


def limits_comparison_figure(
    limited: Mapping[str, Any],
    unlimited: Mapping[str, Any],
    *,
    model: MobileManipulator,
    effort_limits: Sequence[float],
    margin: float | None,
    out: str | os.PathLike[str],
    names: Sequence[str] = ("with limits + governor", "without limits"),
    scenario_name: str = "",
    path_end: float | None = None,
    dpi: float = DPI,
) -> Path:
    """A run with actuator limits and the speed governor against the same run without.

    Four panels over time: (a) the speed factor ``s`` of both (1 throughout without a
    governor); (b) the path parameter ``u`` of both, their arrival times marked, and on
    the right axis how far the limited run lags; (c) ``|u_i| / limit_i`` of the
    :data:`_TOP_INPUTS` inputs that come closest to their limits in either run (colour:
    the input, line style: the run; the limited run's demanded inputs, before the plant's
    saturation), with the governor's margin and the limit; (d) the path error
    ``|d - d_des|`` of both on a log scale.

    Parameters
    ----------
    limited, unlimited : Mapping[str, array_like]
        Trajectory arrays of the two runs (``t, path_param, controls, d, d_des``;
        ``speed_factor`` and ``controls_demanded`` where present).
    model : MobileManipulator
        The robot of both runs.
    effort_limits : sequence of float, length n_z
        The limited run's effort limits (``inf`` for an unlimited input); the unlimited
        run's inputs are measured against them too.
    margin : float or None
        The governor's margin, drawn in (c); None draws none.
    out : path-like
        The PNG to write.
    names : (str, str)
        Legend labels of ``limited`` and ``unlimited``.
    scenario_name : str
        Put in the title.
    path_end : float, optional
        The path's last parameter value, where the arrival times are taken; by default
        the smaller of the two runs' largest ``u`` (both runs' end once both arrived).
    dpi : float
        Resolution.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ValueError
        When ``effort_limits`` has not one positive entry per input, ``names`` is not two
        labels, or a trajectory lacks arrays or has the wrong shapes.
    """
    limits = check_effort_limits(effort_limits, model)
    if isinstance(names, str) or len(names) != 2:
        raise ValueError(f"names must be two labels (limited, unlimited), got {names!r}")
    sizes = (int(model.n_q), int(model.n_z))
    runs = {}
    for key, traj in (("limited", limited), ("unlimited", unlimited)):
        try:
            runs[key] = load_trajectory(traj, sizes=sizes)
        except ValueError as exc:
            raise ValueError(f"{key}: {exc}") from exc
    a, b = runs["limited"], runs["unlimited"]
    styles = {"limited": _LIMITED, "unlimited": _UNLIMITED}
    labels = dict(zip(("limited", "unlimited"), map(str, names), strict=True))
    lab = model.labels
    colors = component_colors(max(int(model.n_z), 3))
    # The smaller end: the solver may overshoot the path's end by a hair in one run only.
    end = (
        min(float(np.max(a["path_param"])), float(np.max(b["path_param"])))
        if path_end is None
        else float(path_end)
    )

    fig = Figure(figsize=(10.5, 11.5), layout="constrained")
    ax_s, ax_u, ax_r, ax_e = fig.subplots(
        4, 1, sharex=True, gridspec_kw={"height_ratios": [0.9, 1.1, 1.2, 1.0]}
    )

    # (a) speed factors.
    for key, tr in runs.items():
        color, ls = styles[key]
        ax_s.plot(tr["t"], speed_factor(tr), color=color, ls=ls, lw=1.4, label=labels[key])
    s_lo = float(min(speed_factor(a).min(), speed_factor(b).min()))
    ax_s.set_ylim(max(0.0, s_lo - 0.15 * (1.0 - s_lo) - 0.02), 1.0 + 0.1 * (1.0 - s_lo) + 0.02)
    ax_s.set_ylabel("$s$")
    ax_s.set_title("(a) speed factor $s$", loc="left", fontsize=10)
    ax_s.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))

    # (b) path parameters: nearly the same line, hence the lag on the right axis.
    for key, tr in runs.items():
        color, ls = styles[key]
        ax_u.plot(tr["t"], tr["path_param"], color=color, ls=ls, lw=1.4, label=labels[key])
        t_arr = arrival_time(tr["t"], tr["path_param"], end)
        if t_arr is not None:
            ax_u.axvline(
                t_arr, color=color, ls=":", lw=1.3, label=f"{labels[key]}: arrival {t_arr:.4g} s"
            )
    lag = np.interp(a["t"], b["t"], b["path_param"]) - a["path_param"]
    lag_ax = ax_u.twinx()
    lag_ax.fill_between(a["t"], 0.0, lag, color="tab:orange", alpha=0.25, lw=0)
    lag_ax.plot(a["t"], lag, color="tab:orange", lw=1.0, label="lag of the limited run")
    lag_ax.set_ylabel("lag in $u$", color="tab:orange")
    lag_ax.tick_params(axis="y", colors="tab:orange")
    lag_top = float(np.max(np.abs(lag))) if lag.size else 0.0
    # Room above for the legend; a lag that changes sign keeps its negative part.
    lag_ax.set_ylim(min(0.0, float(np.min(lag)) * 1.1), 2.2 * max(lag_top, 1e-9))
    ax_u.set_ylabel("path parameter $u$")
    ax_u.set_title("(b) path parameter, arrival times marked", loc="left", fontsize=10)
    ax_u.legend(handles=[*ax_u.get_lines(), *lag_ax.get_lines()], fontsize=8, loc="upper left")

    # (c) closeness to the limits, of the inputs that come closest in either run.
    ratios = {key: demand_ratios(tr, limits) for key, tr in runs.items()}
    peak = np.maximum(ratios["limited"].max(axis=0), ratios["unlimited"].max(axis=0))
    inputs = [int(j) for j in np.argsort(-peak, kind="stable")[:_TOP_INPUTS] if peak[j] > 0]
    for key, tr in runs.items():
        for j in inputs:
            ax_r.plot(tr["t"], ratios[key][:, j], color=colors[j], ls=styles[key][1], lw=1.1)
    if margin is not None:
        ax_r.axhline(margin, label=f"governor margin {margin:.3g}", **MARGIN_STYLE)
    ax_r.axhline(1.0, label="limit", **RATIO_LIMIT_STYLE)
    ax_r.axhspan(1.0, 1e3, **OVER_LIMIT_SHADE)
    top = float(peak.max()) if peak.size else 1.0
    ax_r.set_ylim(0.0, max(1.08, 1.06 * top))
    u_labels = [f"$u_{{{j + 1}}} = {lab.u_tex[j]}$" for j in range(int(model.n_z))]
    _ratio_legend(ax_r, inputs, u_labels, colors, names)
    ax_r.set_ylabel(r"$|u_i| \,/\, u_{i,max}$")
    ax_r.set_title(
        "(c) inputs closest to their limits (demanded, relative to the limit)",
        loc="left",
        fontsize=10,
    )

    # (d) path errors: near the solver's tolerance they flicker by decades from sample to
    # sample, so each run is drawn as its envelope (maximum over short windows).
    t_lo = min(float(a["t"][0]), float(b["t"][0]))
    t_hi = max(float(a["t"][-1]), float(b["t"][-1]))
    path_error_envelopes(ax_e, runs, styles, labels, (t_hi - t_lo) / ENVELOPE_WINDOWS, "d")
    ax_e.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax_e.set_xlabel("time $t$ [s]")

    for ax in (ax_s, ax_u, ax_r, ax_e):
        ax.grid(alpha=0.3)
    if t_hi > t_lo:
        ax_e.set_xlim(t_lo, t_hi)
    fig.suptitle(run_title(scenario_name, "actuator limits and speed governor compared"))
    return save_figure(fig, out, dpi=dpi)
