"""The speed profile against the reactive governor alone and against no limits at all.

Three runs of one scenario with ``controller.speed_profile`` (default
``ur5-paper-path-fast-limits``): as it is (profile + governor), without the profile (the
reactive governor alone) and without limits, governor or profile (what the law asks at
that speed). Each run's folder has its own figures; the study adds
``profile-comparison.png`` and a table (``profile.md``, ``profile.json``): path error
after the approach, time saturated per input, largest demand / limit, arrival time and
wall time per run, and the planning's own time.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from pathfollow.sim.io import write_text_atomic

DEFAULT_SCENARIO = "ur5-paper-path-fast-limits"
FIGURE = "profile-comparison.png"
#: Variant -> what it is, in the order they run and are drawn.
VARIANTS: dict[str, str] = {
    "unlimited": "no limits, governor or profile",
    "governor": "reactive governor alone",
    "profile": "speed profile (TOPP-RA) + governor",
}


def variant_scenario(name: str, which: str):
    """The scenario ``name`` as variant ``which`` (a key of :data:`VARIANTS`)."""
    from pathfollow.errors import InputError
    from pathfollow.scenario import load_scenario, scenario_from_mapping

    data = load_scenario(name).model_dump(exclude_none=True)
    if data["controller"].get("speed_profile") is None:
        raise InputError("scenario", f"'{name}' has no controller.speed_profile to compare")
    if which == "profile":
        return scenario_from_mapping(data)
    data["name"] = f"{data['name']}-{which}"
    data["controller"].pop("speed_profile")
    if which == "unlimited":
        data["controller"].pop("governor", None)
        data["robot"].pop("effort_limits", None)
    return scenario_from_mapping(data)


def _row(key: str, s: dict[str, Any]) -> dict[str, Any]:
    acts, prof = s.get("actuators") or {}, s.get("speed_profile") or {}
    gov = s.get("governor") or {}
    arrival = gov.get("arrival_time")
    if arrival is None and s["completed"]:
        arrival = s["t_end"]  # ungoverned: the run ends at the nominal arrival
    return {
        "run": key,
        "what": VARIANTS[key],
        "max_path_error_after_approach": s["max_path_error_after_approach"],
        "saturated_s": acts.get("saturated_s"),
        "max_demand_ratio": acts.get("max_demand_ratio"),
        "arrival_time": arrival,
        "min_speed_factor": gov.get("min_speed_factor"),
        "wall_time_s": s["wall_time_s"],
        "profile_computation_s": prof.get("computation_s"),
        "completed": s["completed"],
    }


def _markdown(rows: list[dict[str, Any]], inputs: list[str]) -> str:
    def g(x: Any) -> str:
        return "–" if x is None else f"{x:.3g}"

    def sat(r: dict[str, Any]) -> str:
        times = r["saturated_s"]
        if times is None:
            return "–"
        hit = [f"{n} {v:.3g}" for n, v in zip(inputs, times, strict=False) if v > 0]
        return ", ".join(hit) if hit else "never"

    head = [
        "| run | what | path error after the approach (m) | saturated (s) | largest demand "
        "/ limit | arrival (s) | slowest s | wall time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    # Demands are the law's, before saturation, against the limited runs' limits.
    body = [
        f"| {r['run']} | {r['what']} | {g(r['max_path_error_after_approach'])} | {sat(r)} | "
        f"{g(r['max_demand_ratio'])} | {g(r['arrival_time'])} | {g(r['min_speed_factor'])} | "
        f"{g(r['wall_time_s'])} |"
        for r in rows
    ]
    planned = next((r["profile_computation_s"] for r in rows if r["profile_computation_s"]), None)
    tail = ["", f"Planning the profile took {g(planned)} s (compilation included).", ""]
    return "\n".join(head + body + tail + [f"![]({FIGURE})"])


def write_comparison(folders: dict[str, Path], out: Path, name: str) -> dict[str, Any]:
    """The comparison figure and table from finished run folders (keys of :data:`VARIANTS`).

    Returns
    -------
    dict
        ``rows``, ``markdown``, ``figures``.
    """
    from pathfollow.runner import prepare
    from pathfollow.sim.trajectory_analysis import demand_ratios
    from pathfollow.viz.profile_figures import speed_profile_figure

    loaded = {}
    for key, folder in folders.items():
        with np.load(folder / "trajectory.npz") as npz:
            traj = {k: npz[k] for k in npz.files}
        loaded[key] = (traj, json.loads((folder / "summary.json").read_text()))
    # The plan itself (its grid and rate): cheap beside the runs, and not in their files.
    setup = prepare(variant_scenario(name, "profile"))
    res, end = setup.profile, setup.path.domain[1]
    limits = np.asarray(setup.plant.reduced.limits)
    rows = [_row(key, loaded[key][1]) for key in VARIANTS if key in loaded]
    for row in rows:
        # Measured against the same limits in every run (the unlimited one has none).
        row["max_demand_ratio"] = float(np.max(demand_ratios(loaded[row["run"]][0], limits)))
    spec = setup.scenario.controller
    figure = speed_profile_figure(
        {f"{k}: {VARIANTS[k]}": loaded[k][0] for k in VARIANTS if k in loaded},
        effort_limits=limits,
        out=out / FIGURE,
        planned=(res.motion.u, res.udot),
        margins={"profile": spec.speed_profile.margin, "governor": spec.governor.margin},
        path_end=end,
        scenario_name=name,
    )
    inputs = list(setup.controller.model.labels.u)
    markdown = _markdown(rows, inputs)
    result = {"rows": rows, "markdown": markdown, "figures": [str(figure)]}
    write_text_atomic(out / "profile.md", f"# {name}: the speed profile\n\n{markdown}\n")
    write_text_atomic(out / "profile.json", json.dumps(result, indent=2) + "\n")
    return result


def speed_profile_study(
    out: Path, console: Console | None = None, name: str = DEFAULT_SCENARIO
) -> dict[str, Any]:
    """Run the three variants into ``out`` and write the comparison.

    Parameters
    ----------
    out
        The study's folder; each run gets a sub-folder named after its variant.
    console
        Where the progress lines go (default: nowhere).
    name
        A scenario with ``controller.speed_profile``.

    Returns
    -------
    dict
        As :func:`write_comparison`, plus ``wall_time_s``.
    """
    from pathfollow.runner import run_scenario

    console = console or Console(quiet=True)
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    folders = {}
    for i, (key, what) in enumerate(VARIANTS.items(), 1):
        console.print(f"speed-profile {i}/{len(VARIANTS)}: {key} ({what})")
        folders[key] = run_scenario(variant_scenario(name, key), out / key, animation=False).out
    result = write_comparison(folders, out, name)
    result["wall_time_s"] = time.perf_counter() - t0
    return result
