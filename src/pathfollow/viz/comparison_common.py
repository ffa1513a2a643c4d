"""What the comparison figures share: one style per run, panel grids, log scales, errors.

Every run keeps its colour and line style in every panel of a figure (:data:`RUN_STYLES`,
:func:`run_style`); the per-input and per-joint panels wrap after :data:`MAX_COLS`
(:func:`panel_grid`); log panels get a range that one sample at a zero crossing does not
set (:func:`log_limits`); and :func:`path_error_envelopes` draws each run's path error as
its maximum over short windows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes

from pathfollow.sim.trajectory_analysis import window_maxima

__all__ = [
    "ENVELOPE_WINDOWS",
    "ERROR_FLOOR",
    "MAX_COLS",
    "RUN_STYLES",
    "log_limits",
    "panel_grid",
    "path_error_envelopes",
    "run_style",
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
MAX_COLS = 5
# Log panels go no lower than this fraction of their peak: where an input crosses zero
# its |u| plunges for one sample, which would otherwise set the scale.
_LOG_DEPTH = 1e-5
# |d - d_des| below this is float64 rounding, not a signal.
ERROR_FLOOR = 1e-16
# The path error is drawn as its maximum over this many windows of the run.
ENVELOPE_WINDOWS = 300


def run_style(k: int) -> tuple[str, Any]:
    return RUN_STYLES[k % len(RUN_STYLES)]


def panel_grid(sub: Any, n: int) -> list[Axes]:
    """``n`` axes in rows of at most :data:`MAX_COLS`, sharing x; the spare cells hidden."""
    ncols = min(max(n, 1), MAX_COLS)
    nrows = -(-n // ncols)
    axs = np.atleast_1d(sub.subplots(nrows, ncols, sharex=True, squeeze=False)).ravel()
    for ax in axs[n:]:
        ax.set_visible(False)
    return list(axs[:n])


def log_limits(ax: Axes, curves: Sequence[np.ndarray]) -> None:
    """A log y-range from a little above the largest value down to a robust bottom."""
    values = np.concatenate([np.ravel(c) for c in curves])
    values = values[np.isfinite(values) & (values > 0)]
    if values.size == 0:
        return
    top = float(values.max())
    bottom = max(top * _LOG_DEPTH, float(np.percentile(values, 1.0)) / 3.0)
    ax.set_ylim(bottom, top * 3.0)


def path_error_envelopes(ax, runs, styles, labels, window: float, letter: str) -> None:
    """Panel ``letter``: each run's ``|d - d_d|`` as its maximum over windows of ``window``
    seconds, on a log scale (near the solver's tolerance the raw error flickers by decades
    from sample to sample)."""
    envelopes = []
    for key, tr in runs.items():
        color, ls = styles[key]
        err = np.maximum(np.linalg.norm(tr["d"] - tr["d_des"], axis=1), ERROR_FLOOR)
        te, env = window_maxima(tr["t"], err, window)
        envelopes.append(env)
        ax.semilogy(te, env, color=color, ls=ls, lw=1.2, label=labels[key])
    log_limits(ax, envelopes)
    ax.set_ylabel(r"$|d - d_d|$ [m]")
    ax.set_title(
        f"({letter}) path error (log scale; maximum over windows of {window:.2g} s)",
        loc="left",
        fontsize=10,
    )
