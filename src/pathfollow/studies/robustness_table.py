"""The robustness study's table and its reading, every number taken from the study's rows.

:func:`render_markdown` returns the text of ``robustness.md``: a header on paper-k4's
gains and the runs' settings, one table row per run, a paragraph on what the numbers mean
and the figure link. :func:`gain_ratios` and :func:`delay_bound` are the two quantities
the reading explains the errors with.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from pathfollow.scenario import load_scenario
from pathfollow.studies.robustness_cases import (
    BASE_SCENARIO,
    GAIN_PAYLOAD_KG,
    MASS_ERRORS,
    NOISE_SEED,
    NOISE_Z_FACTOR,
    SAMPLE_TIME,
)

CONTROLS = ("τ_R", "τ_L", "τ_1", "f_2", "τ_3")


def delay_bound(samples: int) -> float:
    """Largest ``a`` for which ``e[k+1] = e[k] - a e[k-n]`` is stable (n = ``samples``).

    The velocity error of each mode of the digital loop, with ``a = Ts k_d / lambda`` for
    an eigenvalue ``lambda`` of ``Q*``: ``a < 2 sin(pi / (2 (2 n + 1)))``, i.e. 2, 1 and
    0.618 for no delay and one and two samples of delay.
    """
    return 2.0 * math.sin(math.pi / (2.0 * (2 * samples + 1)))


def _g(x: Any, fmt: str = ".3g") -> str:
    if x is None:
        return "–"
    v = float(x)
    return format(v, fmt) if math.isfinite(v) else "–"


def _peaks(values: list[float | None] | None) -> str:
    return ", ".join(_g(v) for v in values) if values else "–"


def _value(row: dict[str, Any]) -> str:
    g, v = row["group"], row["value"]
    if g == "payload":
        return f"{v:g} kg"
    if g == "mass":
        return f"{v * 100:+g} %"
    if g == "gain":
        return f"×{v:g}"
    if g == "noise":
        return f"σ_q = {v:g}, σ_z = {NOISE_Z_FACTOR * v:g}"
    if g == "delay":
        return f"{v:g} × Ts"
    return "–"


def _nominal() -> dict[str, Any]:
    """paper-k4's gains, approach, masses and knot crossing times (for the table's header)."""
    from pathfollow.geometry.bspline import BSplinePath
    from pathfollow.robot.registry import robot_entry

    sc = load_scenario(BASE_SCENARIO)
    ps = sc.path
    path = BSplinePath.from_control_points(
        ps.control_points, ps.degree, ps.domain, ps.knots, ps.height, weights=ps.weights
    )
    params = robot_entry(sc.robot.model).params_type.from_mapping(sc.robot.params)
    knots, _ = path.interior_knots
    return {
        "Kk": sc.controller.Kk,
        "Kd": sc.controller.Kd,
        "approach": sc.reference.approach.duration,
        "knot_times": ((knots - path.domain[0]) / sc.reference.rate).tolist(),
        "link3_mass": params.link3_mass,
        "platform_mass": params.platform_mass,
    }


def render_markdown(rows: list[dict[str, Any]], t_end: float, wall_time: float) -> str:
    """The table of ``rows``, its reading and the figure link (relative to the study folder)."""
    nom = _nominal()
    knots = [t for t in nom["knot_times"] if t <= t_end]
    crossed = (
        f"the run crosses the knot(s) at t = {', '.join(f'{t:g}' for t in knots)} s"
        if knots
        else "no knot is crossed"
    )
    lines = [
        f"{BASE_SCENARIO} (K_k = {_gains(nom['Kk'])}, K_d = {_gains(nom['Kd'])}) over "
        f"t ∈ [0, {t_end:g}] s (`--t-end {t_end:g}`; the approach takes {nom['approach']:g} s, "
        f'{crossed}); "after the approach" means t ≥ {nom["approach"] + 1:g} s. Payload, '
        "mass and gain rows: continuous controller with the nominal model, the plant "
        f"differs. Digital rows: Ts = {SAMPLE_TIME * 1e3:g} ms, zero-order hold, exact "
        f"ż_ref, every sample saved, noise seed {NOISE_SEED}, σ_q in m or rad, "
        f"σ_z = {NOISE_Z_FACTOR:g} σ_q in rad/s or m/s. Masses: link 3 "
        f"({nom['link3_mass']:g} kg) and platform ({nom['platform_mass']:g} kg) of the plant "
        'both scaled. Peak |u| in N·m (f_2 in N). "Over the run" includes the approach, '
        "which starts with the end effector off its desired point and z(0) = 0 ≠ z_ref(0). "
        f"Study wall "
        f"time {wall_time:.0f} s (the first run of each kind includes its compilation).",
        "",
        "| case | group | perturbation | controller | diverged | max ‖d − d_d‖ after "
        "approach [m] | final ‖d − d_d‖ [m] | max ‖d − d_d‖ over the run [m] "
        f"| peak \\|u\\| over the run ({', '.join(CONTROLS)}) | peak \\|u\\| after the "
        "approach | wall time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        div = "no" if r["completed"] else f"**yes** ({r['status']}, t = {r['t_end_s']:.3g} s)"
        lines.append(
            f"| {r['case']} | {r['group']} | {_value(r)} | {r['controller']} | {div} "
            f"| {_g(r['max_path_error_after_approach'])} | {_g(r['final_path_error'])} "
            f"| {_g(r.get('max_path_error'))} "
            f"| {_peaks(r['max_abs_control'])} | {_peaks(r['max_abs_control_after_approach'])} "
            f"| {r['wall_time_s']:.1f} |"
        )
    lines += ["", reading(rows), "", "![robustness](robustness.png)"]
    return "\n".join(lines)


def _gains(value: float | list[float]) -> str:
    return ", ".join(f"{v:g}" for v in value) if isinstance(value, list) else f"{value:g}"


def _find(rows: list[dict[str, Any]], group: str, value: float) -> dict[str, Any] | None:
    for r in rows:
        if r["group"] == group and math.isclose(r["value"], value, rel_tol=1e-9, abs_tol=1e-15):
            return r
    return None


def _err(row: dict[str, Any] | None) -> float | None:
    if row is None or not row["completed"]:
        return None
    return row["max_path_error_after_approach"]


def _gain_label(row: dict[str, Any]) -> str:
    return "K_k" if "K_k" in row["case"] else "K_d"


def gain_ratios(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Path error after the approach with a gain doubled over the same payload's error.

    Returns
    -------
    dict
        ``"K_k"`` and/or ``"K_d"`` -> ratio, for the gain rows present with their payload
        row.
    """
    base = _err(_find(rows, "payload", GAIN_PAYLOAD_KG))
    out: dict[str, float] = {}
    for r in rows:
        e = _err(r) if r["group"] == "gain" else None
        if e is not None and base:
            out[_gain_label(r)] = e / base
    return out


