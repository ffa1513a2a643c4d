"""Figures of one closed-loop run: the equivalents of the paper's Fig. 5-11 and 13-15.

Every ``plot_*`` function takes a trajectory mapping with the arrays of docs/results.md's
``trajectory.npz`` and returns a :class:`matplotlib.figure.Figure`; :func:`write_run_figures`
draws them all and saves each one atomically, so a reader (or a re-run interrupted half
way) never sees a truncated PNG.

Figures are built on :class:`~matplotlib.figure.Figure` directly, not through pyplot: no
global figure registry (nothing to close, nothing leaks across calls) and no GUI backend
is ever selected, whatever backend the caller's process uses.

Trajectory arrays (N samples)::

    t (N), q (N,n_q), z (N,n_z), controls (N,n_z), z_ref (N,n_z), d (N,3), d_des (N,3),
    path_param (N), p (N,3), r (N,3), S (N,3,3) (columns T, N, B), curvature (N),
    torsion (N) (for a Bishop frame: k1, k2).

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
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from pathfollow.viz import style
from pathfollow.viz.robot_drawing import default_model, write_snapshot
from pathfollow.viz.style import (
    DPI,
    FRAME_COLORS,
    label_3d,
    load_trajectory,
    run_title,
    set_3d_box,
)

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = [
    "RUN_FIGURE_NAMES",
    "component_colors",
    "load_trajectory",
    "plot_controls",
    "plot_controls_knots",
    "plot_curvature_torsion",
    "plot_errors",
    "plot_frames",
    "plot_path_3d",
    "plot_reference",
    "save_figure",
    "write_run_figures",
]

RUN_FIGURE_NAMES: tuple[str, ...] = (
    "path-3d.png",
    "frames.png",
    "curvature-torsion.png",
    "reference.png",
    "errors.png",
    "controls.png",
    "controls-knots.png",
)

# Panels of the inputs by unit: title and axis label (other units get their own panel).
_INPUT_KINDS: dict[str, tuple[str, str]] = {
    "N m": ("wheels and revolute joints", "torque"),
    "N": ("prismatic joint", "force"),
}
# Legend entries per column before a legend gets another column.
_LEGEND_ROWS = 8
_KNOT_STYLE: dict[str, Any] = {"color": "0.45", "ls": "--", "lw": 0.8, "zorder": 0}
_APPROACH_STYLE: dict[str, Any] = {"color": "k", "ls": ":", "lw": 1.0, "zorder": 0}
# Below this |value| the log plots stop: double-precision noise, not a signal.
_LOG_FLOOR = 1e-16


# ------------------------------------------------------------------------- labels


def _frame_display(frame: str) -> str:
    return {"frenet": "Frenet", "bishop": "Bishop", "planar": "planar"}.get(frame.lower(), frame)


def frame_rate_labels(frame: str) -> tuple[str, str, str, str]:
    """Names of the two rates a frame stores in ``curvature``/``torsion``.

    Parameters
    ----------
    frame : str
        ``"frenet"``, ``"bishop"`` or ``"planar"`` (anything else is labelled generically).

    Returns
    -------
    tuple of str
        (first rate's title, its symbol, second rate's title, its symbol), symbols in
        mathtext.
    """
    f = frame.lower()
    if f == "bishop":
        return ("Bishop rate $k_1$", "$k_1$", "Bishop rate $k_2$", "$k_2$")
    if f == "planar":
        return ("Signed curvature", r"$\kappa$", "Torsion (zero in the plane)", r"$\tau$")
    return ("Curvature", r"$\kappa$", "Torsion", r"$\tau$")


def component_colors(n: int) -> tuple[str, ...]:
    """One colour per component index, the same in every figure of a run.

    Matplotlib's ten-colour cycle (``C0``-``C9``, the reference robot's five are the first
    five), or tab20's twenty for a robot with more entries in ``z``.
    """
    if n <= 10:
        return tuple(f"C{j}" for j in range(n))
    cmap = colormaps["tab20"]
    return tuple(to_hex(cmap(j % 20)) for j in range(n))


def _unit(unit: str) -> str:
    """A unit as figures write it: ``"N m"`` -> ``"N·m"``."""
    return unit.replace(" ", "·")


def _units_text(units: Sequence[str]) -> str:
    """The distinct units of some entries, in order: ``"rad/s; m/s"``."""
    return "; ".join(dict.fromkeys(_unit(u) for u in units))


def _span(first: int, last: int) -> str:
    """Subscript of the entries ``first..last`` (1-based): ``"3..5"`` or ``"3"``."""
    return f"{first}..{last}" if last > first else f"{first}"


def _mixed_units(units: Sequence[str], symbol: str) -> str:
    """``"rad/s; m/s for $e_{z,4}$"``: the most common unit, then which entries differ.

    ``symbol`` is the entries' mathtext name, indexed as ``symbol_{<symbol's index>,j}``:
    ``"e_z"`` gives ``$e_{z,4}$``.
    """
    name, sub = symbol.split("_", 1)
    shown = [_unit(u) for u in units]
    distinct = list(dict.fromkeys(shown))
    main = max(distinct, key=shown.count)
    parts = [main]
    for other in distinct:
        if other != main:
            which = ", ".join(
                f"${name}_{{{sub},{j + 1}}}$" for j, u in enumerate(shown) if u == other
            )
            parts.append(f"{other} for {which}")
    return "; ".join(parts)


def _legend_cols(n: int) -> int:
    return -(-n // _LEGEND_ROWS)


def _input_groups(units: Sequence[str]) -> list[tuple[str, list[int]]]:
    """The inputs' indexes grouped by unit: torques first, then forces, then the rest."""
    order = [u for u in _INPUT_KINDS if u in units] + [
        u for u in dict.fromkeys(units) if u not in _INPUT_KINDS
    ]
    return [(u, [j for j, v in enumerate(units) if v == u]) for u in order]


