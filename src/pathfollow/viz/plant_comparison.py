"""The figure that sets a run on the MuJoCo plant against the same scenario on the reduced
model.

:func:`plant_comparison_figure` draws the path errors, the inputs, how far the end
effectors part, and what the contacts did (slip, normal forces, tilt of the base). The
trajectories are mappings with the arrays of ``trajectory.npz`` (see
:mod:`pathfollow.viz.run_figures`); the contacts those of
:meth:`pathfollow.sim.mujoco_plant.MujocoPlant.records`.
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

from pathfollow.sim.trajectory_analysis import check_contact_records, end_effector_distance
from pathfollow.viz.comparison_common import (
    ENVELOPE_WINDOWS,
    ERROR_FLOOR,
    MAX_COLS,
    RUN_STYLES,
    log_limits,
    panel_grid,
    path_error_envelopes,
)
from pathfollow.viz.figure_common import component_colors, save_figure, unit_label
from pathfollow.viz.style import DPI, load_trajectory, run_title

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["plant_comparison_figure"]

#: The MuJoCo run and the reduced-model run in plant_comparison_figure: colour, line style.
_MUJOCO_RUN = RUN_STYLES[0]
_MODEL_RUN = RUN_STYLES[1]
_WHEELS = ("right wheel", "left wheel")
# Linear panels are scaled to this central fraction of their samples when a few samples
# lie far outside it (the last ones of a run that diverged), which then are noted instead.
_ROBUST_QUANTILES = (0.005, 0.995)


def _robust_ylim(
    ax: Axes,
    curves: Sequence[tuple[np.ndarray, np.ndarray]],
    unit: str,
    *,
    floor: float | None = None,
) -> None:
    """y-limits that a handful of far-off samples do not set, and a note of those.

    ``curves`` are ``(t, y)`` pairs, shapes (N,) each. The limits are the central
    :data:`_ROBUST_QUANTILES` of all samples, padded, unless the extremes lie within
    half a span of them (a run without outliers keeps its full range). ``floor`` fixes
    the lower limit there (a normal force's 0), and only the top is then judged.
    """
    values = np.concatenate([y[np.isfinite(y)] for _, y in curves])
    if values.size < 2:
        return
    lo, hi = (float(v) for v in np.quantile(values, _ROBUST_QUANTILES))
    span = max(hi - lo, 1e-12 * max(abs(lo), abs(hi)), 1e-300)
    full_lo, full_hi = float(values.min()), float(values.max())
    if floor is not None:
        lo, full_lo = float(floor), float(floor)
        span = max(hi - lo, span)
    if full_lo >= lo - 0.5 * span and full_hi <= hi + 0.5 * span:
        if floor is not None:
            ax.set_ylim(lo, max(full_hi, hi) + 0.12 * span)
        return
    ax.set_ylim(lo if floor is not None else lo - 0.12 * span, hi + 0.12 * span)
    t_top = t_bottom = 0.0
    top, bottom = -np.inf, np.inf
    for t, y in curves:
        if not np.isfinite(y).any():
            continue
        i, k = int(np.nanargmax(y)), int(np.nanargmin(y))
        if y[i] > top:
            top, t_top = float(y[i]), float(t[i])
        if y[k] < bottom:
            bottom, t_bottom = float(y[k]), float(t[k])
    notes = []
    if top > hi + 0.12 * span:
        notes.append(f"max {top:.3g} {unit} at {t_top:.4g} s")
    if floor is None and bottom < lo - 0.12 * span:
        notes.append(f"min {bottom:.3g} {unit} at {t_bottom:.4g} s")
    ax.text(
        0.02,
        0.04,
        "off scale:\n" + "\n".join(notes),
        transform=ax.transAxes,
        ha="left",
        va="bottom",
        fontsize=6.5,
        color="0.25",
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.8", "alpha": 0.85},
        # Inside the axes: the layout must not make room for it (it would squeeze a
        # narrow panel of the inputs' grid to nothing).
        in_layout=False,
        clip_on=True,
    )


def plant_comparison_figure(
    model_run: Mapping[str, Any],
    mujoco_run: Mapping[str, Any],
    contacts: Mapping[str, Any],
    out: str | os.PathLike[str],
    *,
    model: MobileManipulator,
    scenario_name: str = "",
    names: Sequence[str] = ("reduced model", "MuJoCo"),
    dpi: float = DPI,
) -> Path:
    """A run on the MuJoCo plant against the same scenario on the reduced model.

    Both runs share the controller and its sample time; what differs is the plant. Parts,
    each run in one colour and line style throughout: (a) the path error ``|d - d_des|``
    of both (log scale, maximum over short windows); (b) the distance between the two
    runs' end effectors ``|p_MuJoCo - p_model|`` (log scale); (c) each input ``u_j`` of
    both; and from the MuJoCo contacts (d) each wheel's lateral slip velocity (and its
    longitudinal one, dotted, where recorded), zero for rolling without slip; (e) each
    wheel's normal force, zero where the wheel has lifted off (shaded); (f) the base's roll
    and pitch (mrad), zero for a level base. A run that stopped early (a divergence) is
    marked where it stopped.

    Parameters
    ----------
    model_run, mujoco_run : Mapping[str, array_like]
        Trajectory arrays (``t, q, z, controls, d, d_des, p`` and the rest of
        ``trajectory.npz``) of the reduced-model run and the MuJoCo run.
    contacts : Mapping[str, array_like]
        :meth:`pathfollow.sim.mujoco_plant.MujocoPlant.records` (or the file
        ``save_records`` wrote): ``t`` (N,), ``slip_lateral`` (N, 2), ``normal_force``
        (N, 2), ``roll``, ``pitch`` (N,); ``slip_longitudinal`` (N, 2) if present. One row
        per MuJoCo step, wheels in the order (right, left).
    out : path-like
        The PNG to write; its folder is created if missing.
    model : MobileManipulator
        The controller's robot (sizes, input names and units).
    scenario_name : str
        Put in the title.
    names : (str, str)
        Legend labels of ``model_run`` and ``mujoco_run``.
    dpi : float
        Resolution.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ValueError
        A trajectory or the contacts lacking arrays or of the wrong shapes, or ``names``
        not two labels.
    """
    if isinstance(names, str) or len(names) != 2:
        raise ValueError(f"names must be two labels (model, MuJoCo), got {names!r}")
    sizes = (int(model.n_q), int(model.n_z))
    runs: dict[str, dict[str, np.ndarray]] = {}
    for key, traj in (("model", model_run), ("mujoco", mujoco_run)):
        try:
            runs[key] = load_trajectory(traj, sizes=sizes)
        except ValueError as exc:
            raise ValueError(f"{key}_run: {exc}") from exc
    rec = check_contact_records(contacts)
    styles = {"model": _MODEL_RUN, "mujoco": _MUJOCO_RUN}
    labels = dict(zip(("model", "mujoco"), map(str, names), strict=True))
    lab = model.labels
    n_z = int(model.n_z)
    t_lo = min(float(tr["t"][0]) for tr in runs.values())
    t_hi = max(float(tr["t"][-1]) for tr in runs.values())
    # Where a run stopped before the other (a divergence): marked in every panel.
    stops = [
        (key, float(tr["t"][-1]))
        for key, tr in runs.items()
        if float(tr["t"][-1]) < t_hi - 1e-9 * max(1.0, abs(t_hi))
    ]

    rows_u = -(-n_z // min(n_z, MAX_COLS))
    fig = Figure(figsize=(14.0, 3.0 + 2.3 * rows_u + 2.9 + 0.9), layout="constrained")
    sub_top, sub_u, sub_c = fig.subfigures(3, 1, height_ratios=[1.15, 1.0 * rows_u, 1.15])
    ax_e, ax_p = sub_top.subplots(1, 2)

    # (a) path errors: near the tolerance they flicker by decades sample to sample, so
    # each run is drawn as its envelope (maximum over short windows).
    path_error_envelopes(ax_e, runs, styles, labels, (t_hi - t_lo) / ENVELOPE_WINDOWS, "a")

    # (b) how far the end effectors part: the plant's difference, integrated.
    t_p, dist = end_effector_distance(runs["mujoco"], runs["model"])
    dist = np.maximum(dist, ERROR_FLOOR)
    ax_p.semilogy(t_p, dist, color="0.2", lw=1.2)
    log_limits(ax_p, [dist])
    if dist.size:
        i = int(np.argmax(dist))
        ax_p.plot([t_p[i]], [dist[i]], marker="o", ms=4, color="0.2", ls="none")
        # In a corner, not at the peak: a text there would sit on the curve.
        ax_p.text(
            0.01,
            0.97,
            f"max {dist[i]:.3g} m at t = {t_p[i]:.4g} s (dot)",
            transform=ax_p.transAxes,
            ha="left",
            va="top",
            fontsize=8,
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.8", "alpha": 0.85},
        )
    ax_p.set_ylabel(r"$|p_{MuJoCo} - p_{model}|$ [m]")
    ax_p.set_title(
        f"(b) distance between the end effectors ({labels['mujoco']} − {labels['model']})",
        loc="left",
        fontsize=10,
    )

    # (c) the inputs, per input: the same law on two plants.
    sub_u.suptitle("(c) inputs $u_j$ of both runs", x=0.01, ha="left", fontsize=10)
    for j, ax in enumerate(panel_grid(sub_u, n_z)):
        curves = []
        for key, tr in runs.items():
            color, ls = styles[key]
            ax.plot(tr["t"], tr["controls"][:, j], color=color, ls=ls, lw=1.0)
            curves.append((tr["t"], tr["controls"][:, j]))
        _robust_ylim(ax, curves, unit_label(lab.u_units[j]))
        ax.set_title(f"$u_{{{j + 1}}} = {lab.u_tex[j]}$ [{unit_label(lab.u_units[j])}]", fontsize=9)
        ax.tick_params(labelsize=8)
        ax.set_xlabel("t [s]", fontsize=8)

    # (d)-(f) what the non-holonomic model rules out, measured at the contacts.
    ax_s, ax_n, ax_t = sub_c.subplots(1, 3)
    wheel_colors = component_colors(2)
    tc = rec["t"]
    for i, (name, color) in enumerate(zip(_WHEELS, wheel_colors, strict=True)):
        ax_s.plot(tc, rec["slip_lateral"][:, i], color=color, lw=0.9, label=f"{name}, lateral")
        if "slip_longitudinal" in rec:
            ax_s.plot(
                tc,
                rec["slip_longitudinal"][:, i],
                color=color,
                ls=":",
                lw=0.9,
                label=f"{name}, longitudinal",
            )
        ax_n.plot(tc, rec["normal_force"][:, i], color=color, lw=0.9, label=name)
    kinds = [k for k in ("slip_lateral", "slip_longitudinal") if k in rec]
    slips = [(tc, rec[k][:, i]) for k in kinds for i in range(2)]
    _robust_ylim(ax_s, slips, "m/s")
    ax_s.axhline(0.0, color="0.5", lw=0.6, zorder=0)
    ax_s.set_ylabel("slip velocity [m/s]")
    ax_s.set_title("(d) wheel slip at the contact points", loc="left", fontsize=10)
    ax_s.legend(fontsize=7, loc="upper right")
    # Lift-off: a wheel with no normal force has left the floor. Marked by a rug of ticks
    # on the axis: a few steps of a long run would be an invisible sliver of shading.
    off = np.any(rec["normal_force"] <= 0.0, axis=1)
    if np.any(off):
        ax_n.plot(
            tc[off],
            np.zeros(int(off.sum())),
            ls="none",
            marker="|",
            ms=14,
            mew=1.2,
            color="tab:red",
            clip_on=False,
            label="a wheel lifted off",
            zorder=4,
        )
    _robust_ylim(ax_n, [(tc, rec["normal_force"][:, i]) for i in range(2)], "N", floor=0.0)
    ax_n.set_ylabel("normal force [N]")
    lifted = f"lift-off in {int(off.sum())} of {tc.size} steps" if off.any() else "no lift-off"
    ax_n.set_title(f"(e) wheel normal forces ({lifted})", loc="left", fontsize=10)
    ax_n.legend(fontsize=7, loc="lower right")
    tilt_colors = component_colors(4)[2:]
    for key, color in zip(("roll", "pitch"), tilt_colors, strict=True):
        ax_t.plot(tc, 1e3 * rec[key], color=color, lw=0.9, label=key)
    _robust_ylim(ax_t, [(tc, 1e3 * rec[k]) for k in ("roll", "pitch")], "mrad")
    ax_t.axhline(0.0, color="0.5", lw=0.6, zorder=0)
    ax_t.set_ylabel("tilt of the base [mrad]")
    ax_t.set_title("(f) base roll and pitch", loc="left", fontsize=10)
    ax_t.legend(fontsize=7, loc="center right")
    for ax in (ax_s, ax_n, ax_t):
        ax.set_xlabel("time $t$ [s]")
    for ax in (ax_e, ax_p):
        ax.set_xlabel("time $t$ [s]")

    for ax in fig.get_axes():
        if not ax.get_visible():
            continue
        ax.grid(alpha=0.3, which="major")
        if t_hi > t_lo:
            ax.set_xlim(t_lo, t_hi)
        for key, t_stop in stops:
            ax.axvline(t_stop, color=styles[key][0], ls=":", lw=1.2, zorder=1)
    handles = [
        Line2D([], [], color=styles[k][0], ls=styles[k][1], lw=1.5, label=labels[k]) for k in runs
    ]
    handles += [
        Line2D([], [], color=styles[k][0], ls=":", lw=1.2, label=f"{labels[k]} stops at {t:.4g} s")
        for k, t in stops
    ]
    # In the first part's top row, not the figure's: a figure legend "outside" does not
    # make room for itself above subfigures (see redundancy_comparison_figure).
    sub_top.legend(handles=handles, loc="outside upper right", ncols=len(handles), fontsize=9)
    what = f"{labels['mujoco']} plant against the {labels['model']}: same controller, same Ts"
    fig.suptitle(run_title(scenario_name, what))
    return save_figure(fig, out, dpi=dpi)