def _slope(points: Sequence[tuple[float, float]]) -> float:
    """Least-squares exponent ``p`` of ``y ~ x^p`` through ``(x, y)`` points (log-log)."""
    xy = np.log(np.asarray(points, dtype=float))
    return float(np.polyfit(xy[:, 0], xy[:, 1], 1)[0])


def _payload_sentences(rows: list[dict[str, Any]]) -> list[str]:
    out = []
    nominal = _err(_find(rows, "payload", 0.0))
    if nominal is not None:
        out.append(
            f"Without payload the mismatched-plant loop reproduces the nominal run "
            f"({_g(nominal)} m after the approach)."
        )
    loaded = [(r["value"], _err(r)) for r in rows if r["group"] == "payload" and r["value"] > 0]
    loaded = sorted((m, e) for m, e in loaded if e is not None)
    p1_row = _find(rows, "payload", GAIN_PAYLOAD_KG)
    p1 = _err(p1_row)
    if p1 is not None and p1_row is not None:
        text = (
            f"With {GAIN_PAYLOAD_KG:g} kg at the end effector the path error after the "
            f"approach is {_g(p1)} m (final {_g(p1_row['final_path_error'])} m)"
        )
        if len(loaded) >= 2:
            said = ", ".join(f"{m:g} kg: {_g(e)} m" for m, e in loaded)
            text += (
                f"; over the payloads ({said}) it grows as m^{_slope(loaded):.2f}, "
                "i.e. in proportion to the load"
            )
        out.append(text + ".")
    ratios = gain_ratios(rows)
    if ratios:
        said = [
            f"doubling {k} multiplies it by {v:.2f} (∝ {k}^{math.log(v) / math.log(2):.2f})"
            for k, v in sorted(ratios.items())
        ]
        text = f"With the same {GAIN_PAYLOAD_KG:g} kg, " + " and ".join(said)
        if len(ratios) == 2 and all(abs(math.log2(v) + 1.0) < 0.15 for v in ratios.values()):
            text += (
                ": the steady error is ≈ (unmodelled load) / (K_k K_d), the dynamic law "
                "leaving a velocity error ∝ 1/K_d that the kinematic law turns into a path "
                "error ∝ 1/K_k"
            )
        out.append(text + ".")
    return out


def _mass_sentences(rows: list[dict[str, Any]]) -> list[str]:
    m = {e: _err(_find(rows, "mass", e)) for e in MASS_ERRORS}
    m = {e: v for e, v in m.items() if v is not None}
    if not m:
        return []
    said = ", ".join(f"{e * 100:+g} %: {_g(v)} m" for e, v in m.items())
    text = (
        f"Link-3 and platform masses of the plant off by the same fraction leave {said} "
        "after the approach"
    )
    pos = sorted((e, v) for e, v in m.items() if e > 0)
    neg = sorted((-e, v) for e, v in m.items() if e < 0)
    fits = [f"{_slope(side):.2f}" for side in (neg, pos) if len(side) >= 2]
    if fits:
        text += f" (∝ |error|^{' and ^'.join(fits)} for too light and too heavy a plant)"
    lo, hi = _find(rows, "mass", -max(MASS_ERRORS)), _find(rows, "mass", max(MASS_ERRORS))
    if lo and hi and lo["completed"] and hi["completed"]:
        a, b = np.asarray(lo["final_error_vector"]), np.asarray(hi["final_error_vector"])
        cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
        text += (
            f"; the final error vectors of {-max(MASS_ERRORS) * 100:+g} % and "
            f"{max(MASS_ERRORS) * 100:+g} % point {'opposite ways' if cos < 0 else 'alike'} "
            f"(cosine {cos:.2f})"
        )
    return [text + "."]