def _input_kind(unit: str, count: int) -> tuple[str, str]:
    """Panel title and axis label of the inputs in ``unit`` (``count`` of them)."""
    title, axis = _INPUT_KINDS.get(unit, (f"inputs in {_unit(unit)}", "input"))
    if unit == "N" and count > 1:
        title += "s"
    return title, f"{axis} [{_unit(unit)}]"


def _model(model: MobileManipulator | None) -> MobileManipulator:
    return model if model is not None else default_model()


# ------------------------------------------------------------------------ helpers


def _knots_in_run(knot_times: Sequence[float], t: np.ndarray) -> list[float]:
    return [float(tk) for tk in knot_times if t[0] <= tk <= t[-1]]


def _mark_times(
    ax: Axes,
    t: np.ndarray,
    knot_times: Sequence[float],
    approach_duration: float | None,
) -> None:
    """Knots as dashed lines, the end of the approach as a dotted one (inside the run)."""
    for tk in _knots_in_run(knot_times, t):
        ax.axvline(tk, **_KNOT_STYLE)
    if approach_duration is not None and t[0] < t[0] + approach_duration <= t[-1]:
        ax.axvline(t[0] + approach_duration, **_APPROACH_STYLE)


def _marker_handles(
    t: np.ndarray, knot_times: Sequence[float], approach_duration: float | None
) -> list[Line2D]:
    """Legend entries for the vertical markers :func:`_mark_times` actually drew."""
    handles = []
    if _knots_in_run(knot_times, t):
        handles.append(Line2D([], [], label="knot", **_KNOT_STYLE))
    if approach_duration is not None and t[0] < t[0] + approach_duration <= t[-1]:
        handles.append(Line2D([], [], label="end of approach", **_APPROACH_STYLE))
    return handles


def _show_sparse_samples(fig: Figure, max_points: int = 40) -> None:
    """Put markers on data lines with few samples: a one- or two-sample partial run
    would otherwise draw nothing visible."""
    for ax in fig.axes:
        for line in ax.get_lines():
            n = len(line.get_xdata())
            # Reference lines (axvline) use a blended transform, not the data transform.
            if 0 < n <= max_points and line.get_transform() == ax.transData:
                line.set_marker(".")


