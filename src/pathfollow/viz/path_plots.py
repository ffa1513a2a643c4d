"""The run figures of the path: desired against performed, the moving frame, its rates.

:func:`plot_path_3d` (the paper's Fig. 5a/10a), :func:`plot_frames` (Fig. 5b/10b) and
:func:`plot_curvature_torsion` (Fig. 8/11) take a trajectory mapping with the arrays of
``trajectory.npz`` (see :mod:`pathfollow.viz.run_figures`) and return a figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from pathfollow.viz.figure_common import (
    add_u_axis,
    frame_display,
    frame_rate_labels,
    knots_in_run,
    mark_times,
    marker_handles,
    show_sparse_samples,
)
from pathfollow.viz.style import (
    FRAME_COLORS,
    frame_axis_names,
    label_3d,
    load_trajectory,
    run_title,
    set_3d_box,
)

__all__ = ["plot_curvature_torsion", "plot_frames", "plot_path_3d"]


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
    ks_t = knots_in_run(knot_times, t)
    if not ks_t or t.size < 2:
        return np.zeros((0, 3))
    return np.stack([np.interp(ks_t, t, tr["r"][:, j]) for j in range(3)], axis=1)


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
    """The moving frame (T, N, B; Bishop: T, N₁, N₂) drawn at stations along the path
    (Fig. 5b/10b).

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
    names = frame_axis_names(frame)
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
            scenario_name, f"{frame_display(frame)} frame along the path ({len(idx)} stations)"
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
        mark_times(ax, t, knot_times, None)
        ax.set_ylabel(f"{sym} [1/m]")
        ax.set_title(f"{tag} {ttl}", loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    ax_a.legend(
        handles=[*ax_a.get_lines()[:1], *marker_handles(t, knot_times, None)],
        loc="best",
        fontsize=8,
    )
    add_u_axis(ax_a, t, tr["path_param"])
    ax_b.set_xlabel("time $t$ [s]")
    if t.size > 1:
        ax_b.set_xlim(t[0], t[-1])
    fig.suptitle(
        run_title(
            scenario_name, f"geometric parameters along the path ({frame_display(frame)} frame)"
        )
    )
    show_sparse_samples(fig)
    return fig