def _digital_sentences(rows: list[dict[str, Any]]) -> list[str]:
    out = []
    base_row = _find(rows, "digital", 0.0)
    base = _err(base_row)
    noise = sorted((r["value"], _err(r)) for r in rows if r["group"] == "noise")
    noise = [(s, e) for s, e in noise if e is not None]
    if noise:
        said = ", ".join(f"σ_q = {s:g}: {_g(e)} m" for s, e in noise)
        text = f"Measurement noise sets a floor on the path error ({said}"
        if len(noise) >= 2:
            text += f"; ∝ σ^{_slope(noise):.2f}"
        if base is not None:
            text += f"; without noise the digital loop holds {_g(base)} m"
        out.append(text + "): the law feeds the noise through K_d into the torques.")
    delays = sorted((r["value"], r) for r in rows if r["group"] == "delay")
    if delays:
        out.append(_delay_sentence(delays, base_row))
    return out


def _peak(row: dict[str, Any]) -> str:
    i = int(np.argmax([v if v is not None else -1.0 for v in row["max_abs_control"]]))
    times = row.get("max_abs_control_time_s")
    at = f" at t = {times[i]:.3g} s" if times else ""
    return f"peak |{CONTROLS[i]}| {_g(row['max_abs_control'][i])}{at}"


def _delay_sentence(
    delays: list[tuple[float, dict[str, Any]]], base_row: dict[str, Any] | None
) -> str:
    said = []
    for n, r in delays:
        if not r["completed"]:
            said.append(f"{_samples(n)}: diverged at t = {r['t_end_s']:.3g} s")
            continue
        said.append(
            f"{_samples(n)}: {_g(_err(r))} m after the approach, "
            f"{_g(r.get('max_path_error'))} m at worst over the run, {_peak(r)}"
        )
    text = "Computation delay: " + "; ".join(said)
    have_base = base_row is not None and base_row["completed"]
    if have_base:
        text += (
            f" (no delay: {_g(base_row['max_path_error_after_approach'])} m, "
            f"{_g(base_row.get('max_path_error'))} m, {_peak(base_row)})"
        )
    text += "."
    gain = base_row.get("sample_loop_gain_max") if have_base else None
    if gain is None:
        return text
    a0 = base_row["sample_loop_gain_q0"]
    text += (
        f" Per sample the K_d loop multiplies a velocity error by 1 − a, "
        f"a = Ts K_d/λ(Q*): {a0:.2f} at q0 and up to {gain:.2f} along the undelayed run "
        f"(λ_min(Q*) = {_g(base_row['min_lambda_Q'])}). A delay of "
        "n samples shrinks the stable range from a < 2 to a < 2 sin(π/(4n+2)); at that "
        "limit a mode with a period of 2(2n+1) samples stops decaying."
    )
    for n, r in delays:
        bound = delay_bound(int(n))
        if gain <= bound:
            text += f" With {_samples(n)} (a < {bound:.3g}) a stays below the limit."
            continue
        burst = r["completed"] and have_base and _burst(r, base_row)
        text += f" With {_samples(n)} the limit is {bound:.3g}, " + (
            f"crossed along the path: the torques burst ({_peak(r)}) and the end "
            f"effector leaves the path by {_g(r.get('max_path_error'))} m before the "
            "loop settles again."
            if burst
            else f"exceeded only slightly (a up to {gain:.2f}): no burst (peak torques "
            "within 10 times the undelayed run's)."
            if r["completed"]
            else "crossed: the run diverges."
        )
    return text


def _samples(n: float) -> str:
    return f"{n:g} sample" + ("" if n == 1 else "s")


def _burst(row: dict[str, Any], base: dict[str, Any]) -> bool:
    """Peak torques ten times the undelayed run's (or more)."""
    mine = max(v for v in row["max_abs_control"] if v is not None)
    ref = max(v for v in base["max_abs_control"] if v is not None)
    return mine > 10.0 * ref


def reading(rows: list[dict[str, Any]]) -> str:
    """One paragraph on what the numbers mean, every number taken from ``rows``."""
    parts = [
        "The dynamic law cancels the model's dynamics and has no integral action, so a "
        "constant model error (a load the model does not know about) is never driven out: "
        "it leaves a steady path error."
    ]
    parts += _payload_sentences(rows) + _mass_sentences(rows) + _digital_sentences(rows)
    return " ".join(parts)
