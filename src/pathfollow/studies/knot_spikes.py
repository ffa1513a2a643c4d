"""The knot-spike study: what makes the controls spike at the knots of a C2 path.

With the exact ``zdot_ref`` the torsion jump of a C2 (k = 3) path enters the law only
through ``F = -sdot (e1 + W d)``, i.e. through ``tau d2`` and ``tau d3``: on the path
(d = 0) the controls stay continuous. This study measures the knot control jump

* against the desired offset ``|d|`` (continuous controller, exact ``zdot_ref``), and
* against the sample time ``Ts`` of a digital controller with a backward-difference
  ``zdot_ref`` (the jump of ``z_ref`` becomes a spike of height ~ ``Q* dz_ref / Ts``),

for the Frenet frame on the C2 (k = 3) and C3 (k = 4) paths and the Bishop frame on the
C2 path. Each run covers the approach and the first knot of its path.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from rich.console import Console

from pathfollow.errors import InputError
from pathfollow.runner import Setup, prepare
from pathfollow.scenario import load_scenario
from pathfollow.sim.continuous import make_loop, simulate_continuous_batch
from pathfollow.sim.digital import simulate_digital
from pathfollow.sim.io import write_json_atomic, write_text_atomic
from pathfollow.sim.metrics import knot_control_jump
from pathfollow.sim.options import DigitalOptions
from pathfollow.sim.outputs import evaluate_outputs

CASES: tuple[tuple[str, str], ...] = (
    ("Frenet k=3", "paper-k3-offset"),
    ("Frenet k=4", "paper-k4-offset"),
    ("Bishop k=3", "paper-k3-bishop-offset"),
)
OFFSET_DIRECTION = np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)
OFFSETS: tuple[float, ...] = (0.0, 0.02, 0.05, 0.1)
SAMPLE_TIMES: tuple[float, ...] = (100e-6, 50e-6, 25e-6)
KD_SCALES: tuple[float, ...] = (2.0, 4.0)
#: The issue's bound on the path error; the recovery time is measured against it.
RECOVERED_M = 1e-6


def _first_knot_setup(name: str, margin: float = 0.5) -> tuple[Setup, float]:
    setup = prepare(load_scenario(name))
    first = float(setup.knot_times[0])
    opts = dataclasses.replace(setup.options, t_end=first + margin)
    return dataclasses.replace(setup, options=opts), first


def _with_offset(setup: Setup, offset: np.ndarray):
    return eqx.tree_at(lambda c: c.reference.offset, setup.controller, jnp.asarray(offset))


def _continuous_rows(
    label: str, setup: Setup, knot_t: float, variants: list[tuple[float, float]]
) -> list[dict]:
    """One vmapped batch over ``(offset |d|, K_d scale)`` pairs."""
    ctrls = []
    for offset, kd_scale in variants:
        c = _with_offset(setup, offset * OFFSET_DIRECTION)
        ctrls.append(eqx.tree_at(lambda c: c.gains.Kd, c, c.gains.Kd * kd_scale))
    n = len(ctrls)
    raws = simulate_continuous_batch(
        [setup.plant.reduced] * n,
        ctrls,
        np.tile(setup.q0, (n, 1)),
        np.tile(setup.z0, (n, 1)),
        setup.u0,
        setup.options,
    )
    return [
        _continuous_row(label, setup, ctrl, raw, knot_t, offset, kd_scale)
        for (offset, kd_scale), ctrl, raw in zip(variants, ctrls, raws, strict=True)
    ]


def _continuous_row(label, setup, ctrl, raw, knot_t, offset, kd_scale) -> dict:
    tr = evaluate_outputs(make_loop(setup.plant.reduced, ctrl, setup.q0), raw)
    t = tr["t"]
    err = np.linalg.norm(tr["d"] - tr["d_des"], axis=1)
    after = setup.controller.reference.approach_time() + 1.0
    before_knot = (t >= after) & (t < knot_t)
    from_knot = t >= knot_t
    # When the error is back below the 1e-6 m for good; None: not within the run.
    above = np.flatnonzero(from_knot & (err > RECOVERED_M))
    recovery: float | None = 0.0
    if above.size:
        recovery = float(t[above[-1] + 1] - knot_t) if above[-1] + 1 < t.size else None
    before = float(np.max(err[before_knot])) if before_knot.any() else None
    return {
        "case": label,
        "controller": "continuous, exact",
        "offset_m": float(offset),
        "kd_scale": kd_scale,
        "sample_time_s": 0.0,
        "knot_time_s": knot_t,
        "knot_jump": knot_control_jump(t, tr["controls"], [knot_t])[0],
        "max_path_error_after_approach": float(np.max(err[t >= after])),
        "max_path_error_before_knot": before,
        "knot_kick_m": float(np.max(err[from_knot])),
        "recovery_s": recovery,
        "completed": raw.status == "completed",
        "steps": int(raw.stats.get("num_steps", 0)),
    }


def _digital_rows(
    label: str, setup: Setup, knot_t: float, sample_times: tuple[float, ...], offset: float
) -> list[dict]:
    ctrl = _with_offset(setup, offset * OFFSET_DIRECTION)
    rows = []
    for ts in sample_times:
        opts = DigitalOptions(
            t_end=setup.options.t_end,
            sample_time=ts,
            output_rate=1.0 / ts,
            zdot_ref="backward-difference",
            max_path_error=setup.options.solver.max_path_error,
        )
        raw = simulate_digital(setup.plant.reduced, ctrl, setup.q0, setup.z0, setup.u0, opts)
        n = (
            int(np.argmin(np.all(np.isfinite(raw.ys), axis=1)))
            if not np.all(np.isfinite(raw.ys))
            else len(raw.ts)
        )
        jump = knot_control_jump(raw.ts[:n], raw.controls[:n], [knot_t])[0]
        rows.append(
            {
                "case": label,
                "controller": "digital, backward difference",
                "offset_m": float(offset),
                "sample_time_s": ts,
                "knot_time_s": knot_t,
                "knot_jump": jump,
                "max_path_error_after_approach": None,
                "kd_scale": 1.0,
                "completed": raw.status == "completed",
                "steps": int(raw.stats.get("samples", 0)),
            }
        )
    return rows


def knot_spike_study(
    out: Path,
    console: Console | None = None,
    offsets: tuple[float, ...] = OFFSETS,
    sample_times: tuple[float, ...] = SAMPLE_TIMES,
    digital_offset: float = 0.05,
    cases: tuple[str, ...] | None = None,
    kd_scales: tuple[float, ...] = KD_SCALES,
) -> dict[str, Any]:
    """Run the study, write ``knot-spikes.json``, ``knot-spikes.md`` and the figure.

    Parameters
    ----------
    out
        The study's folder.
    console
        Where the progress goes (default: stderr).
    offsets
        Desired offsets ``|d|`` (m) of the continuous runs.
    sample_times
        Sample times (s) of the digital runs, at ``digital_offset``.
    digital_offset
        ``|d|`` (m) of the digital runs and of the ``K_d`` variants.
    cases
        Labels of :data:`CASES` to run (default: all).
    kd_scales
        Factors on ``K_d`` of the extra Frenet k=3 runs (the kick against ``K_d``).

    Returns
    -------
    dict
        ``rows`` (one per run), ``markdown`` (the table and the reading of it).
    """
    console = console or Console(stderr=True)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    t0 = time.perf_counter()
    labels = [label for label, _ in CASES]
    unknown = sorted(set(cases or ()) - set(labels))
    if unknown:
        raise InputError("cases", f"unknown case(s) {unknown}; the cases are {labels}")
    for label, name in CASES:
        if cases is not None and label not in cases:
            continue
        setup, knot_t = _first_knot_setup(name)
        with console.status(f"knot spikes: {label}, continuous, offsets {list(offsets)} m"):
            variants = [(s, 1.0) for s in offsets]
            if label == "Frenet k=3":
                # The kick of the path error against K_d (same batch: one compilation).
                variants += [(digital_offset, k) for k in kd_scales]
            rows += _continuous_rows(label, setup, knot_t, variants)
        with console.status(
            f"knot spikes: {label}, digital, Ts = {[f'{t * 1e6:g} µs' for t in sample_times]}"
        ):
            rows += _digital_rows(label, setup, knot_t, sample_times, digital_offset)
        console.print(f"  {label}: done ({time.perf_counter() - t0:.0f} s)")
    md = _markdown(rows)
    write_json_atomic(out / "knot-spikes.json", {"rows": rows})
    write_text_atomic(out / "knot-spikes.md", md + "\n")
    from pathfollow.viz.study_figures import knot_spike_figure

    knot_spike_figure(rows, out / "knot-spikes.png")
    return {"rows": rows, "markdown": md}


def _markdown(rows: list[dict]) -> str:
    def g(x: Any) -> str:
        return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.3g}"

    lines = [
        "| case | controller | offset ‖d‖ [m] | K_d × | Ts [µs] | knot jump "
        "| max ‖d − d_d‖ after approach, before the knot [m] | from the knot on [m] "
        "| back below 1e-6 m after [ms] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cont = r["sample_time_s"] == 0.0
        rec = r.get("recovery_s")
        lines.append(
            f"| {r['case']} | {r['controller']} | {g(r['offset_m'])} | {g(r['kd_scale'])} | "
            f"{g(r['sample_time_s'] * 1e6) if not cont else '–'} | {g(r['knot_jump'])}"
            f"{'' if r['completed'] else ' (run failed)'} "
            f"| {g(r.get('max_path_error_before_knot'))} | {g(r.get('knot_kick_m'))} "
            f"| {g(rec * 1e3) if cont and rec is not None else '–'} |"
        )
    lines += [
        "",
        "Knot jump: the largest change of any control (N·m or N) within ±2 output "
        "samples of the first knot crossing; offsets along (0, 1, 1)/√2 in the path frame.",
        "",
        "Path error from the knot on: with an offset, the Frenet frame of a C2 path turns "
        "at a different rate on the two sides of the knot (the torsion jumps), so the "
        "desired point r + S d_d has a velocity jump of ṡ |Δτ| |d| in space. Velocities "
        "cannot jump, so e_d takes a kick proportional to |d| that shrinks as K_d grows "
        "(the K_d × rows), then decays at K_k. Frenet on the C3 path and Bishop on the "
        "C2 path have no such jump.",
        "",
        "![knot spikes](knot-spikes.png)",
    ]
    return "\n".join(lines)
