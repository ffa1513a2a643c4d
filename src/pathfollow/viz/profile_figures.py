"""The speed profile compared: a scenario unlimited, governed, and with profile + governor."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from pathfollow.sim.trajectory_analysis import arrival_time, demand_ratios
from pathfollow.viz.style import DPI, save_figure

#: Colour and line style per run, in the order the runs are given.
_STYLES = (("tab:gray", "-"), ("tab:orange", "--"), ("tab:blue", "-"))


def _rate(tr: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(u, udot)`` of a run from its saved path parameter (central differences)."""
    t, u = np.asarray(tr["t"], float), np.asarray(tr["path_param"], float)
    return u, np.gradient(u, t)


def speed_profile_figure(
    runs: Mapping[str, Mapping[str, Any]],
    *,
    effort_limits: np.ndarray,
    out: str | os.PathLike[str],
    planned: tuple[np.ndarray, np.ndarray] | None = None,
    margins: Mapping[str, float] | None = None,
    path_end: float | None = None,
    scenario_name: str = "",
    dpi: float = DPI,
) -> Path:
    """Three panels: the path rate along the path, the largest demand / limit, the path error.

    (a) ``udot`` against ``u`` of every run, and the planned profile ``P(u)`` (black,
    dashed); (b) ``max_i |u_i| / limit_i`` of the demanded inputs over time, with the margins
    and the limit, each run's arrival marked; (c) ``|d - d_des|`` over time, log scale.

    Parameters
    ----------
    runs : Mapping[str, Mapping[str, array_like]]
        Legend label -> trajectory arrays (``t``, ``path_param``, ``controls``, ``d``,
        ``d_des``; ``controls_demanded`` where present), at most three.
    effort_limits : numpy.ndarray, shape (n_z,)
        Limits every run is measured against (``inf``: unlimited input).
    out : path-like
        The PNG to write.
    planned : (numpy.ndarray, numpy.ndarray), optional
        The plan's grid ``u`` and rate ``P(u)``, both shape (N,).
    margins : Mapping[str, float], optional
        Label -> margin drawn in (b), e.g. ``{"profile": 0.8, "governor": 0.9}``.
    path_end : float, optional
        Where arrival times are taken (default: the smallest of the runs' largest ``u``).
    scenario_name : str
        Put in the title.
    dpi : float

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ValueError
        With no run or more than three.
    """
    if not runs or len(runs) > len(_STYLES):
        raise ValueError(f"needs 1 to {len(_STYLES)} runs, got {len(runs)}")
    limits = np.asarray(effort_limits, float)
    end = (
        min(float(np.max(tr["path_param"])) for tr in runs.values())
        if path_end is None
        else float(path_end)
    )
    fig = Figure(figsize=(10.5, 9.5), layout="constrained")
    ax_v, ax_r, ax_e = fig.subplots(3, 1)
    for (label, tr), (color, ls) in zip(runs.items(), _STYLES, strict=False):
        u, ud = _rate(tr)
        ax_v.plot(u, ud, color=color, ls=ls, lw=1.3, label=label)
        t = np.asarray(tr["t"], float)
        worst = demand_ratios(tr, limits).max(axis=1)
        t_arr = arrival_time(t, np.asarray(tr["path_param"], float), end)
        arr = "" if t_arr is None else f", arrival {t_arr:.4g} s"
        ax_r.plot(
            t, worst, color=color, ls=ls, lw=1.2, label=f"{label}: peak {worst.max():.3g}{arr}"
        )
        if t_arr is not None:
            ax_r.axvline(t_arr, color=color, ls=":", lw=1.0)
        err = np.linalg.norm(np.asarray(tr["d"]) - np.asarray(tr["d_des"]), axis=1)
        ax_e.semilogy(t, np.maximum(err, 1e-12), color=color, ls=ls, lw=1.1, label=label)
    if planned is not None:
        ax_v.plot(planned[0], planned[1], color="black", ls=(0, (4, 2)), lw=1.2,
                  label="planned profile $P(u)$")  # fmt: skip
    ax_v.set_xlabel("path parameter $u$")
    ax_v.set_ylabel(r"$\dot u$ (1/s)")
    ax_v.set_title("(a) path rate along the path", loc="left", fontsize=10)
    ax_v.legend(fontsize=8, loc="lower left")
    for (name, m), ls in zip((margins or {}).items(), ("-.", (0, (1, 1))), strict=False):
        ax_r.axhline(m, color="tab:green", ls=ls, lw=1.0, label=f"{name} margin {m:g}")
    ax_r.axhline(1.0, color="tab:red", lw=1.0, label="limit")
    ax_r.set_ylabel(r"$\max_i |u_i| / u_{i,max}$")
    ax_r.set_xlabel("t (s)")
    ax_r.set_title("(b) largest demand relative to its limit", loc="left", fontsize=10)
    ax_r.legend(fontsize=8, loc="upper left")
    ax_e.set_xlabel("t (s)")
    ax_e.set_ylabel(r"$|d - d_{des}|$ (m)")
    ax_e.set_title("(c) path error", loc="left", fontsize=10)
    ax_e.legend(fontsize=8, loc="upper right")
    title = "speed profile (TOPP-RA) vs reactive governor vs unlimited"
    fig.suptitle(f"{scenario_name}: {title}" if scenario_name else title, fontsize=11)
    return save_figure(fig, out, dpi)
