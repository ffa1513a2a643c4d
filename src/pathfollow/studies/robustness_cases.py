"""The robustness study's cases: paper-k4 with a payload, wrong masses, noise or delay.

Each :class:`Case` is one run of :mod:`pathfollow.studies.robustness`: the edits to
paper-k4's mapping that make its plant, its disturbances or its gains differ, and whether
it runs the continuous or the digital controller. :func:`case_scenario` builds the
scenario of a case; :func:`check_t_end` holds the study's horizon to what it can measure.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

from pathfollow.errors import InputError
from pathfollow.scenario import load_scenario, scenario_from_mapping

BASE_SCENARIO = "paper-k4"
#: Default horizon (s): the approach (5 s), one second of settling and the knot at t = 10 s.
DEFAULT_T_END = 12.0
#: The digital controller of (c) and (d).
SAMPLE_TIME = 1e-4
#: Every controller sample is saved (see :mod:`pathfollow.studies.robustness`).
DIGITAL_OUTPUT_RATE = 1.0 / SAMPLE_TIME
PAYLOADS_KG: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0)
MASS_ERRORS: tuple[float, ...] = (-0.5, -0.2, 0.2, 0.5)
NOISE_SIGMAS: tuple[float, ...] = (1e-5, 1e-4, 1e-3)
#: sigma_z / sigma_q (rad/s or m/s per m or rad).
NOISE_Z_FACTOR = 10.0
NOISE_SEED = 0
DELAYS: tuple[int, ...] = (1, 2)
#: The payload of the gain-scaling variants (kg) and the factor on K_k or K_d.
GAIN_PAYLOAD_KG = 1.0
GAIN_FACTOR = 2.0
GROUPS = ("payload", "mass", "gain", "digital", "noise", "delay")


@dataclass(frozen=True)
class Case:
    """One run of the study.

    Attributes
    ----------
    label : str
        Shown in the table and the progress lines.
    group : str
        One of :data:`GROUPS`.
    value : float
        The perturbation: kg (payload), relative mass error (mass), the gain factor
        (gain), sigma_q (noise), samples (delay), 0 (digital baseline).
    digital : bool
        Digital controller (Ts = :data:`SAMPLE_TIME`) instead of the continuous one.
    edits : dict
        Tables merged into paper-k4's mapping (``plant``, ``disturbances``,
        ``controller``).
    """

    label: str
    group: str
    value: float
    digital: bool = False
    edits: dict[str, dict[str, Any]] = field(default_factory=dict)


def _payload(mass: float) -> dict[str, Any]:
    return {"payload": {"mass": float(mass), "at": "end_effector"}}


def _cases() -> tuple[Case, ...]:
    nominal = load_scenario(BASE_SCENARIO)
    from pathfollow.robot.registry import robot_entry

    params = robot_entry(nominal.robot.model).params_type.from_mapping(nominal.robot.params)
    kk, kd = nominal.controller.Kk, nominal.controller.Kd
    cases = [
        Case(f"payload {m:g} kg", "payload", m, edits={"plant": _payload(m)}) for m in PAYLOADS_KG
    ]
    for e in MASS_ERRORS:
        scaled = {
            "link3_mass": params.link3_mass * (1.0 + e),
            "platform_mass": params.platform_mass * (1.0 + e),
        }
        cases.append(Case(f"masses {e * 100:+g} %", "mass", e, edits={"plant": {"params": scaled}}))
    for name, gains in (("K_k", {"Kk": _scaled(kk)}), ("K_d", {"Kd": _scaled(kd)})):
        cases.append(
            Case(
                f"payload {GAIN_PAYLOAD_KG:g} kg, {name} ×{GAIN_FACTOR:g}",
                "gain",
                GAIN_FACTOR,
                edits={"plant": _payload(GAIN_PAYLOAD_KG), "controller": gains},
            )
        )
    cases.append(Case("digital, no noise or delay", "digital", 0.0, digital=True))
    for s in NOISE_SIGMAS:
        noise = {"seed": NOISE_SEED, "noise_q": s, "noise_z": NOISE_Z_FACTOR * s}
        cases.append(
            Case(f"noise σ_q = {s:g}", "noise", s, digital=True, edits={"disturbances": noise})
        )
    for n in DELAYS:
        cases.append(
            Case(
                f"delay {n} sample{'s' if n > 1 else ''}",
                "delay",
                float(n),
                digital=True,
                edits={"disturbances": {"delay_samples": n}},
            )
        )
    return tuple(cases)


def _scaled(gain: float | list[float]) -> float | list[float]:
    if isinstance(gain, list):
        return [GAIN_FACTOR * g for g in gain]
    return GAIN_FACTOR * gain


def default_cases() -> tuple[Case, ...]:
    """Every case of the study, in the order they run (runs of one kind together)."""
    return _cases()


def select_cases(*labels: str) -> tuple[Case, ...]:
    """The default cases with these labels (in the study's order).

    Raises
    ------
    InputError
        A label that is not a case of the study.
    """
    cases = default_cases()
    known = {c.label for c in cases}
    unknown = [x for x in labels if x not in known]
    if unknown:
        raise InputError(
            "cases", f"unknown case(s) {unknown}; available: {', '.join(sorted(known))}"
        )
    return tuple(c for c in cases if c.label in labels)


def case_scenario(case: Case, t_end: float):
    """paper-k4 with ``case``'s edits, over ``[0, t_end]``."""
    data = load_scenario(BASE_SCENARIO).model_dump()
    data["name"] = f"{BASE_SCENARIO}-robustness"
    data["simulation"]["t_end"] = float(t_end)
    if case.digital:
        data["controller"].update(sample_time=SAMPLE_TIME, zdot_ref="exact")
        data["simulation"]["output_rate"] = DIGITAL_OUTPUT_RATE
    for table, values in case.edits.items():
        current = data.get(table) or {}
        data[table] = {**current, **copy.deepcopy(values)}
    return scenario_from_mapping(data, f"robustness case {case.label!r}")


def check_t_end(t_end: float, field: str = "t_end") -> float:
    """``t_end`` if it leaves time after the approach (and is not too long).

    Raises
    ------
    InputError
        Named ``field``: not longer than the approach plus 1 s, or beyond the path's end.
    """
    nominal = load_scenario(BASE_SCENARIO)
    settle = nominal.reference.approach.duration + 1.0
    full = nominal.run_duration()
    if not (math.isfinite(t_end) and settle < t_end <= full):
        raise InputError(
            field,
            f"must be longer than the approach plus 1 s ({settle:g} s), so that the path "
            f"error after the approach is measured, and at most the path's {full:g} s; "
            f"got {t_end:g}",
        )
    return float(t_end)
