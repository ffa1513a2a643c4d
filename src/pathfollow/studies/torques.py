"""Torques a real robot can produce: paper-k4 as published against redundancy resolution,
a soft start, actuator limits and the speed governor.

Four runs of the reference robot on the paper's path: ``paper-k4`` (the published law),
``paper-k4-soft`` (a weighted pseudo-inverse, a null-space posture and a soft start),
``paper-k4-limits`` (the same at twice the speed, within actuator limits, with the speed
governor) and that scenario without limits or governor (what the same speed would ask
for). Each run's folder has its figures; the study adds two comparison figures and a
table (``torques.md``, ``torques.json``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from pathfollow.sim.io import write_text_atomic

#: The study's runs, in order: folder name -> (built-in scenario, what it is).
RUNS: dict[str, tuple[str, str]] = {
    "paper-k4": ("paper-k4", "the paper's law as published"),
    "paper-k4-soft": ("paper-k4-soft", "weighted pseudo-inverse, null-space posture, soft start"),
    "paper-k4-limits": ("paper-k4-limits", "at u̇ = 1 within actuator limits, speed governor"),
    "paper-k4-limits-unlimited": (
        "paper-k4-limits",
        "the same speed without limits or governor",
    ),
}
REDUNDANCY_FIGURE = "redundancy-comparison.png"
LIMITS_FIGURE = "limits-comparison.png"


def _unlimited(name: str):
    from pathfollow.scenario import load_scenario, scenario_from_mapping

    data = load_scenario(name).model_dump(exclude_none=True)
    data["name"] = f"{name}-unlimited"
    data["description"] = f"{name} without actuator limits or speed governor"
    data["robot"].pop("effort_limits", None)
    data["controller"].pop("governor", None)
    return scenario_from_mapping(data)


def run_case(scenario: Any, folder: Path) -> Path:
    """One run of the study into ``folder`` (figures, no animation); its result folder."""
    from pathfollow.runner import run_scenario

    return run_scenario(scenario, folder, animation=False).out


def _load(folder: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    with np.load(folder / "trajectory.npz") as npz:
        traj = {k: npz[k] for k in npz.files}
    return traj, json.loads((folder / "summary.json").read_text())


def _row(key: str, what: str, s: dict[str, Any]) -> dict[str, Any]:
    acts, gov = s.get("actuators") or {}, s.get("governor") or {}
    return {
        "run": key,
        "what": what,
        "max_abs_control": max(s["max_abs_control"]),
        "max_abs_control_after_1s": max(s["max_abs_control_after_1s"]),
        "max_path_error_after_approach": s["max_path_error_after_approach"],
        "t_end": s["t_end"],
        "min_speed_factor": gov.get("min_speed_factor"),
        "saturated_s": sum(acts["saturated_s"]) if acts.get("saturated_s") else None,
        "max_demand_ratio": acts.get("max_demand_ratio"),
        "completed": s["completed"],
    }


def _markdown(
    rows: list[dict[str, Any]],
    limits: list[float],
    margin: float,
    worst: tuple[str, float, float, str],
) -> str:
    def g(x: Any) -> str:
        return "–" if x is None else f"{x:.3g}"

    head = [
        "| run | what | max \\|u\\| (whole run) | max \\|u\\| after 1 s | path error after "
        "the approach (m) | end of path (s) | slowest speed | saturated (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    body = [
        f"| {r['run']} | {r['what']} | {g(r['max_abs_control'])} | "
        f"{g(r['max_abs_control_after_1s'])} | {g(r['max_path_error_after_approach'])} | "
        f"{g(r['t_end'])} | {g(r['min_speed_factor'])} | {g(r['saturated_s'])} |"
        for r in rows
    ]
    by = {r["run"]: r for r in rows}
    k4, soft = by["paper-k4"], by["paper-k4-soft"]
    lim, free = by["paper-k4-limits"], by["paper-k4-limits-unlimited"]
    text = [
        "",
        f"Redundancy resolution and the soft start cut the largest control after 1 s from "
        f"{g(k4['max_abs_control_after_1s'])} to {g(soft['max_abs_control_after_1s'])} "
        f"({k4['max_abs_control_after_1s'] / soft['max_abs_control_after_1s']:.0f}× smaller) "
        f"and over the whole run from {g(k4['max_abs_control'])} to "
        f"{g(soft['max_abs_control'])}, with the path error after the approach "
        f"{g(soft['max_path_error_after_approach'])} m (published: "
        f"{g(k4['max_path_error_after_approach'])} m).",
        "",
        f"At twice the speed the same law would ask {g(worst[1])} {worst[3]} of {worst[0]} "
        f"({worst[2]:.2f}× its limit); with effort limits {limits} (N·m, N for the "
        "prismatic joint) the "
        f"governor keeps every demand within {margin:.0%} of its limit (largest demand / "
        f"limit {g(lim['max_demand_ratio'])}, saturated {g(lim['saturated_s'])} s) by "
        f"slowing the path to {g(lim['min_speed_factor'])}× its speed at worst: it reaches "
        f"the end of the path at {g(lim['t_end'])} s instead of {g(free['t_end'])} s, "
        f"{g(lim['max_path_error_after_approach'])} m from it after the approach.",
        "",
        f"![]({REDUNDANCY_FIGURE})",
        "",
        f"![]({LIMITS_FIGURE})",
    ]
    return "\n".join(head + body + text)


def torque_study(
    out: Path, console: Console | None = None, published: Path | None = None
) -> dict[str, Any]:
    """Run the study into ``out`` and write its figures, ``torques.md`` and ``torques.json``.

    Parameters
    ----------
    out
        The study's folder; each run gets a sub-folder.
    console
        Where the progress lines go (default: nowhere).
    published
        A finished ``paper-k4`` result folder to reuse (``pathfollow paper`` has one);
        default: run it here.

    Returns
    -------
    dict
        ``rows`` (one per run), ``markdown``, ``figures`` (paths), ``wall_time_s``.
    """
    from pathfollow.scenario import load_scenario, robot_model
    from pathfollow.viz.limits_comparison import limits_comparison_figure
    from pathfollow.viz.redundancy_comparison import redundancy_comparison_figure

    console = console or Console(quiet=True)
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    folders: dict[str, Path] = {}
    for i, (key, (name, what)) in enumerate(RUNS.items(), 1):
        if key == "paper-k4" and published is not None:
            folders[key] = published
            continue
        console.print(f"torques {i}/{len(RUNS)}: {key} ({what})")
        scenario = _unlimited(name) if key.endswith("-unlimited") else load_scenario(name)
        folders[key] = run_case(scenario, out / key)
    loaded = {key: _load(folder) for key, folder in folders.items()}
    rows = [_row(key, RUNS[key][1], loaded[key][1]) for key in RUNS]
    lim_scenario = load_scenario("paper-k4-limits")
    model = robot_model(lim_scenario)
    limits = list(lim_scenario.robot.effort_limits)  # type: ignore[arg-type]
    margin = float(lim_scenario.controller.governor.margin)  # type: ignore[union-attr]
    figures = [
        redundancy_comparison_figure(
            {
                "paper-k4 (as published)": loaded["paper-k4"][0],
                "paper-k4-soft (redundancy + soft start)": loaded["paper-k4-soft"][0],
            },
            model,
            out / REDUNDANCY_FIGURE,
        ),
        limits_comparison_figure(
            loaded["paper-k4-limits"][0],
            loaded["paper-k4-limits-unlimited"][0],
            model=model,
            effort_limits=limits,
            margin=margin,
            out=out / LIMITS_FIGURE,
        ),
    ]
    free = np.abs(loaded["paper-k4-limits-unlimited"][0]["controls"])
    ratio = free.max(axis=0) / np.asarray(limits)
    j = int(np.argmax(ratio))
    unit = model.labels.u_units[j]
    worst = (model.labels.u[j], float(free[:, j].max()), float(ratio[j]), unit)
    markdown = _markdown(rows, limits, margin, worst)
    result = {
        "rows": rows,
        "markdown": markdown,
        "figures": [str(f) for f in figures],
        "wall_time_s": time.perf_counter() - t0,
    }
    write_text_atomic(
        out / "torques.md", "# Torques a real robot can produce\n\n" + markdown + "\n"
    )
    write_text_atomic(out / "torques.json", json.dumps(result, indent=2) + "\n")
    return result
