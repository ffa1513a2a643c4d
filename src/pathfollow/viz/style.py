"""Shared look of the path figures, and the one way they are written to disk.

Figures are :class:`matplotlib.figure.Figure` objects built without pyplot: PNG output goes
through the Agg canvas, no GUI backend is ever selected and there is no global figure
registry to leak into.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from pathfollow.sim.io import atomic_path

DPI = 130
#: T, N, B arrows (the Frenet frame's usual colours; Bishop: T, N1, N2).
FRAME_COLORS: tuple[str, str, str] = ("tab:red", "tab:green", "tab:blue")
#: B-splines of degree 2, 3, 4, 5 as in the paper's Fig. 3.
DEGREE_COLORS: dict[int, str] = {2: "blue", 3: "red", 4: "magenta", 5: "cyan"}
PATH_COLOR = "tab:blue"
POLYGON_STYLE: dict[str, Any] = {"color": "0.35", "ls": "--", "lw": 0.9}
KNOT_LINE_STYLE: dict[str, Any] = {"color": "0.5", "ls": ":", "lw": 0.9, "zorder": 0}


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches with constrained layout."""
    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def save_figure(fig: Figure, out: str | os.PathLike[str], dpi: float = DPI) -> Path:
    """Write ``fig`` as PNG atomically (temp file in the same directory, then rename).

    A reader, or a run interrupted half way, never sees a truncated file. The figure's
    artists are released afterwards.

    Parameters
    ----------
    fig
        The figure.
    out
        Target ``.png`` path; its directory is created if missing.
    dpi
        Resolution.

    Returns
    -------
    pathlib.Path
        ``out``.
    """
    out = Path(out)
    try:
        with atomic_path(out, suffix=".png") as tmp:
            fig.savefig(tmp, format="png", dpi=dpi)
    finally:
        fig.clear()
    return out
