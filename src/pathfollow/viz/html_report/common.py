"""What the run report and the sweep report share: the page around them, the inlined
plotly bundle, JSON for ``<script>`` elements, number formatting, min/max decimation of a
curve, the robust y range of an input panel, and what a folder holds."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from string import Template
from typing import Any

import numpy as np

from pathfollow.errors import InputError, PathfollowError
from pathfollow.sim.trajectory_analysis import robust_range

REPORT_NAME = "report.html"


def asset_text(name: str) -> str:
    """The text of ``assets/<name>`` (package data: the page template, the scripts)."""
    return resources.files(__package__).joinpath("assets", name).read_text(encoding="utf-8")


def page_html(title: str, body: str) -> str:
    """The whole page: ``assets/page.html`` (its style sheet) around ``body``.

    ``title`` and ``body`` are HTML already (the callers escape what they embed).
    """
    return Template(asset_text("page.html")).substitute(title=title, body=body)


def report_available() -> bool:
    """True when plotly (the ``[report]`` extra) is installed: the runs and sweeps then
    write ``report.html`` beside their results."""
    import importlib.util

    return importlib.util.find_spec("plotly") is not None


def _plotly() -> Any:
    try:
        import plotly
        import plotly.graph_objects
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise PathfollowError(
            "the HTML report needs plotly: pip install 'pathfollow[report]'"
        ) from exc
    return plotly


def _bundle_script() -> str:
    """The plotly.js bundle as one inline ``<script>``: the page then needs no network."""
    from plotly.offline import get_plotlyjs

    return f'<script type="text/javascript">{get_plotlyjs()}</script>'


def _script_json(data: Any) -> str:
    """JSON safe inside a ``<script>`` element (no ``</`` to close it early)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return text.replace("</", "<\\/")


def _finite_list(values: np.ndarray, digits: int = 6) -> list[float | None]:
    """Floats rounded to ``digits`` significant digits (the page's size), NaN/inf as null."""
    out: list[float | None] = []
    for v in np.asarray(values, dtype=float).ravel().tolist():
        out.append(float(f"{v:.{digits}g}") if math.isfinite(v) else None)
    return out


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else "–"
    if value is None:
        return "–"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _minmax_decimate(t: np.ndarray, y: np.ndarray, points: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ``points`` samples of ``y(t)``: each bin's minimum and maximum, in time order.

    A plain stride would drop the one-sample spikes the paper is about (control jumps at
    the knots); keeping both extremes of every bin draws the same envelope.
    """
    n = t.size
    if n <= points:
        return t, y
    bins = np.array_split(np.arange(n), max(1, points // 2))
    keep: list[int] = []
    for b in bins:
        seg = y[b]
        if not np.any(np.isfinite(seg)):
            keep.append(int(b[0]))
            continue
        i, j = int(b[np.nanargmin(seg)]), int(b[np.nanargmax(seg)])
        keep += sorted({i, j})
    idx = np.asarray(keep)
    return t[idx], y[idx]


def _robust_range(
    t: np.ndarray, y: np.ndarray, names: Sequence[str], unit: str
) -> tuple[float, float, str]:
    """y limits of an input panel, and a note naming the initial peaks they cut off.

    The start (a step of the reference, the approach) can demand ten times what the rest
    of the run does; a panel scaled to it shows the knot spikes as a flat line. Like the
    run figures, the limits then follow the samples after the first second (or tenth of
    the run); double-clicking the panel autoscales to everything.
    """
    rows = np.all(np.isfinite(y), axis=1) if y.ndim == 2 else np.isfinite(y)
    finite = y[rows]
    if finite.size == 0:
        return -1.0, 1.0, ""
    limits = robust_range(t[rows], finite, t[0] + min(1.0, 0.1 * float(t[-1] - t[0])), margin=0.05)
    if limits is None:
        return float(finite.min()), float(finite.max()), ""
    lo, hi = limits
    # One line: the largest peak cut off, and how many inputs have one.
    out = np.abs(np.where((y > hi) | (y < lo), y, 0.0))
    cut = [j for j in range(y.shape[1]) if np.nanmax(out[:, j]) > 0]
    if not cut:
        return lo, hi, ""
    i, j = np.unravel_index(int(np.nanargmax(out)), out.shape)
    more = f", {len(cut) - 1} more input(s)" if len(cut) > 1 else ""
    text = (
        f"off scale: {names[j]} = {y[i, j]:.3g} {unit} at t = {t[i]:.3g} s{more} "
        "(double-click to autoscale)"
    )
    return lo, hi, text


def folder_kind(folder: str | os.PathLike[str]) -> str | None:
    """What a folder holds: ``"run"``, ``"sweep"`` or None.

    A run folder has ``summary.json`` and a trajectory (``trajectory.npz``, or
    ``trajectory.partial.npz`` for a failed run); a sweep folder has ``sweep.json`` or a
    ``rows/`` dataset of Parquet files.
    """
    f = Path(folder)
    if not f.is_dir():
        return None
    if (f / "summary.json").is_file() and any(
        (f / name).is_file() for name in ("trajectory.npz", "trajectory.partial.npz")
    ):
        return "run"
    if (f / "sweep.json").is_file() or any((f / "rows").glob("part-*.parquet")):
        return "sweep"
    return None


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError("DIR", f"cannot read '{path}': {exc}") from None
    if not isinstance(data, dict):
        raise InputError("DIR", f"'{path}' is not a JSON object")
    return data
