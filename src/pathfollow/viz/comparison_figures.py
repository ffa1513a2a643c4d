"""Figures that compare closed-loop runs of the same robot on the same path.

:func:`redundancy_comparison_figure` sets runs that resolve the arm's redundancy
differently side by side (the paper's published law against one with a soft start and a
null-space posture, say): the inputs on a log scale (thousands of N·m at the start of one,
tens in the other), the arm joints, and how far the arm stays from its singular poses.
:func:`limits_comparison_figure` sets a run with actuator limits and the speed governor
against the same run without them: the speed factor, the path parameter and the arrival
times, how close the inputs come to their limits, and the path error.
:func:`plant_comparison_figure` sets a run on the MuJoCo plant against the same scenario
on the reduced model: path errors, inputs, how far the end effectors part, and what the
contacts did (slip, normal forces, tilt of the base).

Each function draws one figure, saves it atomically (:func:`pathfollow.viz.run_figures.
save_figure`) and returns its path. The trajectories are mappings with the arrays of
``trajectory.npz`` (see :mod:`pathfollow.viz.run_figures`), e.g. an open ``np.load`` file.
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

from pathfollow.viz.run_figures import (
    arrival_time,
    check_effort_limits,
    component_colors,
    demand_ratios,
    save_figure,
)
from pathfollow.viz.style import DPI, load_trajectory, run_title

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = [
    "RUN_STYLES",
    "arm_manipulability_series",
    "limits_comparison_figure",
    "plant_comparison_figure",
    "redundancy_comparison_figure",
]

#: (colour, line style) of the 1st, 2nd, ... run, the same in every panel of a figure;
#: the line style tells the runs apart in grey print too.
RUN_STYLES: tuple[tuple[str, str], ...] = (
    ("tab:red", "-"),
    ("tab:blue", "--"),
    ("tab:green", "-."),
    ("tab:purple", ":"),
    ("tab:brown", (0, (5, 1, 1, 1))),
)
# Panels per row of the per-input and per-joint grids before they wrap.
_MAX_COLS = 5
# Log panels go no lower than this fraction of their peak: where an input crosses zero
# its |u| plunges for one sample, which would otherwise set the scale.
_LOG_DEPTH = 1e-5
# |d - d_des| below this is float64 rounding, not a signal.
_ERROR_FLOOR = 1e-16
# The path error is drawn as its maximum over this many windows of the run.
_ENVELOPE_WINDOWS = 300
# The inputs drawn in the demand-ratio panel, closest to their limits first.
_TOP_INPUTS = 3
_MARGIN_STYLE: dict[str, Any] = {"color": "0.35", "ls": "-.", "lw": 1.1, "zorder": 1}
_LIMIT_STYLE: dict[str, Any] = {"color": "0.1", "ls": "-", "lw": 1.1, "zorder": 1}
_OVER_LIMIT_SHADE: dict[str, Any] = {"color": "tab:red", "alpha": 0.08, "lw": 0, "zorder": 0}
# The limited run and the unlimited one in limits_comparison_figure: colour, line style.
_LIMITED = ("tab:blue", "-")
_UNLIMITED = ("0.3", "--")


def _run_style(k: int) -> tuple[str, Any]:
    return RUN_STYLES[k % len(RUN_STYLES)]


def _unit(unit: str) -> str:
    return unit.replace(" ", "·")


def _grid(sub: Any, n: int) -> list[Axes]:
    """``n`` axes in rows of at most :data:`_MAX_COLS`, sharing x; the spare cells hidden."""
    ncols = min(max(n, 1), _MAX_COLS)
    nrows = -(-n // ncols)
    axs = np.atleast_1d(sub.subplots(nrows, ncols, sharex=True, squeeze=False)).ravel()
    for ax in axs[n:]:
        ax.set_visible(False)
    return list(axs[:n])


def _log_limits(ax: Axes, curves: Sequence[np.ndarray]) -> None:
    """A log y-range from a little above the largest value down to a robust bottom."""
    values = np.concatenate([np.ravel(c) for c in curves])
    values = values[np.isfinite(values) & (values > 0)]
    if values.size == 0:
        return
    top = float(values.max())
    bottom = max(top * _LOG_DEPTH, float(np.percentile(values, 1.0)) / 3.0)
    ax.set_ylim(bottom, top * 3.0)


def arm_manipulability_series(model: MobileManipulator, q: np.ndarray) -> np.ndarray:
    """Yoshikawa's manipulability of the arm alone, ``w = sqrt(det(J_m J_m^T))``, per sample.

    ``J_m = dp/dq_m`` (3, n_m) at each configuration
    (:func:`pathfollow.control.redundancy.arm_manipulability` gives ``w^2``); ``w = 0`` at
    the arm's singular poses. The square root makes ``w`` scale like the Jacobian (a length
    for each revolute joint) rather than like its square.

    Parameters
    ----------
    model : MobileManipulator
        The robot.
    q : numpy.ndarray, shape (N, n_q)
        Configurations.

    Returns
    -------
    numpy.ndarray, shape (N,)

    Raises
    ------
    pathfollow.errors.PathfollowError
        When JAX's float64 is off (call :func:`pathfollow.configure` first): near a
        singular pose ``det`` is ~1e-8, float32 rounding there.
    """
    # Imported here: equinox and JAX must come after pathfollow.configure(), and the other
    # figure of this module needs neither.
    import equinox as eqx
    import jax

    from pathfollow._jax import require_x64
    from pathfollow.control.redundancy import arm_manipulability

    require_x64()
    q = np.asarray(q, dtype=float).reshape(-1, int(model.n_q))
    if q.shape[0] == 0:
        return np.zeros(0)
    # filter_jit with the model as an argument: one compilation per model structure.
    batched = eqx.filter_jit(lambda m, qs: jax.vmap(lambda qi: arm_manipulability(m, qi))(qs))
    det = np.asarray(batched(model, q), dtype=float)
    # det(J J^T) >= 0; rounding can leave it at -1e-17 at an exactly singular pose.
    return np.sqrt(np.maximum(det, 0.0))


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

    rows_u = -(-n_z // min(n_z, _MAX_COLS))
    rows_q = -(-max(len(arm), 1) // min(max(len(arm), 1), _MAX_COLS))
    fig = Figure(figsize=(14.0, 2.6 * (rows_u + rows_q) + 3.4), layout="constrained")
    sub_u, sub_q, sub_w = fig.subfigures(3, 1, height_ratios=[1.15 * rows_u, rows_q, 1.15])

    # (a) |u| per input: a log scale is the only one on which 3000 and 5 both read.
    sub_u.suptitle(
        "(a) inputs $|u_j|$ (log scale), peak per run in the panel", x=0.01, ha="left", fontsize=10
    )
    for j, ax in enumerate(_grid(sub_u, n_z)):
        curves, notes = [], []
        for k, (label, tr) in enumerate(loaded.items()):
            color, ls = _run_style(k)
            mag = np.abs(tr["controls"][:, j])
            ax.semilogy(tr["t"], mag, color=color, ls=ls, lw=1.0, label=label)
            curves.append(mag)
            i = int(np.argmax(mag))
            # The peak marked: at t = 0 (a step start) the curve itself hides in the spine.
            ax.plot([tr["t"][i]], [mag[i]], marker="o", ms=4, color=color, ls="none", clip_on=False)
            notes.append((f"peak {mag[i]:.3g} at {tr['t'][i]:.3g} s", color))
        _log_limits(ax, curves)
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
        ax.set_title(f"$u_{{{j + 1}}} = {lab.u_tex[j]}$ [{_unit(lab.u_units[j])}]", fontsize=9)
        ax.grid(alpha=0.3, which="major")
        ax.tick_params(labelsize=8)
        ax.set_xlabel("t [s]", fontsize=8)

    # (b) the arm joints.
    sub_q.suptitle("(b) arm joints $q_m$", x=0.01, ha="left", fontsize=10)
    for ax, i in zip(_grid(sub_q, len(arm)), arm, strict=False):
        for k, tr in enumerate(loaded.values()):
            color, ls = _run_style(k)
            ax.plot(tr["t"], tr["q"][:, i], color=color, ls=ls, lw=1.1)
        ax.set_title(f"${lab.q_tex[i]}$ [{_unit(lab.q_units[i])}]", fontsize=9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
        ax.set_xlabel("t [s]", fontsize=8)

    # (c) distance from the arm's singular poses.
    ax_w = sub_w.subplots()
    for k, (label, tr) in enumerate(loaded.items()):
        color, ls = _run_style(k)
        ax_w.semilogy(tr["t"], w[label], color=color, ls=ls, lw=1.2, label=label)
    _log_limits(ax_w, list(w.values()))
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
        Line2D([], [], color=_run_style(k)[0], ls=_run_style(k)[1], lw=1.5, label=label)
        for k, label in enumerate(loaded)
    ]
    # In the first part's top row, not the figure's: a figure legend "outside" does not
    # make room for itself above subfigures, and would cover the title.
    sub_u.legend(handles=handles, loc="outside upper right", ncols=len(handles), fontsize=9)
    what = "redundancy resolution: inputs, arm joints, distance from singularity"
    fig.suptitle(run_title(" vs ".join(scenario_names or ()), what))
    return save_figure(fig, out, dpi=dpi)


def _envelope(t: np.ndarray, y: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The maximum of ``y`` over consecutive windows of ``window`` seconds, shape (M,) each:
    at each window's start and end, so the curve is a staircase of the window maxima."""
    if window <= 0 or t.size < 2:
        return t, y
    idx = np.floor((t - t[0]) / window).astype(int)
    starts = np.flatnonzero(np.diff(idx, prepend=-1))
    peaks = np.maximum.reduceat(y, starts)
    ends = np.append(starts[1:] - 1, t.size - 1)
    return np.column_stack([t[starts], t[ends]]).ravel(), np.repeat(peaks, 2)


