"""report.md of ``pathfollow paper``: the headline numbers beside the paper's claims.

:func:`write_report_md` writes it from the cases' summaries and the studies' results:
the table of each case's numbers, the *Checks* table
(:mod:`pathfollow.studies.paper_checks`), what the runs show, links to every figure, and
each study's own section with its links re-targeted to the study's folder.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from pathfollow import __version__
from pathfollow.sim.io import write_text_atomic
from pathfollow.studies.paper_checks import paper_checks, render_checks
from pathfollow.studies.paper_layout import (
    KNOT_SPIKE_FOLDER,
    ORDERS_FIGURE,
    ROBUSTNESS_FOLDER,
    TORQUE_FOLDER,
)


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


#: Plain names of quantities written with Greek letters in the report (``tau_R`` -> τ_R).
_GREEK = {"tau": "τ", "omega": "ω", "theta": "θ", "psi": "ψ", "phi": "φ"}
_GREEK_PREFIX = re.compile(r"^(" + "|".join(_GREEK) + r")(?=_|$)")


def unicode_name(name: str) -> str:
    """A plain label (``model.labels``) as the report writes it: ``"tau_R"`` -> ``"τ_R"``."""
    return _GREEK_PREFIX.sub(lambda m: _GREEK[m.group(1)], name)


def control_names(summaries: Mapping[str, Mapping[str, Any]]) -> dict[str, tuple[str, ...]]:
    """Each case's input names ``u`` (``model.labels.u``), as its summary records them.

    ``summary.json``'s ``robot.inputs``: the names of the robot that ran, not those of a
    built-in scenario of the same name. Cases whose summary lacks them are left out.
    """
    out: dict[str, tuple[str, ...]] = {}
    for case, s in summaries.items():
        robot = s.get("robot")
        names = robot.get("inputs") if isinstance(robot, Mapping) else None
        if isinstance(names, list) and all(isinstance(n, str) for n in names):
            out[case] = tuple(names)
    return out


def _control_label(summaries: Mapping[str, Any], controls: Mapping[str, Sequence[str]]) -> str:
    """``" (τ_R, τ_L, ...)"`` when every case has the same inputs, else a hint at the order."""
    names = {tuple(controls[c]) for c in summaries if c in controls}
    if len(names) == 1 and all(c in controls for c in summaries):
        return " (" + ", ".join(unicode_name(n) for n in names.pop()) + ")"
    return " (in the order of each robot's u)"


def _case_rows(
    summaries: dict[str, dict[str, Any]], controls: Mapping[str, Sequence[str]] | None = None
) -> list[str]:
    controls = control_names(summaries) if controls is None else controls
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
        "max \\|u\\| after 1 s" + _control_label(summaries, controls),
        lambda s: _g(s["max_abs_control_after_1s"]),
        "k=3: unachievable peaks at knots; k=4: achievable",
    )
    row("max \\|u\\| over the run", lambda s: _g(s["max_abs_control"]), "–")
    row("control jump at each knot", lambda s: _g(s["knot_control_jump"]), "k=3: spikes at knots")
    row(
        "Lyapunov residual (median / max)",
        lambda s: _g(s["lyapunov_residual"]["median"]) + " / " + _g(s["lyapunov_residual"]["max"]),
        "V̇ = −e_zᵀ K_d e_z (eq. 31)",
    )
    row("solver steps", lambda s: str(s["solver"].get("num_steps", "–")), "–")
    row("wall time [s]", lambda s: _g(s["wall_time_s"]), "–")
    return rows


def write_report_md(
    out: Path,
    summaries: dict[str, dict[str, Any]],
    knot_spikes: dict[str, Any] | None,
    animation: bool,
    wall_time: float,
    robustness: dict[str, Any] | None = None,
    controls: Mapping[str, Sequence[str]] | None = None,
    torques: dict[str, Any] | None = None,
) -> Path:
    """Write ``out/report.md`` from the cases' summaries and the study's result.

    Parameters
    ----------
    out
        The report's folder; the cases' results are in ``out/<case>/``, the study's in
        ``out/`` :data:`KNOT_SPIKE_FOLDER`.
    summaries
        Case name -> its ``summary.json`` content.
    knot_spikes
        What :func:`pathfollow.studies.knot_spikes.knot_spike_study` returned, or None.
    animation
        Whether the cases have an ``animation.gif`` to link to.
    wall_time
        Seconds the whole report took (shown in its header).
    robustness
        What :func:`pathfollow.studies.robustness.robustness_study` returned (its results in
        ``out/`` :data:`ROBUSTNESS_FOLDER`), or None.
    controls
        Case name -> the names of its inputs ``u`` (``model.labels.u``), for the tables;
        default: rebuilt from each case's scenario (:func:`control_names`).
    torques
        What :func:`pathfollow.studies.torques.torque_study` returned (its results in
        ``out/`` :data:`TORQUE_FOLDER`), or None.

    Returns
    -------
    pathlib.Path
        ``out/report.md``.
    """
    lines = [
        "# Dyba & Frego 2024 reproduced with pathfollow",
        "",
        f"pathfollow {__version__}; command `pathfollow paper --out {out}`; "
        f"total wall time {wall_time:.0f} s.",
        "",
        "Path: the paper's eight control points on u ∈ [0, 20], clamped uniform knots; "
        "robot: unicycle + RPR arm (docs/robots.md); gains K_k = 50, K_d = 500; "
        "u̇ = 0.5, approach over 5 s (quintic); continuous controller with the exact ż_ref.",
        "",
        "## Headline numbers beside the paper's claims",
        "",
        *_case_rows(summaries, controls),
        "",
        render_checks(
            paper_checks(
                summaries,
                None if knot_spikes is None else knot_spikes["rows"],
                None if robustness is None else robustness["rows"],
                None if torques is None else torques["rows"],
            )
        ),
        "",
        "## What the runs show",
        "",
        _findings(summaries),
        "",
        "## Figures",
        "",
        "- Fig. 3 (B-splines of degree 2–5 on one polygon and their curvature): "
        f"![]({ORDERS_FIGURE})",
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
    if knot_spikes is not None:
        # The study's markdown links relative to its own folder (knot-spikes.md is there).
        study_md = _rebase_links(knot_spikes["markdown"], KNOT_SPIKE_FOLDER)
        lines += ["", "## Where the knot spikes come from", "", study_md]
    if robustness is not None:
        robust_md = _rebase_links(robustness["markdown"], ROBUSTNESS_FOLDER)
        lines += [
            "",
            "## Robustness: payload, mass errors, noise and delay",
            "",
            f"`pathfollow study robustness --t-end {robustness['t_end']:g}`; the table is "
            f"also in [robustness.md]({ROBUSTNESS_FOLDER}/robustness.md), one row per run "
            f"in [robustness.json]({ROBUSTNESS_FOLDER}/robustness.json).",
            "",
            robust_md,
        ]
    if torques is not None:
        lines += [
            "",
            "## Torques a real robot can produce: redundancy, soft start, limits",
            "",
            "`pathfollow study torques`; each run's figures are in its folder under "
            f"[{TORQUE_FOLDER}/]({TORQUE_FOLDER}/torques.md).",
            "",
            _rebase_links(torques["markdown"], TORQUE_FOLDER),
        ]
    return write_text_atomic(out / "report.md", "\n".join(lines) + "\n")


_LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")


def _rebase_links(markdown: str, folder: str) -> str:
    """Re-target the relative links of ``markdown`` written for ``folder`` to its parent.

    Parameters
    ----------
    markdown
        Text whose inline links and images (``[text](target)``, ``![alt](target)``) are
        relative to ``folder``.
    folder
        A relative folder, e.g. ``"knot-spikes"``.

    Returns
    -------
    str
        The same text with every relative target prefixed by ``folder/``; URLs, anchors
        and absolute paths are left as they are.
    """

    def fix(m: re.Match[str]) -> str:
        target = m.group(2)
        if urlsplit(target).scheme or target.startswith(("#", "/")):
            return m.group(0)
        return f"{m.group(1)}{folder}/{target}{m.group(3)}"

    return _LINK.sub(fix, markdown)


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
