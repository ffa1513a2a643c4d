"""What a finished sweep says: counts, the best variant, and the sample-time boundary.

For a sweep over ``controller.sample_time`` the summary finds, for each combination of
the other axes, the largest stable sample time (the largest ``Ts`` below which every swept
``Ts`` completed) and sets it against the bound ``2 lambda_min(Q*(q0)) / max(K_d)`` of
:func:`pathfollow.runner.prepare` (``setup.ts_bound``, the row's ``ts_bound``); the
figure ``sample-time.png`` shows the same.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pathfollow.sweep.results import read_rows

if TYPE_CHECKING:
    from pathfollow.sweep.variants import Sweep

TS_KEY = "controller.sample_time"
#: A completed digital run whose path error after the approach exceeds this (m) is not
#: stable: just above the bound the error grows slowly and may not reach
#: ``simulation.max_path_error`` (the divergence test) within the run.
STABLE_PATH_ERROR = 1e-3
#: The metric the best variant minimises (among completed ones).
BEST_BY = "max_path_error_after_approach"


def _rows(folder: Path) -> list[dict[str, Any]]:
    return read_rows(folder).to_pylist()


def _group_key(row: dict[str, Any], axes: tuple[str, ...]) -> str:
    return json.dumps({k: row.get(k) for k in axes if k != TS_KEY}, sort_keys=True)


def _stable(row: dict[str, Any]) -> bool:
    """Completed, with a path error after the approach within :data:`STABLE_PATH_ERROR`."""
    err = row.get(BEST_BY)
    return row["status"] == "completed" and (err is None or err <= STABLE_PATH_ERROR)


def sample_time_boundary(rows: list[dict[str, Any]], axes: tuple[str, ...]) -> list[dict]:
    """Per combination of the other axes: the largest stable ``Ts`` against the bound.

    Returns
    -------
    list of dict
        ``others`` (the other axes' values), ``largest_stable_ts`` (s: every swept ``Ts``
        up to it completed with a path error after the approach of at most
        :data:`STABLE_PATH_ERROR`; None when the smallest did not), ``smallest_unstable_ts``
        (s, or None), ``ts_bound`` (s), ``ratio`` (largest stable over the bound),
        ``completed`` and ``unstable`` (counts: completed runs, and the others),
        ``largest_completed_ts`` (which may lie above the boundary: a slowly growing
        error can last the run).
    """
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        if row.get(TS_KEY) is not None:
            groups.setdefault(_group_key(row, axes), []).append(row)
    out = []
    for key, members in groups.items():
        members.sort(key=lambda r: float(r[TS_KEY]))
        stable, unstable = None, None
        for r in members:
            if _stable(r):
                if unstable is None:
                    stable = float(r[TS_KEY])
            elif unstable is None:
                unstable = float(r[TS_KEY])
        bounds = [r["ts_bound"] for r in members if r.get("ts_bound") is not None]
        bound = float(bounds[0]) if bounds else None
        completed = [float(r[TS_KEY]) for r in members if r["status"] == "completed"]
        out.append(
            {
                "others": json.loads(key),
                "largest_stable_ts": stable,
                "smallest_unstable_ts": unstable,
                "ts_bound": bound,
                "ratio": stable / bound if stable is not None and bound else None,
                "completed": len(completed),
                "unstable": len(members) - len(completed),
                "largest_completed_ts": max(completed) if completed else None,
            }
        )
    return out


def sweep_summary(sweep: Sweep, folder: Path) -> dict[str, Any]:
    """``sweep.json``'s ``summary``: counts by status, the best completed variant by
    :data:`BEST_BY`, and for a sample-time sweep its boundary (also drawn as
    ``sample-time.png``)."""
    rows = _rows(folder)
    summary: dict[str, Any] = {"rows": len(rows)}
    done = [r for r in rows if r["status"] == "completed" and r.get(BEST_BY) is not None]
    if done:
        best = min(done, key=lambda r: r[BEST_BY])
        summary["best"] = {
            "variant": best["variant"],
            "values": {k: best.get(k) for k in sweep.axes},
            BEST_BY: best[BEST_BY],
        }
    if TS_KEY in sweep.axes and rows:
        summary["sample_time"] = sample_time_boundary(rows, sweep.axes)
        summary["figure"] = str(write_sample_time_figure(rows, sweep.axes, folder))
    return summary


def write_sample_time_figure(rows: list[dict[str, Any]], axes: tuple[str, ...], folder: Path):
    """``sample-time.png``: path error (completed) and failure time (not) against ``Ts``,
    with the bound and the largest stable ``Ts`` marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pathfollow.sim.io import write_with_atomic

    fig, (ax_err, ax_fail) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True)
    boundaries = sample_time_boundary(rows, axes)
    for i, b in enumerate(boundaries):
        key = json.dumps(b["others"], sort_keys=True)
        members = sorted(
            (r for r in rows if r.get(TS_KEY) is not None and _group_key(r, axes) == key),
            key=lambda r: r[TS_KEY],
        )
        label = ", ".join(f"{k} = {v}" for k, v in b["others"].items()) or None
        ok = [r for r in members if r["status"] == "completed"]
        bad = [r for r in members if r["status"] != "completed"]
        color = f"C{i % 10}"
        ax_err.semilogy(
            [r[TS_KEY] * 1e3 for r in ok],
            [max(r.get(BEST_BY) or math.nan, 1e-16) for r in ok],
            "o-",
            color=color,
            label=label,
        )
        ax_fail.plot(
            [r[TS_KEY] * 1e3 for r in bad],
            [r.get("t_fail") if r.get("t_fail") is not None else math.nan for r in bad],
            "x",
            color=color,
            markersize=8,
        )
        for ax in (ax_err, ax_fail):
            if b["ts_bound"] is not None:
                ax.axvline(b["ts_bound"] * 1e3, color=color, linestyle="--", linewidth=1)
            if b["largest_stable_ts"] is not None:
                ax.axvline(b["largest_stable_ts"] * 1e3, color=color, linestyle=":", linewidth=1)
    ax_err.axhline(STABLE_PATH_ERROR, color="0.5", linewidth=0.8)
    first = boundaries[0] if boundaries else {}
    title = "digital controller: stability against the sample time"
    if first.get("ts_bound") and first.get("largest_stable_ts"):
        title += (
            f"\nlargest stable Ts = {first['largest_stable_ts'] * 1e3:.3g} ms, "
            f"bound 2 λ_min(Q*)/k_d = {first['ts_bound'] * 1e3:.3g} ms "
            f"(×{first['ratio']:.2f})"
        )
    ax_err.set_title(title, fontsize=10)
    ax_err.set_ylabel("max |d - d_d| after the approach (m)")
    ax_fail.set_ylabel("time of divergence (s)")
    ax_fail.set_xlabel("Ts (ms)   -- bound 2 λ_min(Q*(q0))/k_d   ··· largest stable Ts")
    if any(b["others"] for b in boundaries):
        ax_err.legend(fontsize=8)
    for ax in (ax_err, ax_fail):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    target = folder / "sample-time.png"
    try:
        write_with_atomic(target, lambda fh: fig.savefig(fh, format="png", dpi=120))
    finally:
        plt.close(fig)
    return target