def _speed(tr: Mapping[str, np.ndarray]) -> np.ndarray:
    s = np.asarray(tr.get("speed_factor", np.ones_like(tr["t"])), dtype=float)
    if s.shape != tr["t"].shape:
        raise ValueError(f"trajectory 'speed_factor' has shape {s.shape}, expected {tr['t'].shape}")
    return s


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
    handles.append(Patch(label="above: saturated", **_OVER_LIMIT_SHADE))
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
        ax_s.plot(tr["t"], _speed(tr), color=color, ls=ls, lw=1.4, label=labels[key])
    s_lo = float(min(_speed(a).min(), _speed(b).min()))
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
        ax_r.axhline(margin, label=f"governor margin {margin:.3g}", **_MARGIN_STYLE)
    ax_r.axhline(1.0, label="limit", **_LIMIT_STYLE)
    ax_r.axhspan(1.0, 1e3, **_OVER_LIMIT_SHADE)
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
    _path_error_envelopes(ax_e, runs, styles, labels, (t_hi - t_lo) / _ENVELOPE_WINDOWS, "d")
    ax_e.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax_e.set_xlabel("time $t$ [s]")

    for ax in (ax_s, ax_u, ax_r, ax_e):
        ax.grid(alpha=0.3)
    if t_hi > t_lo:
        ax_e.set_xlim(t_lo, t_hi)
    fig.suptitle(run_title(scenario_name, "actuator limits and speed governor compared"))
    return save_figure(fig, out, dpi=dpi)


