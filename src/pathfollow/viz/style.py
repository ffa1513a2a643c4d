"""What every pathfollow figure shares: its look, the trajectory it reads, how it is saved.

Figures are :class:`matplotlib.figure.Figure` objects built without pyplot: PNG output goes
through the Agg canvas, no GUI backend is ever selected and there is no global figure
registry to leak into. The figure modules (path, run, robot, animation, study) share
helpers only through this module, never through each other.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from pathfollow.sim.io import atomic_path

DPI = 130
#: T, N, B arrows (the Frenet frame's usual colours; Bishop: T, N1, N2).
FRAME_COLORS: tuple[str, str, str] = ("tab:red", "tab:green", "tab:blue")


def frame_axis_names(frame: str) -> tuple[str, str, str]:
    """The names of the moving frame's columns ``S = [T . .]`` in legends: ``T, N, B`` for
    a Frenet frame, ``T, N₁, N₂`` for a Bishop frame (docs/method.md's symbols)."""
    return ("T", "N₁", "N₂") if frame.lower() == "bishop" else ("T", "N", "B")


#: B-splines of degree 2, 3, 4, 5 as in the paper's Fig. 3.
DEGREE_COLORS: dict[int, str] = {2: "blue", 3: "red", 4: "magenta", 5: "cyan"}
PATH_COLOR = "tab:blue"
POLYGON_STYLE: dict[str, Any] = {"color": "0.35", "ls": "--", "lw": 0.9}
KNOT_LINE_STYLE: dict[str, Any] = {"color": "0.5", "ls": ":", "lw": 0.9, "zorder": 0}

#: The arrays of ``trajectory.npz`` (docs/results.md) that run figures read, and their shapes
#: after the sample axis; ``"n_q"`` and ``"n_z"`` stand for the robot's sizes.
TRAJECTORY_SHAPES: dict[str, tuple[int | str, ...]] = {
    "t": (),
    "q": ("n_q",),
    "z": ("n_z",),
    "controls": ("n_z",),
    "z_ref": ("n_z",),
    "d": (3,),
    "d_des": (3,),
    "path_param": (),
    "p": (3,),
    "r": (3,),
    "S": (3, 3),
    "curvature": (),
    "torsion": (),
}


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches with constrained layout."""
    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def run_title(scenario_name: str, what: str) -> str:
    """``"<scenario> — <what>"``, or just ``what`` without a scenario name."""
    return f"{scenario_name} — {what}" if scenario_name else what


def load_trajectory(
    traj: Mapping[str, Any], sizes: tuple[int, int] | None = None
) -> dict[str, np.ndarray]:
    """Check and convert a trajectory mapping to float arrays.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        The arrays of ``trajectory.npz`` (a dict or an open ``np.load`` file). Extra keys
        are kept as they are.
    sizes : (int, int), optional
        The robot's ``(n_q, n_z)`` (``model.n_q, model.n_z``). Without them they are read
        off ``q`` and ``z``, and only checked for agreement between the arrays.

    Returns
    -------
    dict[str, numpy.ndarray]
        The arrays of :data:`TRAJECTORY_SHAPES` as float64, all with the same first
        dimension N >= 1.

    Raises
    ------
    ValueError
        When an array is missing or has the wrong shape.
    """
    out: dict[str, np.ndarray] = {}
    missing = [k for k in TRAJECTORY_SHAPES if k not in traj]
    if missing:
        raise ValueError(f"trajectory is missing arrays: {', '.join(missing)}")
    n = int(np.asarray(traj["t"]).shape[0]) if np.ndim(traj["t"]) == 1 else -1
    if n < 1:
        raise ValueError("trajectory 't' must be a non-empty 1-D array")
    named: dict[str, int | str]
    if sizes is None:
        # A 1-D q or z then fails below against the size's name.
        named = {
            f"n_{k}": np.shape(traj[k])[1] if np.ndim(traj[k]) == 2 else f"n_{k}"
            for k in ("q", "z")
        }
    else:
        named = {"n_q": int(sizes[0]), "n_z": int(sizes[1])}
    for key, tail in TRAJECTORY_SHAPES.items():
        arr = np.asarray(traj[key], dtype=float)
        shape = (n, *(named.get(d, d) if isinstance(d, str) else d for d in tail))
        if arr.shape != shape:
            robot_sized = any(isinstance(d, str) for d in tail)
            hint = " (the model's n_q, n_z)" if sizes is not None and robot_sized else ""
            raise ValueError(f"trajectory '{key}' has shape {arr.shape}, expected {shape}{hint}")
        out[key] = arr
    for key in traj:
        if key not in out:
            out[key] = np.asarray(traj[key])
    return out


def set_3d_box(
    ax: Any, points: np.ndarray, *, pad: float = 0.05, min_frac: float = 0.2, zoom: float = 1.15
) -> None:
    """Limits around ``points`` (M,3) and a box aspect proportional to the data ranges.

    Equal scaling on every axis, except that a nearly flat direction is given at least
    ``min_frac`` of the largest range so the box is not squashed to a sheet. ``zoom``
    enlarges the box inside its axes: mplot3d's default leaves wide margins, which a
    flat scene turns into a band of white above and below.

    Parameters
    ----------
    ax
        A 3D axes.
    points
        Everything the box must contain, shape (M, 3).
    pad
        Margin on each side, as a fraction of the range.
    min_frac
        Smallest range of an axis, as a fraction of the largest one.
    zoom
        Passed to ``set_box_aspect``.
    """
    lo = points.min(axis=0)
    hi = points.max(axis=0)
    span = hi - lo
    big = max(float(span.max()), 1e-3)
    span = np.maximum(span, min_frac * big)
    mid = 0.5 * (lo + hi)
    half = 0.5 * span * (1.0 + 2.0 * pad)
    ax.set_xlim(mid[0] - half[0], mid[0] + half[0])
    ax.set_ylim(mid[1] - half[1], mid[1] + half[1])
    ax.set_zlim(mid[2] - half[2], mid[2] + half[2])
    ax.set_box_aspect(tuple(half / half.max()), zoom=zoom)


def label_3d(ax: Any) -> None:
    """Name the axes of a 3D scene in metres, with small tick labels."""
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.tick_params(labelsize=8)


def save_figure(
    fig: Figure, out: str | os.PathLike[str], dpi: float = DPI, *, tight: bool = False
) -> Path:
    """Write ``fig`` atomically (temp file in the same directory, then rename).

    A reader, or a run interrupted half way, never sees a truncated file: the destination
    is replaced only once the new file is complete, and on any error the temporary file
    is removed and an existing destination is left untouched. The figure's artists are
    released afterwards.

    Parameters
    ----------
    fig
        The figure.
    out
        Target path; its suffix selects the format (PNG without one). Its directory is
        created if missing.
    dpi
        Resolution.
    tight
        Trim the white margins (``bbox_inches="tight"``): mplot3d leaves wide ones, and
        a zoomed 3D box pushes its axis labels past the figure's edge without this.

    Returns
    -------
    pathlib.Path
        ``out``.
    """
    out = Path(out)
    fmt = out.suffix.lstrip(".").lower() or "png"
    extra: dict[str, Any] = {"bbox_inches": "tight", "pad_inches": 0.08} if tight else {}
    try:
        with atomic_path(out, suffix=out.suffix or ".png") as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi, **extra)
    finally:
        fig.clear()
    return out
