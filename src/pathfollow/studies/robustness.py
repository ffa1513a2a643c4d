"""The robustness study: paper-k4 when the plant is not the controller's model.

``pathfollow study robustness`` runs paper-k4 under

* (a) an unmodelled payload of 0, 0.5, 1 and 2 kg at the end effector,
* (b) link-3 and platform masses both off by -50, -20, +20 and +50 % (the controller keeps
  the nominal 1.5 kg and 30 kg),
* (c) Gaussian measurement noise on q and z of a digital controller (sigma_z = 10 sigma_q),
* (d) a computation delay of 1 and 2 samples of the digital controller,

plus a digital baseline (neither noise nor delay) and the 1 kg payload with K_k x 2 and with
K_d x 2, which measure how the steady path error scales with the gains. (a), (b) and the
gain variants use the continuous controller; (c), (d) and the baseline a digital one
(Ts = 0.1 ms, below the bound 2 lambda_min(Q*)/k_d ~ 0.34 ms at q0, exact ``zdot_ref``),
saved at every controller sample: saved at 1 kHz, the peak torques would be those of every
tenth sample only (the digital loop saves the last torque of each output interval), and the
10-sample oscillation that two samples of delay excite would alias to a slow one.

Every run covers a shorter horizon than the 40 s path (default 12 s: the 5 s approach and
the first knot at t = 10 s). Runs of the same kind share one compilation (the masses, gains
and noise levels are traced arrays): once compiled, a mismatched continuous run of 12 s
takes ~2-3 s and a digital one ~10-15 s; the first run of each kind also pays for
compiling (~10-30 s, less when the persistent compilation cache has it).

The cases are :mod:`pathfollow.studies.robustness_cases`'s, the table and its reading
:mod:`pathfollow.studies.robustness_table`'s; this module runs them and writes the files.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from pathfollow.runner import prepare, run_setup
from pathfollow.sim.io import write_json_atomic, write_text_atomic
from pathfollow.studies.robustness_cases import (
    BASE_SCENARIO,
    DEFAULT_T_END,
    NOISE_SEED,
    NOISE_Z_FACTOR,
    SAMPLE_TIME,
    Case,
    case_scenario,
    check_t_end,
    default_cases,
)
from pathfollow.studies.robustness_table import render_markdown


def _finite(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def run_case(case: Case, t_end: float) -> dict[str, Any]:
    """Simulate one case and return its row of the table."""
    t0 = time.perf_counter()
    setup = prepare(case_scenario(case, t_end))
    result = run_setup(setup)
    s, tr = result.summary, result.trajectory
    t, u = tr["t"], tr["controls"]
    after = t >= setup.controller.reference.approach_time() + 1.0
    err = tr["d"] - tr["d_des"]
    peaks_after = np.max(np.abs(u[after]), axis=0) if after.any() else None
    kd = float(np.max(s["controller"]["Kd"]))
    loop_gain: dict[str, float | None] = {"sample_loop_gain_q0": None, "sample_loop_gain_max": None}
    if case.digital:
        # a = Ts k_d / lambda_min(Q*): at q0, and its largest value along the run.
        loop_gain = {
            "sample_loop_gain_q0": 2.0 * SAMPLE_TIME / setup.ts_bound,
            "sample_loop_gain_max": _finite(SAMPLE_TIME * kd / s["min_lambda_Q"]),
        }
    return {
        "case": case.label,
        "group": case.group,
        "value": case.value,
        "controller": (f"digital, Ts = {SAMPLE_TIME * 1e3:g} ms" if case.digital else "continuous"),
        "status": s["status"],
        "completed": bool(s["completed"]),
        "diverged": s["status"] != "completed",
        "t_end_s": float(s["t_end"]),
        "t_end_planned_s": float(t_end),
        "max_path_error_after_approach": _finite(s["max_path_error_after_approach"]),
        "final_path_error": _finite(s["final_path_error"]),
        "max_path_error": _finite(s["max_path_error"]),
        # Signed, in the path frame: which way the steady error points.
        "final_error_vector": err[-1].tolist() if len(t) else None,
        "max_abs_control": [_finite(v) for v in s["max_abs_control"]],
        "max_abs_control_time_s": (
            [float(t[i]) for i in np.argmax(np.abs(u), axis=0)] if len(t) else None
        ),
        "max_abs_control_after_approach": (
            [_finite(v) for v in peaks_after] if peaks_after is not None else None
        ),
        "Kk": s["controller"]["Kk"],
        "Kd": s["controller"]["Kd"],
        "min_lambda_Q": _finite(s["min_lambda_Q"]),
        **loop_gain,
        "plant": s["plant"],
        "simulate_wall_time_s": float(s["wall_time_s"]),
        "wall_time_s": time.perf_counter() - t0,
    }


def robustness_study(
    out: Path,
    console: Console | None = None,
    t_end: float = DEFAULT_T_END,
    cases: Sequence[Case] | None = None,
) -> dict[str, Any]:
    """Run the study, write ``robustness.json``, ``robustness.md`` and ``robustness.png``.

    Parameters
    ----------
    out
        The study's folder.
    console
        Where the progress goes (default: stderr).
    t_end
        Horizon of every run (s); it must leave time after the approach (> 6 s).
    cases
        A subset of :func:`default_cases` (default: all of them).

    Returns
    -------
    dict
        ``rows`` (one per run), ``markdown`` (the table and its reading), ``t_end``,
        ``wall_time_s``.

    Raises
    ------
    InputError
        ``t_end`` too short to measure anything after the approach.
    """
    check_t_end(t_end)
    console = console or Console(stderr=True)
    out.mkdir(parents=True, exist_ok=True)
    todo = tuple(cases) if cases is not None else default_cases()
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for i, case in enumerate(todo, 1):
        kind = "digital" if case.digital else "continuous"
        with console.status(f"robustness {i}/{len(todo)}: {case.label} ({kind}, {t_end:g} s)"):
            row = run_case(case, t_end)
        rows.append(row)
        state = "" if row["completed"] else f", {row['status'].upper()}"
        console.print(
            f"  {case.label}: max ‖e_d‖ after the approach "
            f"{_g(row['max_path_error_after_approach'])} m{state} "
            f"({row['wall_time_s']:.0f} s, total {time.perf_counter() - t0:.0f} s)"
        )
    wall = time.perf_counter() - t0
    md = render_markdown(rows, t_end, wall)
    write_json_atomic(
        out / "robustness.json",
        {
            "scenario": BASE_SCENARIO,
            "t_end_s": t_end,
            "sample_time_s": SAMPLE_TIME,
            "noise_z_factor": NOISE_Z_FACTOR,
            "noise_seed": NOISE_SEED,
            "wall_time_s": wall,
            "rows": rows,
        },
    )
    write_text_atomic(out / "robustness.md", md + "\n")
    from pathfollow.viz.robustness_figures import robustness_figure

    robustness_figure(rows, out / "robustness.png", t_end=t_end)
    return {"rows": rows, "markdown": md, "t_end": t_end, "wall_time_s": wall}


def _g(x: Any, fmt: str = ".3g") -> str:
    if x is None:
        return "–"
    v = float(x)
    return format(v, fmt) if math.isfinite(v) else "–"