#: The MuJoCo run and the reduced-model run in plant_comparison_figure: colour, line style.
_MUJOCO_RUN = RUN_STYLES[0]
_MODEL_RUN = RUN_STYLES[1]
#: What plant_comparison_figure reads of the contact records, and their shapes after N.
_CONTACT_SHAPES: dict[str, tuple[int, ...]] = {
    "t": (),
    "slip_lateral": (2,),
    "normal_force": (2,),
    "roll": (),
    "pitch": (),
}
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


def _contact_records(contacts: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The contact arrays as float arrays of one length N, checked (ValueError)."""
    missing = [k for k in _CONTACT_SHAPES if k not in contacts]
    if missing:
        raise ValueError(f"contacts is missing arrays: {', '.join(missing)}")
    n = int(np.shape(contacts["t"])[0]) if np.ndim(contacts["t"]) == 1 else -1
    out = {}
    for key, tail in {**_CONTACT_SHAPES, "slip_longitudinal": (2,)}.items():
        if key not in contacts:
            continue
        arr = np.asarray(contacts[key], dtype=float)
        if n < 0 or arr.shape != (n, *tail):
            raise ValueError(f"contacts '{key}' has shape {arr.shape}, expected {(n, *tail)}")
        out[key] = arr
    return out


def _end_effector_distance(
    a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """``|p_a - p_b|`` (M,) at ``a``'s times (M,) that lie within ``b``'s, ``b`` linearly
    interpolated (both runs are sampled on the same grid in a runner's output, so this is
    exact there)."""
    t = a["t"][(a["t"] >= b["t"][0]) & (a["t"] <= b["t"][-1])]
    pa = np.stack([np.interp(t, a["t"], a["p"][:, j]) for j in range(3)], axis=1)
    pb = np.stack([np.interp(t, b["t"], b["p"][:, j]) for j in range(3)], axis=1)
    return t, np.linalg.norm(pa - pb, axis=1)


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
    rec = _contact_records(contacts)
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

    rows_u = -(-n_z // min(n_z, _MAX_COLS))
    fig = Figure(figsize=(14.0, 3.0 + 2.3 * rows_u + 2.9 + 0.9), layout="constrained")
    sub_top, sub_u, sub_c = fig.subfigures(3, 1, height_ratios=[1.15, 1.0 * rows_u, 1.15])
    ax_e, ax_p = sub_top.subplots(1, 2)

    # (a) path errors: near the tolerance they flicker by decades sample to sample, so
    # each run is drawn as its envelope (maximum over short windows).
    _path_error_envelopes(ax_e, runs, styles, labels, (t_hi - t_lo) / _ENVELOPE_WINDOWS, "a")

    # (b) how far the end effectors part: the plant's difference, integrated.
    t_p, dist = _end_effector_distance(runs["mujoco"], runs["model"])
    dist = np.maximum(dist, _ERROR_FLOOR)
    ax_p.semilogy(t_p, dist, color="0.2", lw=1.2)
    _log_limits(ax_p, [dist])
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
    for j, ax in enumerate(_grid(sub_u, n_z)):
        curves = []
        for key, tr in runs.items():
            color, ls = styles[key]
            ax.plot(tr["t"], tr["controls"][:, j], color=color, ls=ls, lw=1.0)
            curves.append((tr["t"], tr["controls"][:, j]))
        _robust_ylim(ax, curves, _unit(lab.u_units[j]))
        ax.set_title(f"$u_{{{j + 1}}} = {lab.u_tex[j]}$ [{_unit(lab.u_units[j])}]", fontsize=9)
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


def _path_error_envelopes(ax, runs, styles, labels, window: float, letter: str) -> None:
    """Panel ``letter``: each run's ``|d - d_d|`` as its maximum over windows of ``window``
    seconds, on a log scale (near the solver's tolerance the raw error flickers by decades
    from sample to sample)."""
    envelopes = []
    for key, tr in runs.items():
        color, ls = styles[key]
        err = np.maximum(np.linalg.norm(tr["d"] - tr["d_des"], axis=1), _ERROR_FLOOR)
        te, env = _envelope(tr["t"], err, window)
        envelopes.append(env)
        ax.semilogy(te, env, color=color, ls=ls, lw=1.2, label=labels[key])
    _log_limits(ax, envelopes)
    ax.set_ylabel(r"$|d - d_d|$ [m]")
    ax.set_title(
        f"({letter}) path error (log scale; maximum over windows of {window:.2g} s)",
        loc="left",
        fontsize=10,
    )