def _interp_linear_ext(x: Any, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp`` continued linearly past the ends (secondary axes ask beyond the data)."""
    x = np.asarray(x, dtype=float)
    y = np.interp(x, xp, fp)
    lo_slope = (fp[1] - fp[0]) / (xp[1] - xp[0])
    hi_slope = (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    y = np.where(x < xp[0], fp[0] + (x - xp[0]) * lo_slope, y)
    return np.where(x > xp[-1], fp[-1] + (x - xp[-1]) * hi_slope, y)


def _add_u_axis(ax: Axes, t: np.ndarray, u: np.ndarray) -> None:
    """A top axis reading the path parameter u, where u(t) is strictly increasing."""
    if t.size < 2 or not (np.all(np.diff(u) > 0) and np.all(np.diff(t) > 0)):
        return
    sec = ax.secondary_xaxis(
        "top",
        functions=(
            lambda x: _interp_linear_ext(x, t, u),
            lambda x: _interp_linear_ext(x, u, t),
        ),
    )
    sec.set_xlabel("path parameter $u$")


def _knot_points(
    tr: dict[str, np.ndarray],
    knot_times: Sequence[float],
    knot_params: Sequence[float] | None,
    path_xyz: np.ndarray | None,
    path_u: np.ndarray | None,
) -> np.ndarray:
    """Positions (K,3) of the knots on the path.

    From the dense path when its parameter values are known (so knots the run never
    reached still show), else from the frame origin r(t) at the knot times.
    """
    if path_xyz is not None and path_u is not None and knot_params is not None:
        ks = [k for k in knot_params if path_u[0] <= k <= path_u[-1]]
        if ks:
            return np.stack([np.interp(ks, path_u, path_xyz[:, j]) for j in range(3)], axis=1)
    t = tr["t"]
    ks_t = _knots_in_run(knot_times, t)
    if not ks_t or t.size < 2:
        return np.zeros((0, 3))
    return np.stack([np.interp(ks_t, t, tr["r"][:, j]) for j in range(3)], axis=1)


def _robust_limits(
    t: np.ndarray, y: np.ndarray, skip_s: float, margin: float = 0.08
) -> tuple[float, float] | None:
    """y-limits that ignore an initial transient much larger than the rest of the run.

    Returns None (autoscale) unless the samples before ``t0 + skip_s`` exceed the later
    range by more than 3x — then a plot scaled to them would flatten knot spikes.
    """
    late = t >= t[0] + skip_s
    if late.sum() < 2 or late.all():
        return None
    lo, hi = float(np.min(y[late])), float(np.max(y[late]))
    full_lo, full_hi = float(np.min(y)), float(np.max(y))
    span = max(hi - lo, 1e-9)
    if (full_hi - full_lo) <= 3.0 * span:
        return None
    return lo - margin * span, hi + margin * span


def _clip_note(ax: Axes, t: np.ndarray, y: np.ndarray, names: Sequence[str], unit: str) -> None:
    """Say in the axes which initial peak the limits cut off, with its value and time."""
    lo, hi = ax.get_ylim()
    notes = []
    for j, name in enumerate(names):
        col = y[:, j] if y.ndim == 2 else y
        for i in (int(np.argmax(col)), int(np.argmin(col))):
            if col[i] > hi or col[i] < lo:
                notes.append(f"${name}$ = {col[i]:.3g} {unit} at t = {t[i]:.3g} s")
    if notes:
        ax.text(
            0.99,
            0.03,
            # Three a line: a robot with many inputs would otherwise push the layout apart.
            "off scale: "
            + ";\n".join("; ".join(notes[i : i + 3]) for i in range(0, len(notes), 3)),
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=7,
            color="0.25",
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.8", "alpha": 0.85},
        )


# ------------------------------------------------------------------------ figures


def plot_path_3d(
    traj: Mapping[str, Any],
    *,
    path_xyz: np.ndarray | None = None,
    knot_times: Sequence[float] = (),
    knot_params: Sequence[float] | None = None,
    path_u: np.ndarray | None = None,
    scenario_name: str = "",
) -> Figure:
    """Desired path against the performed end-effector path (the paper's Fig. 5a/10a).

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays (see the module docstring); uses ``t, p, r, q``.
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The dense desired path; defaults to the frame origins ``r`` of the run.
    knot_times, knot_params : sequence of float
        Times and parameter values at which the path crosses an interior knot.
    path_u : numpy.ndarray, shape (M,), optional
        Parameter values of ``path_xyz``; lets knots outside a partial run be drawn.
    scenario_name : str
        Put in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    tr = load_trajectory(traj)
    path = tr["r"] if path_xyz is None else np.asarray(path_xyz, dtype=float)
    p, q = tr["p"], tr["q"]
    fig = Figure(figsize=(9.0, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(*path.T, color="tab:blue", lw=1.6, label="desired path")
    ax.plot(*p.T, color="tab:red", ls="--", lw=1.3, label="performed path (end effector)")
    # The platform's track on the floor shows how the base moves beneath the arm.
    ax.plot(q[:, 0], q[:, 1], np.zeros(len(q)), color="0.6", lw=0.8, label="platform (x, y)")
    ax.scatter(*path[0], color="tab:blue", marker="o", s=40, depthshade=False, label="path start")
    ax.scatter(
        *p[0], color="tab:red", marker="^", s=50, depthshade=False, label="end effector at $t_0$"
    )
    ax.scatter(
        *p[-1], color="k", marker="s", s=40, depthshade=False, label="end effector at $t_{end}$"
    )
    kp = _knot_points(tr, knot_times, knot_params, path_xyz, path_u)
    if len(kp):
        ax.scatter(
            *kp.T,
            facecolor="none",
            edgecolor="k",
            marker="o",
            s=60,
            lw=1.2,
            depthshade=False,
            label="knots",
        )
    floor = np.column_stack([q[:, 0], q[:, 1], np.zeros(len(q))])
    set_3d_box(ax, np.concatenate([path, p, floor]))
    label_3d(ax)
    ax.view_init(elev=28, azim=-58)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_title(run_title(scenario_name, "desired and performed path"))
    return fig


def plot_frames(
    traj: Mapping[str, Any],
    *,
    path_xyz: np.ndarray | None = None,
    frame: str = "frenet",
    stations: int = 25,
    scenario_name: str = "",
) -> Figure:
    """The moving frame (T, N, B) drawn at stations along the path (Fig. 5b/10b).

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``r`` and ``S`` (columns T, N, B).
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The dense desired path drawn underneath; defaults to ``r``.
    frame : str
        Frame name, for the legend and title.
    stations : int
        Number of frames drawn, evenly spaced in arc length of the visited path.
    scenario_name : str
        Put in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    tr = load_trajectory(traj)
    r, S = tr["r"], tr["S"]
    path = r if path_xyz is None else np.asarray(path_xyz, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))])
    if s[-1] > 0:
        idx = np.searchsorted(s, np.linspace(0.0, s[-1], max(stations, 2)))
        idx = np.unique(np.clip(idx, 0, len(r) - 1))
    else:
        idx = np.array([0])
    span = np.ptp(np.concatenate([path, r]), axis=0).max()
    length = 0.07 * max(float(span), 1e-3)

    fig = Figure(figsize=(9.0, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(*path.T, color="0.55", lw=1.2)
    names = ("T", "N", "B") if frame.lower() != "bishop" else ("T", "$M_1$", "$M_2$")
    for j, color in enumerate(FRAME_COLORS):
        vec = S[idx, :, j]
        ax.quiver(
            *r[idx].T,
            *vec.T,
            length=length,
            normalize=True,
            color=color,
            lw=1.4,
            arrow_length_ratio=0.3,
        )
    handles = [Line2D([], [], color="0.55", lw=1.2, label="desired path")] + [
        Line2D([], [], color=c, lw=2, label=n) for c, n in zip(FRAME_COLORS, names, strict=True)
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=9)
    set_3d_box(ax, np.concatenate([path, r, r[idx] + length, r[idx] - length]))
    label_3d(ax)
    ax.view_init(elev=28, azim=-58)
    ax.set_title(
        run_title(
            scenario_name, f"{_frame_display(frame)} frame along the path ({len(idx)} stations)"
        )
    )
    return fig


def plot_curvature_torsion(
    traj: Mapping[str, Any],
    *,
    knot_times: Sequence[float] = (),
    frame: str = "frenet",
    scenario_name: str = "",
) -> Figure:
    """Curvature and torsion (or the Bishop rates) against time (Fig. 8/11).

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``t, path_param, curvature, torsion``.
    knot_times : sequence of float
        Drawn as dashed vertical lines.
    frame : str
        ``"frenet"``, ``"bishop"`` or ``"planar"``: names the two rates.
    scenario_name : str
        Put in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    tr = load_trajectory(traj)
    t = tr["t"]
    title_a, sym_a, title_b, sym_b = frame_rate_labels(frame)
    fig = Figure(figsize=(9.0, 6.0), layout="constrained")
    ax_a, ax_b = fig.subplots(2, 1, sharex=True)
    for ax, key, ttl, sym, color, tag in (
        (ax_a, "curvature", title_a, sym_a, "tab:blue", "(a)"),
        (ax_b, "torsion", title_b, sym_b, "tab:red", "(b)"),
    ):
        ax.plot(t, tr[key], color=color, lw=1.2, label=sym)
        _mark_times(ax, t, knot_times, None)
        ax.set_ylabel(f"{sym} [1/m]")
        ax.set_title(f"{tag} {ttl}", loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    ax_a.legend(
        handles=[*ax_a.get_lines()[:1], *_marker_handles(t, knot_times, None)],
        loc="best",
        fontsize=8,
    )
    _add_u_axis(ax_a, t, tr["path_param"])
    ax_b.set_xlabel("time $t$ [s]")
    if t.size > 1:
        ax_b.set_xlim(t[0], t[-1])
    fig.suptitle(
        run_title(
            scenario_name, f"geometric parameters along the path ({_frame_display(frame)} frame)"
        )
    )
    _show_sparse_samples(fig)
    return fig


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
    m = _model(model)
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
    ax_w.set_ylabel(f"$z_{{ref,{_span(1, n_eta)}}}$ [{_units_text(lab.z_units[:n_eta])}]")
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
                label=f"$z_{{ref,{j + 1}}} = {lab.z_tex[j]}$ [{_unit(lab.z_units[j])}]",
            )
        ax_j.set_ylabel(f"$z_{{ref,{_span(n_eta + 1, n_z)}}}$ [{_units_text(lab.z_units[n_eta:])}]")
        ax_j.set_title("(c) reference velocities $z_{ref}$: arm joints", loc="left", fontsize=10)
    markers = _marker_handles(t, knot_times, approach_duration)
    for ax in axs:
        _mark_times(ax, t, knot_times, approach_duration)
        ax.grid(alpha=0.3)
        lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        ax.legend(
            handles=lines + (markers if ax is ax_d else []),
            fontsize=8,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            ncols=_legend_cols(len(lines)),
        )
    _add_u_axis(ax_d, t, tr["path_param"])
    axs[-1].set_xlabel("time $t$ [s]")
    if t.size > 1:
        axs[-1].set_xlim(t[0], t[-1])
    fig.suptitle(run_title(scenario_name, "reference signals"))
    _show_sparse_samples(fig)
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
    m = _model(model)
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
            _mixed_units(lab.z_units, "e_z"),
            _units_text(lab.z_units),
        ),
    )
    for row, (e, labels, name, unit, unit_short) in enumerate(rows):
        ax_log, ax_lin = axs[row]
        tag = "(a)" if row == 0 else "(b)"
        _log_abs(ax_log, t, e, labels, colors)
        _mark_times(ax_log, t, knot_times, approach_duration)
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
                ncols=_legend_cols(e.shape[1]),
            )
        else:
            ax_lin.legend(fontsize=8, loc="best", ncols=1)
    axs[0, 0].legend(
        handles=[*axs[0, 0].get_lines()[:3], *_marker_handles(t, knot_times, approach_duration)],
        fontsize=8,
        loc="upper right",
        ncols=2,
    )
    axs[1, 1].set_xlabel("time $t$ [s]")
    axs[1, 0].set_xlabel("time $t$ [s]")
    fig.suptitle(run_title(scenario_name, "control errors"))
    _show_sparse_samples(fig)
    return fig


def plot_controls(
    traj: Mapping[str, Any],
    *,
    model: MobileManipulator | None = None,
    knot_times: Sequence[float] = (),
    approach_duration: float | None = None,
    skip_s: float = 1.0,
    scenario_name: str = "",
) -> Figure:
    """Control signals (eq. 27): torques in one panel, forces (prismatic joints) in another
    (Fig. 9a/15).

    One panel per unit of the inputs (a robot without prismatic joints has one). When the
    initial transient is several times larger than anything after ``skip_s``, the y-limits
    follow the rest of the run (so knot spikes stay readable) and the clipped peak is
    written in the panel.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays; uses ``t, controls``.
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

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = _model(model)
    lab = m.labels
    tr = load_trajectory(traj, sizes=(m.n_q, m.n_z))
    t, u = tr["t"], tr["controls"]
    colors = component_colors(max(int(m.n_z), 3))
    groups = _input_groups(lab.u_units)
    ratios = [1.4] + [1.0] * (len(groups) - 1)
    fig = Figure(figsize=(10.0, 4.0 + 3.0 * (len(groups) - 1)), layout="constrained")
    axs = np.atleast_1d(
        fig.subplots(len(groups), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    )
    markers = _marker_handles(t, knot_times, approach_duration)
    for k, (ax, (unit, cols)) in enumerate(zip(axs, groups, strict=True)):
        for j in cols:
            ax.plot(t, u[:, j], color=colors[j], lw=1.0, label=f"$u_{{{j + 1}}} = {lab.u_tex[j]}$")
        title, ylabel = _input_kind(unit, len(cols))
        ax.set_ylabel(ylabel)
        ax.set_title(f"({chr(ord('a') + k)}) {title}", loc="left", fontsize=10)
        _mark_times(ax, t, knot_times, approach_duration)
        ax.grid(alpha=0.3)
        lim = _robust_limits(t, u[:, cols], skip_s)
        if lim is not None:
            ax.set_ylim(*lim)
            _clip_note(ax, t, u[:, cols], [lab.u_tex[j] for j in cols], _unit(unit))
        lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        ax.legend(
            handles=lines + markers,
            fontsize=8,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            ncols=_legend_cols(len(lines)),
        )
    axs[-1].set_xlabel("time $t$ [s]")
    if t.size > 1:
        axs[-1].set_xlim(t[0], t[-1])
    fig.suptitle(run_title(scenario_name, "control signals $u$"))
    _show_sparse_samples(fig)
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
    m = _model(model)
    lab = m.labels
    tr = load_trajectory(traj, sizes=(m.n_q, m.n_z))
    t, u = tr["t"], tr["controls"]
    colors = component_colors(max(int(m.n_z), 3))
    groups = _input_groups(lab.u_units)
    knots = [float(k) for k in knot_times]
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
        axs[0].set_title(f"knot {k + 1}: t = {tk:.3g} s{u_txt}", fontsize=9)
        lo, hi = tk - window_s, tk + window_s
        sel = (t >= lo) & (t <= hi)
        for ax in axs:
            ax.axvline(tk, **_KNOT_STYLE)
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
                ax.set_ylabel(_input_kind(unit, len(cols))[1], fontsize=8)
    handles = [
        Line2D([], [], color=colors[j], lw=1.5, label=f"$u_{{{j + 1}}} = {lab.u_tex[j]}$")
        for j in range(int(m.n_z))
    ] + [Line2D([], [], label="knot", **_KNOT_STYLE)]
    fig.legend(
        handles=handles,
        loc="outside right center",
        fontsize=8,
        ncols=-(-len(handles) // (2 * _LEGEND_ROWS)),
    )
    fig.suptitle(run_title(scenario_name, f"controls around the knots (±{window_s:g} s)"))
    _show_sparse_samples(fig)
    return fig


# ------------------------------------------------------------------------- saving


def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: float = DPI) -> Path:
    """Save a run figure atomically, its margins trimmed (``style.save_figure(tight=True)``).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; cleared afterwards to free its memory.
    path : path-like
        Destination; its suffix selects the format (``.png`` by default). Replaced only
        once the new file is complete.
    dpi : float
        Resolution.

    Returns
    -------
    pathlib.Path
        The destination.
    """
    return style.save_figure(fig, path, dpi, tight=True)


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
) -> list[Path]:
    """Write every figure of one run into ``out_dir``.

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

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of :data:`RUN_FIGURE_NAMES` (then the snapshot).
    """
    m = _model(model)
    tr = load_trajectory(traj, sizes=(m.n_q, m.n_z))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    knots = list(knot_times)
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
            tr, knot_times=knots, approach_duration=approach_duration, **robot
        ),
        "controls-knots.png": lambda: plot_controls_knots(
            tr, knot_times=knots, knot_params=knot_params, **robot
        ),
    }
    written = [save_figure(build(), out / name, dpi=dpi) for name, build in builders.items()]
    if snapshots:
        written.append(
            write_snapshot(
                tr,
                out / "robot-snapshots.png",
                model=m,
                path_xyz=xyz,
                scenario_name=scenario_name,
                dpi=dpi,
            )
        )
    return written
