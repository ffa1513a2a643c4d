"""What every run figure shares: labels, colours, units, legend columns, marks, saving.

The names and units come from the robot's model (``model.labels``, see
:class:`pathfollow.robot.description.RobotLabels`); :func:`robot_model` stands in the
reference robot when a figure is given none. Knots are dashed grey lines, the end of the
approach a dotted black one (:func:`mark_times`), and the legend gets one entry for each
kind actually drawn (:func:`marker_handles`). :func:`save_figure` writes a figure
atomically with its margins trimmed.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from pathfollow.viz import style
from pathfollow.viz.robot_drawing import default_model
from pathfollow.viz.style import DPI

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = [
    "KNOT_STYLE",
    "LEGEND_ROWS",
    "MARGIN_STYLE",
    "OVER_LIMIT_SHADE",
    "RATIO_LIMIT_STYLE",
    "add_u_axis",
    "clip_note",
    "component_colors",
    "frame_display",
    "frame_rate_labels",
    "input_groups",
    "input_kind",
    "knots_in_run",
    "legend_cols",
    "mark_times",
    "marker_handles",
    "mixed_units",
    "robot_model",
    "save_figure",
    "show_sparse_samples",
    "span_text",
    "unit_label",
    "units_text",
]

# Panels of the inputs by unit: title and axis label (other units get their own panel).
_INPUT_KINDS: dict[str, tuple[str, str]] = {
    "N m": ("wheels and revolute joints", "torque"),
    "N": ("prismatic joint", "force"),
}
# Legend entries per column before a legend gets another column.
LEGEND_ROWS = 8
KNOT_STYLE: dict[str, Any] = {"color": "0.45", "ls": "--", "lw": 0.8, "zorder": 0}
_APPROACH_STYLE: dict[str, Any] = {"color": "k", "ls": ":", "lw": 1.0, "zorder": 0}
# The governor's margin, and the limit itself, in the demand-ratio panels.
# Neutral colours: the inputs' own colours are all taken by their curves.
MARGIN_STYLE: dict[str, Any] = {"color": "0.35", "ls": "-.", "lw": 1.1, "zorder": 1}
RATIO_LIMIT_STYLE: dict[str, Any] = {"color": "0.1", "ls": "-", "lw": 1.1, "zorder": 1}
# Above the limit the plant saturates: shaded, so the limit line needs no colour of its own.
OVER_LIMIT_SHADE: dict[str, Any] = {"color": "tab:red", "alpha": 0.08, "lw": 0, "zorder": 0}


def frame_display(frame: str) -> str:
    """A frame's name as titles write it: ``"bishop"`` -> ``"Bishop"``."""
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


def unit_label(unit: str) -> str:
    """A unit as figures write it: ``"N m"`` -> ``"N·m"``."""
    return unit.replace(" ", "·")


def units_text(units: Sequence[str]) -> str:
    """The distinct units of some entries, in order: ``"rad/s; m/s"``."""
    return "; ".join(dict.fromkeys(unit_label(u) for u in units))


def span_text(first: int, last: int) -> str:
    """Subscript of the entries ``first..last`` (1-based): ``"3..5"`` or ``"3"``."""
    return f"{first}..{last}" if last > first else f"{first}"


def mixed_units(units: Sequence[str], symbol: str) -> str:
    """``"rad/s; m/s for $e_{z,4}$"``: the most common unit, then which entries differ.

    ``symbol`` is the entries' mathtext name, indexed as ``symbol_{<symbol's index>,j}``:
    ``"e_z"`` gives ``$e_{z,4}$``.
    """
    name, sub = symbol.split("_", 1)
    shown = [unit_label(u) for u in units]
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


def legend_cols(n: int) -> int:
    """Columns of a legend of ``n`` entries, :data:`LEGEND_ROWS` to a column."""
    return -(-n // LEGEND_ROWS)


def input_groups(units: Sequence[str]) -> list[tuple[str, list[int]]]:
    """The inputs' indexes grouped by unit: torques first, then forces, then the rest."""
    order = [u for u in _INPUT_KINDS if u in units] + [
        u for u in dict.fromkeys(units) if u not in _INPUT_KINDS
    ]
    return [(u, [j for j, v in enumerate(units) if v == u]) for u in order]


def input_kind(unit: str, count: int) -> tuple[str, str]:
    """Panel title and axis label of the inputs in ``unit`` (``count`` of them)."""
    title, axis = _INPUT_KINDS.get(unit, (f"inputs in {unit_label(unit)}", "input"))
    if unit == "N" and count > 1:
        title += "s"
    return title, f"{axis} [{unit_label(unit)}]"


def robot_model(model: MobileManipulator | None) -> MobileManipulator:
    """The robot a figure labels: ``model``, or the reference robot for None."""
    return model if model is not None else default_model()


def knots_in_run(knot_times: Sequence[float], t: np.ndarray) -> list[float]:
    """The knot times within the run's ``[t[0], t[-1]]``, in order."""
    return [float(tk) for tk in knot_times if t[0] <= tk <= t[-1]]


def mark_times(
    ax: Axes,
    t: np.ndarray,
    knot_times: Sequence[float],
    approach_duration: float | None,
) -> None:
    """Knots as dashed lines, the end of the approach as a dotted one (inside the run)."""
    for tk in knots_in_run(knot_times, t):
        ax.axvline(tk, **KNOT_STYLE)
    if approach_duration is not None and t[0] < t[0] + approach_duration <= t[-1]:
        ax.axvline(t[0] + approach_duration, **_APPROACH_STYLE)


def marker_handles(
    t: np.ndarray, knot_times: Sequence[float], approach_duration: float | None
) -> list[Line2D]:
    """Legend entries for the vertical markers :func:`mark_times` actually drew."""
    handles = []
    if knots_in_run(knot_times, t):
        handles.append(Line2D([], [], label="knot", **KNOT_STYLE))
    if approach_duration is not None and t[0] < t[0] + approach_duration <= t[-1]:
        handles.append(Line2D([], [], label="end of approach", **_APPROACH_STYLE))
    return handles


def show_sparse_samples(fig: Figure, max_points: int = 40) -> None:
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


def add_u_axis(ax: Axes, t: np.ndarray, u: np.ndarray) -> None:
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


def clip_note(ax: Axes, t: np.ndarray, y: np.ndarray, names: Sequence[str], unit: str) -> None:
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
