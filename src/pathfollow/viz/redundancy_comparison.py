"""The figure that sets runs resolving the arm's redundancy differently side by side.

:func:`redundancy_comparison_figure` compares, say, the paper's published law against one
with a soft start and a null-space posture: the inputs on a log scale (thousands of N·m
at the start of one, tens in the other), the arm joints, and how far the arm stays from
its singular poses. The trajectories are mappings with the arrays of ``trajectory.npz``
(see :mod:`pathfollow.viz.run_figures`), e.g. an open ``np.load`` file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from pathfollow.sim.trajectory_analysis import arm_manipulability_series
from pathfollow.viz.comparison_common import MAX_COLS, log_limits, panel_grid, run_style
from pathfollow.viz.figure_common import save_figure, unit_label
from pathfollow.viz.style import DPI, load_trajectory, run_title

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["redundancy_comparison_figure"]


def _load_runs(
    runs: Mapping[str, Mapping[str, Any]], model: MobileManipulator
) -> dict[str, dict[str, np.ndarray]]:
    if not isinstance(runs, Mapping) or len(runs) == 0:
        raise ValueError("runs must map at least one run's label to its trajectory arrays")
    loaded = {}
    for label, traj in runs.items():
        try:
            loaded[str(label)] = load_trajectory(traj, sizes=(int(model.n_q), int(model.n_z)))
        except ValueError as exc:
            raise ValueError(f"runs[{label!r}]: {exc}") from exc
    return loaded


def redundancy_comparison_figure(
    runs: Mapping[str, Mapping[str, Any]],
    model: MobileManipulator,
    out: str | os.PathLike[str],
    *,
    scenario_names: Sequence[str] | None = None,
    dpi: float = DPI,
) -> Path:
    """Runs with different redundancy resolutions side by side: inputs, arm, singularity.

    Three parts, every run in one colour and line style throughout (:data:`RUN_STYLES`,
    in the order of ``runs``): (a) ``|u_j|`` of each input on a log scale, its peak per
    run written in the panel (the published paper-k4 starts at ~3200 N·m, a soft start
    stays below ~50); (b) each arm joint ``q_m`` (``model.labels.q[model.n_p:]``); (c) the
    arm's manipulability ``w`` (:func:`arm_manipulability_series`, log scale): how far the
    arm stays from its singular poses (``w = 0``).

    Parameters
    ----------
    runs : Mapping[str, Mapping[str, array_like]]
        Legend label -> trajectory arrays (``t, q, controls`` and the rest of
        ``trajectory.npz``), e.g. ``{"paper-k4 (as published)": traj_k4, ...}``.
    model : MobileManipulator
        The robot of every run (sizes, names and units, the arm's kinematics).
    out : path-like
        The PNG to write; its folder is created if missing.
    scenario_names : sequence of str, optional
        Shown in the title, joined by " vs "; no names: a generic title.
    dpi : float
        Resolution.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ValueError
        When ``runs`` is empty or a trajectory lacks arrays or has the wrong shapes.
    pathfollow.errors.PathfollowError
        When JAX's float64 is off (call :func:`pathfollow.configure` first).
    """
    loaded = _load_runs(runs, model)
    lab = model.labels
    n_z, n_p = int(model.n_z), int(model.n_p)
    arm = list(range(n_p, int(model.n_q)))
    w = {label: arm_manipulability_series(model, tr["q"]) for label, tr in loaded.items()}
    t_lo = min(float(tr["t"][0]) for tr in loaded.values())
    t_hi = max(float(tr["t"][-1]) for tr in loaded.values())

    rows_u = -(-n_z // min(n_z, MAX_COLS))
    rows_q = -(-max(len(arm), 1) // min(max(len(arm), 1), MAX_COLS))
    fig = Figure(figsize=(14.0, 2.6 * (rows_u + rows_q) + 3.4), layout="constrained")
    sub_u, sub_q, sub_w = fig.subfigures(3, 1, height_ratios=[1.15 * rows_u, rows_q, 1.15])

    # (a) |u| per input: a log scale is the only one on which 3000 and 5 both read.
    sub_u.suptitle(
        "(a) inputs $|u_j|$ (log scale), peak per run in the panel", x=0.01, ha="left", fontsize=10
    )
    for j, ax in enumerate(panel_grid(sub_u, n_z)):
        curves, notes = [], []
        for k, (label, tr) in enumerate(loaded.items()):
            color, ls = run_style(k)
            mag = np.abs(tr["controls"][:, j])
            ax.semilogy(tr["t"], mag, color=color, ls=ls, lw=1.0, label=label)
            curves.append(mag)
            i = int(np.argmax(mag))
            # The peak marked: at t = 0 (a step start) the curve itself hides in the spine.
            ax.plot([tr["t"][i]], [mag[i]], marker="o", ms=4, color=color, ls="none", clip_on=False)
            notes.append((f"peak {mag[i]:.3g} at {tr['t'][i]:.3g} s", color))
        log_limits(ax, curves)
        for r, (text, color) in enumerate(notes):
            ax.text(
                0.98,
                0.97 - 0.11 * r,
                text,
                transform=ax.transAxes,
                ha="right",
                va="top",
                fontsize=7,
                color=color,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
            )
        ax.set_title(f"$u_{{{j + 1}}} = {lab.u_tex[j]}$ [{unit_label(lab.u_units[j])}]", fontsize=9)
        ax.grid(alpha=0.3, which="major")
        ax.tick_params(labelsize=8)
        ax.set_xlabel("t [s]", fontsize=8)

    # (b) the arm joints.
    sub_q.suptitle("(b) arm joints $q_m$", x=0.01, ha="left", fontsize=10)
    for ax, i in zip(panel_grid(sub_q, len(arm)), arm, strict=False):
        for k, tr in enumerate(loaded.values()):
            color, ls = run_style(k)
            ax.plot(tr["t"], tr["q"][:, i], color=color, ls=ls, lw=1.1)
        ax.set_title(f"${lab.q_tex[i]}$ [{unit_label(lab.q_units[i])}]", fontsize=9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
        ax.set_xlabel("t [s]", fontsize=8)

    # (c) distance from the arm's singular poses.
    ax_w = sub_w.subplots()
    for k, (label, tr) in enumerate(loaded.items()):
        color, ls = run_style(k)
        ax_w.semilogy(tr["t"], w[label], color=color, ls=ls, lw=1.2, label=label)
    log_limits(ax_w, list(w.values()))
    ax_w.set_title(
        r"(c) the arm's manipulability $w = \sqrt{\det(J_m J_m^T)}$, $J_m = \partial p /"
        r" \partial q_m$: how far the arm is from a singular pose ($w = 0$)",
        loc="left",
        fontsize=10,
    )
    ax_w.set_ylabel("$w$ (log scale)")
    ax_w.set_xlabel("time $t$ [s]")
    ax_w.grid(alpha=0.3, which="major")

    for ax in fig.get_axes():
        if ax.get_visible():
            ax.set_xlim(t_lo, t_hi)
    handles = [
        Line2D([], [], color=run_style(k)[0], ls=run_style(k)[1], lw=1.5, label=label)
        for k, label in enumerate(loaded)
    ]
    # In the first part's top row, not the figure's: a figure legend "outside" does not
    # make room for itself above subfigures, and would cover the title.
    sub_u.legend(handles=handles, loc="outside upper right", ncols=len(handles), fontsize=9)
    what = "redundancy resolution: inputs, arm joints, distance from singularity"
    fig.suptitle(run_title(" vs ".join(scenario_names or ()), what))
    return save_figure(fig, out, dpi=dpi)
