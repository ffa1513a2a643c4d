"""``pathfollow paper``: the paper's whole study, its figures, and report.md.

Runs ``paper-k3`` (C2 path) and ``paper-k4`` (C3 path), plus the offset scenarios that
show where the knot spikes really come from when they are shipped, writes Fig. 3 and every
run figure, and tables the headline numbers beside the paper's claims.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from pathfollow import __version__
from pathfollow.sim.io import write_text_atomic

PAPER_CASES: tuple[str, ...] = ("paper-k3", "paper-k4")


def _g(x: Any, fmt: str = ".3g") -> str:
    if x is None:
        return "–"
    if isinstance(x, (list, tuple)):
        return ", ".join(_g(v, fmt) for v in x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return format(v, fmt) if np.isfinite(v) else "–"


def _case_rows(summaries: dict[str, dict[str, Any]]) -> list[str]:
    head = "| quantity | " + " | ".join(summaries) + " | the paper says |"
    rows = [head, "|" + "---|" * (len(summaries) + 2)]

    def row(label: str, fn, claim: str) -> None:
        rows.append(
            f"| {label} | " + " | ".join(fn(s) for s in summaries.values()) + f" | {claim} |"
        )

    row(
        "path continuity at the knots",
        lambda s: "C" + _g(min(s["path"]["continuity_at_knots"])),
        "C2 for k=3, C3 for k=4",
    )
    row("knots (u)", lambda s: _g(s["path"]["knots"]), "uniform simple knots on [0, 20]")
    row(
        "max ‖d − d_d‖ after the approach [m]",
        lambda s: _g(s["max_path_error_after_approach"]),
        'errors "below sensor precision"',
    )
    row("final ‖d − d_d‖ [m]", lambda s: _g(s["final_path_error"]), "path followed correctly")
    row(
        "max ‖z − z_ref‖ after 1 s",
        lambda s: _g(s["max_velocity_error_after_1s"]),
        "low velocity errors",
    )
    row(
        "max |u| after 1 s (τ_R, τ_L, τ_1, f_2, τ_3)",
        lambda s: _g(s["max_abs_control_after_1s"]),
        "k=3: unachievable peaks at knots; k=4: achievable",
    )
    row("max |u| over the run", lambda s: _g(s["max_abs_control"]), "–")
    row("control jump at each knot", lambda s: _g(s["knot_control_jump"]), "k=3: spikes at knots")
    row(
        "Lyapunov residual (median / max)",
        lambda s: _g(s["lyapunov_residual"]["median"]) + " / " + _g(s["lyapunov_residual"]["max"]),
        "V̇ = −e_zᵀ K_d e_z (eq. 31)",
    )
    row("solver steps", lambda s: str(s["solver"].get("num_steps", "–")), "–")
    row("wall time [s]", lambda s: _g(s["wall_time_s"]), "–")
    return rows


def write_paper_report(
    out: Path, animation: bool = True, console: Console | None = None
) -> dict[str, dict[str, Any]]:
    """Run the paper's cases into ``out/<case>/``, write Fig. 3 and ``out/report.md``.

    Returns
    -------
    dict
        Case name -> its ``summary.json`` content.
    """
    from pathfollow.cli.run_cmd import run_one
    from pathfollow.scenario import builtin_names
    from pathfollow.viz.path_figures import orders_figure

    console = console or Console(stderr=True)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    orders_figure(out / "fig3-bspline-orders.png")
    summaries: dict[str, dict[str, Any]] = {}
    cases = list(PAPER_CASES)
    for i, name in enumerate(cases, 1):
        console.print(f"[bold]paper[/] {i}/{len(cases)}: {name}")
        result = run_one(name, out / name, figures=True, animation=animation)
        summaries[name] = result.summary
    study = None
    if "paper-k3-offset" in builtin_names():
        from pathfollow.study import knot_spike_study

        console.print("[bold]paper[/]: knot-spike study")
        study = knot_spike_study(out / "knot-spikes", console=console)
    render_paper_report(out, summaries, study, animation, time.perf_counter() - t0)
    return summaries


def render_paper_report(
    out: Path,
    summaries: dict[str, dict[str, Any]],
    study: dict[str, Any] | None,
    animation: bool,
    wall_time: float,
) -> Path:
    """Write ``out/report.md`` from the cases' summaries and the study's result."""
    lines = [
        "# Dyba & Frego 2024 reproduced with pathfollow",
        "",
        f"pathfollow {__version__}; command `pathfollow paper --out {out}`; "
        f"total wall time {wall_time:.0f} s.",
        "",
        "Path: the paper's eight control points on u ∈ [0, 20], clamped uniform knots; "
        "robot: unicycle + RPR arm (reference-robot.md); gains K_k = 50, K_d = 500; "
        "u̇ = 0.5, approach over 5 s (quintic); continuous controller with the exact ż_ref.",
        "",
        "## Headline numbers beside the paper's claims",
        "",
        *_case_rows(summaries),
        "",
        "## What the runs show",
        "",
        _findings(summaries),
        "",
        "## Figures",
        "",
        "- Fig. 3 (B-splines of degree 2–5 on one polygon and their curvature): "
        "![](fig3-bspline-orders.png)",
    ]
    fig_map = [
        ("path-3d.png", "Fig. 5a/10a: desired vs performed path"),
        ("frames.png", "Fig. 5b/10b: the frame along the path"),
        ("reference.png", "Fig. 6/13: d_d and z_ref"),
        ("errors.png", "Fig. 7/14: e_d and e_z"),
        ("curvature-torsion.png", "Fig. 8/11: curvature and torsion"),
        ("controls.png", "Fig. 9/15: controls"),
        ("controls-knots.png", "Fig. 9b: controls zoomed at each knot"),
        ("robot-snapshots.png", "Fig. 12: the robot along the path"),
    ]
    for name in summaries:
        lines.append(
            f"- **{name}**: "
            + ", ".join(f"[{cap}]({name}/figures/{f})" for f, cap in fig_map)
            + (f", [animation]({name}/animation.gif)" if animation else "")
        )
    if study is not None:
        lines += ["", "## Where the knot spikes come from", "", study["markdown"]]
    return write_text_atomic(out / "report.md", "\n".join(lines) + "\n")


def _findings(summaries: dict[str, dict[str, Any]]) -> str:
    parts = []
    for name, s in summaries.items():
        jumps = [j for j in s["knot_control_jump"] if j is not None and np.isfinite(j)]
        parts.append(
            f"- {name}: after the approach the end effector stays within "
            f"{_g(s['max_path_error_after_approach'])} m of the desired position; the largest "
            f"control jump across a knot is {_g(max(jumps) if jumps else float('nan'))} "
            f"(N·m or N); the largest control after 1 s is "
            f"{_g(max(s['max_abs_control_after_1s']) if s['max_abs_control_after_1s'] else None)}."
        )
    parts.append(
        "- With the exact ż_ref and the end effector on the path (d = 0), the torsion jump of "
        "the C2 path enters the law only through τ·d₂ and τ·d₃ in F, so the controls of "
        "paper-k3 stay continuous at the knots. The paper's spikes need d ≠ 0 at a knot "
        "(an offset, a slow approach, a disturbance) or a numerically differentiated z_ref; "
        "the knot-spike study below (when present) measures both."
    )
    return "\n".join(parts)
