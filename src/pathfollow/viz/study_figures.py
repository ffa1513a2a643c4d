"""The knot-spike study's figure: knot control jump against offset and against Ts."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pathfollow.viz.style import new_figure, save_figure

CASE_STYLE = {
    "Frenet k=3": {"color": "tab:red", "marker": "o"},
    "Frenet k=4": {"color": "tab:blue", "marker": "s"},
    "Bishop k=3": {"color": "tab:green", "marker": "^"},
}


def knot_spike_figure(rows: list[dict], out: str | os.PathLike[str]) -> Path:
    """(a) knot jump vs offset |d| (continuous, exact zdot_ref); (b) vs Ts (digital).

    Parameters
    ----------
    rows
        The study's rows (``case``, ``controller``, ``offset_m``, ``sample_time_s``,
        ``knot_jump``, ``completed``).
    out
        PNG path.
    """
    fig = new_figure(11.0, 4.3)
    ax_a, ax_b = fig.subplots(1, 2)
    floor = 1e-6
    for case, style in CASE_STYLE.items():
        cont = [
            r
            for r in rows
            if r["case"] == case and r["sample_time_s"] == 0.0 and r.get("kd_scale", 1.0) == 1.0
        ]
        if cont:
            x = [r["offset_m"] for r in cont]
            y = [max(r["knot_jump"], floor) for r in cont]
            ax_a.plot(x, y, label=case, lw=1.6, ms=6, **style)
        dig = [r for r in rows if r["case"] == case and r["sample_time_s"] > 0 and r["completed"]]
        if dig:
            x = [r["sample_time_s"] * 1e6 for r in dig]
            y = [max(r["knot_jump"], floor) for r in dig]
            ax_b.loglog(x, y, label=case, lw=1.6, ms=6, **style)
    ax_a.set_yscale("log")
    ax_a.set_xlabel("desired offset ‖d‖ from the path [m]")
    ax_a.set_ylabel("control jump at the first knot [N·m or N]")
    ax_a.set_title("(a) continuous controller, exact ż_ref")
    ax_a.grid(True, which="both", alpha=0.3)
    ax_a.legend()
    ref = [
        r for r in rows if r["case"] == "Frenet k=3" and r["sample_time_s"] > 0 and r["completed"]
    ]
    if len(ref) >= 2:
        ts = np.array([r["sample_time_s"] * 1e6 for r in ref])
        j0 = ref[0]["knot_jump"] * ts[0]
        ax_b.loglog(ts, j0 / ts, color="0.4", ls="--", lw=1.0, label="∝ 1/Ts")
    offset = next((r["offset_m"] for r in rows if r["sample_time_s"] > 0), None)
    ax_b.set_xlabel("controller sample time Ts [µs]")
    ax_b.set_ylabel("control jump at the first knot [N·m or N]")
    ax_b.set_title(
        "(b) digital controller, backward-difference ż_ref"
        + (f", ‖d‖ = {offset:g} m" if offset is not None else "")
    )
    ax_b.grid(True, which="both", alpha=0.3)
    ax_b.legend()
    fig.suptitle("Where the knot spikes come from")
    return save_figure(fig, out)
