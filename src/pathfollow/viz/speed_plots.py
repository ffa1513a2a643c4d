"""The run figure of the speed governor: speed factor, path parameter, demand ratios.

:func:`plot_speed` is written for a governed run only (``speed.png``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from pathfollow.sim.trajectory_analysis import (
    arrival_time,
    check_effort_limits,
    demand_ratios,
    nominal_path_param,
)
from pathfollow.viz.figure_common import (
    MARGIN_STYLE,
    OVER_LIMIT_SHADE,
    RATIO_LIMIT_STYLE,
    component_colors,
    mark_times,
    marker_handles,
    robot_model,
    show_sparse_samples,
)
from pathfollow.viz.style import load_trajectory, run_title

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["plot_speed"]

# Reference lines at s = 1 and, in the u panel, the nominal run.
_NOMINAL_STYLE: dict[str, Any] = {"color": "0.35", "ls": "--", "lw": 1.1}


def _ratio_panel(
    ax: Axes,
    t: np.ndarray,
    ratio: np.ndarray,
    margin: float | None,
    *,
    labels: Sequence[str],
    colors: Sequence[str],
    top_k: int = 3,
) -> list[int]:
    """The demand ratio ``max_i |u_i| / limit_i`` (a wide grey band) and that of the
    ``top_k`` inputs that come closest to their limits (their colours), with the margin
    and 1 as lines and the region above the limit shaded.

    Returns the indexes of the inputs drawn, closest first.
    """
    peak = ratio.max(axis=0) if ratio.size else np.zeros(ratio.shape[1])
    order = [int(j) for j in np.argsort(-peak, kind="stable")[:top_k] if peak[j] > 0]
    for j in order:
        ax.plot(t, ratio[:, j], color=colors[j], lw=1.0, label=labels[j])
    ax.plot(
        t,
        ratio.max(axis=1),
        color="k",
        lw=3.5,
        alpha=0.3,
        # A wide band beneath: the input that sets the maximum still shows its colour.
        zorder=1.5,
        label="max over inputs",
    )
    if margin is not None:
        ax.axhline(margin, label=f"governor margin {margin:.3g}", **MARGIN_STYLE)
    ax.axhline(1.0, label="limit", **RATIO_LIMIT_STYLE)
    ax.axhspan(1.0, 1e3, label="above: saturated", **OVER_LIMIT_SHADE)
    return order


def _ratio_ylim(ax: Axes, t: np.ndarray, ratio_max: np.ndarray, cap: float = 2.5) -> None:
    """0 to a little above the limit (or the peak demand, up to ``cap``, the rest noted)."""
    peak = float(np.max(ratio_max)) if ratio_max.size else 0.0
    ax.set_ylim(0.0, max(1.08, min(1.05 * peak, cap)))
    if peak > cap:
        i = int(np.argmax(ratio_max))
        ax.text(
            0.99,
            0.97,
            f"off scale: {peak:.3g} x the limit at t = {t[i]:.3g} s",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=7,
            color="0.25",
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.8", "alpha": 0.85},
        )


def plot_speed(
    traj: Mapping[str, Any],
    *,
    model: MobileManipulator | None = None,
    effort_limits: Sequence[float] | None = None,
    margin: float | None = None,
    nominal_rate: float | None = None,
    ramp: float = 0.0,
    scenario_name: str = "",
    knot_times: Sequence[float] = (),
    path_end: float | None = None,
) -> Figure:
    """The speed governor at work: speed factor, path parameter, closeness to the limits.

    Three panels over time: (a) the speed factor ``s``, its minimum marked; (b) the path
    parameter ``u`` against ``u_nom``, that of the same run without a governor
    (:func:`nominal_path_param`), both arrival times marked, and on the right axis the lag
    ``u_nom - u``; (c) the demand ratio ``max_i |u_i| / limit_i`` of the demanded inputs
    (``controls_demanded``), with the inputs that come closest to their limits, the
    governor's margin and the limit (1).

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``t, path_param, controls``, ``speed_factor`` (N) and
        ``controls_demanded`` (N, n_z) if present (else ``s = 1`` and ``controls``).
    model : MobileManipulator, optional
        The robot (sizes, names of ``u``); the reference robot by default.
    effort_limits : sequence of float, length n_z, optional
        One limit per input, ``inf`` for an unlimited one; without them panel (c) is empty.
    margin : float, optional
        The governor's margin (it keeps ``|u_i| <= margin limit_i``), drawn in (c).
    nominal_rate : float, optional
        The path speed ``udot`` after the soft start; without it ``u_nom`` is not drawn.
    ramp : float
        Length of the soft start (s), 0 for none.
    scenario_name : str
        Put in the title.
    knot_times : sequence of float
        When the run crossed the interior knots, drawn as dashed lines.
    path_end : float, optional
        The path's last parameter value; by default the largest ``u`` of the run (its end
        once the run arrived). ``u_nom`` stops there.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        When ``effort_limits`` has not one positive entry per input, or ``nominal_rate``
        or ``ramp`` are not positive and non-negative.
    """
    m = robot_model(model)
    lab = m.labels
    limits = None if effort_limits is None else check_effort_limits(effort_limits, m)
    if nominal_rate is not None and not (np.isfinite(nominal_rate) and nominal_rate > 0):
        raise ValueError(f"nominal_rate must be positive, got {nominal_rate!r}")
    if not (np.isfinite(ramp) and ramp >= 0):
        raise ValueError(f"ramp must be a non-negative time (s), got {ramp!r}")
    tr = load_trajectory(traj, sizes=(m.n_q, m.n_z))
    t, u = tr["t"], tr["path_param"]
    speed = np.asarray(tr.get("speed_factor", np.ones_like(t)), dtype=float)
    if speed.shape != t.shape:
        raise ValueError(f"trajectory 'speed_factor' has shape {speed.shape}, expected {t.shape}")
    end = float(np.max(u)) if path_end is None else float(path_end)
    colors = component_colors(max(int(m.n_z), 3))

    fig = Figure(figsize=(10.0, 9.0), layout="constrained")
    ax_s, ax_u, ax_r = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [1, 1.2, 1.2]})
    markers = marker_handles(t, knot_times, None)

    # (a) The speed factor; its axis starts a little below the minimum, not at 0, so that
    # a 15 % slow-down is not a thin sliver at the top.
    ax_s.plot(t, speed, color="tab:blue", lw=1.4, label="speed factor $s$")
    ax_s.axhline(1.0, label="nominal ($s = 1$)", **_NOMINAL_STYLE)
    i_min = int(np.argmin(speed))
    # A scatter, not a one-point line, which show_sparse_samples would restyle.
    min_mark = ax_s.scatter(
        [t[i_min]],
        [speed[i_min]],
        marker="v",
        color="tab:blue",
        s=36,
        zorder=3,
        label=f"min $s$ = {speed[i_min]:.3g} at t = {t[i_min]:.3g} s",
    )
    s_lo = float(speed.min())
    ax_s.set_ylim(max(0.0, s_lo - 0.15 * (1.0 - s_lo) - 0.02), 1.0 + 0.1 * (1.0 - s_lo) + 0.02)
    ax_s.set_ylabel("$s$")
    ax_s.set_title("(a) speed factor of the governor", loc="left", fontsize=10)

    # (b) u against the nominal one: the curves differ by a few percent, hence the lag on
    # the right axis, which shows where the governor lost time.
    ax_u.plot(t, u, color="tab:blue", lw=1.4, label="$u$ (governed)")
    t_arr = arrival_time(t, u, end)
    if t_arr is not None:
        ax_u.axvline(t_arr, color="tab:blue", ls=":", lw=1.2, label=f"arrival t = {t_arr:.4g} s")
    lag_ax = None
    if nominal_rate is not None:
        u_nom = nominal_path_param(t, nominal_rate, ramp, u0=float(u[0]), path_end=end)
        ax_u.plot(t, u_nom, label="$u_{nom}$ (no governor)", **_NOMINAL_STYLE)
        t_nom = arrival_time(t, u_nom, end)
        if t_nom is not None:
            ax_u.axvline(
                t_nom, color="0.35", ls=":", lw=1.2, label=f"nominal arrival t = {t_nom:.4g} s"
            )
        lag_ax = ax_u.twinx()
        lag_ax.fill_between(t, 0.0, u_nom - u, color="tab:orange", alpha=0.25, lw=0)
        lag_ax.plot(t, u_nom - u, color="tab:orange", lw=1.0, label="lag $u_{nom} - u$")
        lag_ax.set_ylabel("lag $u_{nom} - u$", color="tab:orange")
        lag_ax.tick_params(axis="y", colors="tab:orange")
        lag_top = float(np.max(u_nom - u)) if t.size else 0.0
        # The lag's axis leaves the top half to the legend and the upper half of u(t).
        lag_ax.set_ylim(0.0, 2.2 * max(lag_top, 1e-9))
    ax_u.set_ylabel("path parameter $u$")
    ax_u.set_title("(b) path parameter with and without the governor", loc="left", fontsize=10)
    handles = [ln for ln in ax_u.get_lines() if not ln.get_label().startswith("_")]
    if lag_ax is not None:
        handles += lag_ax.get_lines()
    ax_u.legend(handles=handles, fontsize=8, loc="upper left")

    # (c) How close the law's demand came to the limits.
    if limits is not None:
        ratio = demand_ratios(tr, limits)
        u_names = [f"$u_{{{j + 1}}} = {lab.u_tex[j]}$" for j in range(int(m.n_z))]
        _ratio_panel(ax_r, t, ratio, margin, labels=u_names, colors=colors)
        _ratio_ylim(ax_r, t, ratio.max(axis=1))
        ax_r.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    else:
        ax_r.text(
            0.5, 0.5, "no effort limits given", ha="center", va="center", transform=ax_r.transAxes
        )
    ax_r.set_ylabel(r"$|u_i| \,/\, u_{i,max}$")
    ax_r.set_title(
        "(c) demanded input relative to its limit (closest inputs)", loc="left", fontsize=10
    )

    for ax in (ax_s, ax_u, ax_r):
        mark_times(ax, t, knot_times, None)
        ax.grid(alpha=0.3)
    ax_s.legend(
        handles=[*ax_s.get_lines()[:2], min_mark, *markers],
        fontsize=8,
        loc="center left",
        bbox_to_anchor=(1.01, 0.5),
    )
    ax_r.set_xlabel("time $t$ [s]")
    if t.size > 1:
        ax_r.set_xlim(t[0], t[-1])
    fig.suptitle(run_title(scenario_name, "speed governor"))
    show_sparse_samples(fig)
    return fig
