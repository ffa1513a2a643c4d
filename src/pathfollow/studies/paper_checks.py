"""The bounds a reproduction of the paper's study must meet, checked from its saved results.

``pathfollow paper`` writes report.md with a *Checks* table: each row names a claim (the
paper's, or one of the studies' findings), the measured value, the bound it is held to,
and whether it is met. The rows are computed here from what the runs saved (each case's
``summary.json``, the studies' ``knot-spikes.json``, ``robustness.json`` and
``torques.json``), so :func:`verify_report` can recompute them from a finished folder and
hold report.md to them: the same rows, every bound met, every linked file present.

The test suite runs each study's machinery on a short horizon or a few cases; the
studies' numbers are checked here, on the full runs that ``make demo`` makes, which fails
when a check is not met.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from pathfollow.studies.paper_layout import (
    KNOT_SPIKE_FOLDER,
    PAPER_CASES,
    ROBUSTNESS_FOLDER,
    TORQUE_FOLDER,
)

#: The paper's bound on the path error after the approach (m), and the studies' too.
PATH_ERROR_BOUND_M = 1e-6
#: The heading of the table in report.md.
HEADING = "## Checks"
_ROW = re.compile(r"^\| (?P<name>.+?) \| (?P<value>.+?) \| (?P<bound>.+?) \| (?P<met>yes|no) \|$")


@dataclass(frozen=True)
class Check:
    """One claim of the study with its measured value and the bound it is held to.

    Attributes
    ----------
    name
        What is checked, e.g. ``"paper-k4: max ‖d − d_d‖ after the approach [m]"``.
    value
        The measured value as report.md writes it (``.3g``), or a word.
    bound
        The bound, e.g. ``"≤ 1e-06"``.
    met
        Whether the value is within the bound (False when it could not be measured).
    """

    name: str
    value: str
    bound: str
    met: bool


def _g(x: Any) -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    v = float(x)
    return format(v, ".3g") if math.isfinite(v) else "–"


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _at_most(name: str, value: Any, bound: float) -> Check:
    return Check(name, _g(value), f"≤ {bound:g}", _finite(value) and value <= bound)


def _at_least(name: str, value: Any, bound: float) -> Check:
    return Check(name, _g(value), f"≥ {bound:g}", _finite(value) and value >= bound)


def _within(name: str, value: Any, lo: float, hi: float) -> Check:
    ok = _finite(value) and lo <= value <= hi
    return Check(name, _g(value), f"in [{lo:g}, {hi:g}]", ok)


def _holds(name: str, ok: bool, value: str = "") -> Check:
    return Check(name, value or ("yes" if ok else "no"), "yes", bool(ok))


def _largest(values: Sequence[Any]) -> float | None:
    """The largest of ``values``; None when there are none or one is not a finite number."""
    return max(values) if values and all(_finite(v) for v in values) else None


def _ratio(a: Any, b: Any) -> float | None:
    return a / b if _finite(a) and _finite(b) and b != 0 else None


# ------------------------------------------------------------------------ the paper's cases

#: Lowest continuity each paper case's path must have at every knot.
CONTINUITY = {"paper-k3": 2, "paper-k4": 3}


def case_checks(summaries: Mapping[str, Mapping[str, Any]]) -> list[Check]:
    """The paper's claims on its two cases, from each case's ``summary.json`` content."""
    out: list[Check] = []
    for case, s in summaries.items():
        out.append(_holds(f"{case}: run completed", bool(s.get("completed")), s.get("status", "")))
        cont = s.get("path", {}).get("continuity_at_knots") or []
        if case in CONTINUITY:
            lowest = min(cont) if cont else None
            out.append(
                _at_least(f"{case}: path continuity at every knot (C^k)", lowest, CONTINUITY[case])
            )
        out.append(
            _at_most(
                f"{case}: max ‖d − d_d‖ after the approach [m]",
                s.get("max_path_error_after_approach"),
                PATH_ERROR_BOUND_M,
            )
        )
        out.append(
            _at_most(f"{case}: final ‖d − d_d‖ [m]", s.get("final_path_error"), PATH_ERROR_BOUND_M)
        )
        out.append(
            _at_most(
                f"{case}: max ‖z − z_ref‖ after 1 s", s.get("max_velocity_error_after_1s"), 1e-4
            )
        )
        lyap = s.get("lyapunov_residual") or {}
        out.append(
            _at_most(f"{case}: Lyapunov residual of eq. 31, median", lyap.get("median"), 1e-8)
        )
        out.append(_at_most(f"{case}: Lyapunov residual of eq. 31, max", lyap.get("max"), 1e-6))
    k4 = summaries.get("paper-k4")
    if k4 is not None:
        jumps = [j for j in k4.get("knot_control_jump") or [] if _finite(j)]
        out.append(
            _at_most(
                "paper-k4 (C3): largest control jump at a knot [N·m or N]",
                max(jumps) if jumps else None,
                0.05,
            )
        )
    return out


# ---------------------------------------------------------------------- knot-spike study


def knot_spike_checks(rows: Sequence[Mapping[str, Any]]) -> list[Check]:
    """The knot-spike study's findings, from ``knot-spikes.json``'s rows."""

    def pick(case: str, **match: Any) -> list[Mapping[str, Any]]:
        return [
            r for r in rows if r["case"] == case and all(r.get(k) == v for k, v in match.items())
        ]

    out: list[Check] = []
    cont = sorted(pick("Frenet k=3", sample_time_s=0.0, kd_scale=1.0), key=lambda r: r["offset_m"])
    jumps = {r["offset_m"]: r["knot_jump"] for r in cont}
    out.append(
        _at_most("knot spikes, Frenet k=3 on the path: knot jump [N·m or N]", jumps.get(0.0), 0.01)
    )
    series = [jumps[o] for o in sorted(jumps)]
    grows = len(series) >= 3 and all(
        _finite(a) and _finite(b) and a < b for a, b in itertools.pairwise(series)
    )
    out.append(_holds("knot spikes, Frenet k=3: the knot jump grows with the offset", grows))
    out.append(
        _within(
            "knot spikes, Frenet k=3: knot jump at 0.1 m / at 0.05 m",
            _ratio(jumps.get(0.1), jumps.get(0.05)),
            1.6,
            2.4,
        )
    )
    dig = {r["sample_time_s"]: r["knot_jump"] for r in pick("Frenet k=3") if r["sample_time_s"] > 0}
    out.append(
        _within(
            "knot spikes, Frenet k=3 digital: knot jump at Ts = 50 µs / at 100 µs",
            _ratio(dig.get(50e-6), dig.get(100e-6)),
            1.5,
            2.5,
        )
    )
    ref = min((r["knot_jump"] for r in pick("Frenet k=3", sample_time_s=50e-6)), default=None)
    for case in ("Frenet k=4", "Bishop k=3"):
        worst = max((r["knot_jump"] for r in pick(case)), default=None)
        out.append(
            _at_most(
                f"knot spikes, {case}: largest knot jump / Frenet k=3's at Ts = 50 µs",
                _ratio(worst, ref),
                0.05,
            )
        )
    continuous = [r for r in rows if r["sample_time_s"] == 0.0]
    out.append(_holds("knot spikes: every run completed", all(r["completed"] for r in rows)))
    before = [r.get("max_path_error_before_knot") for r in continuous]
    out.append(
        _at_most(
            "knot spikes: max ‖d − d_d‖ before the knot, continuous runs [m]",
            _largest(before),
            PATH_ERROR_BOUND_M,
        )
    )
    rec = [r.get("recovery_s") for r in continuous]
    out.append(
        _at_most(
            "knot spikes: time back below 1e-6 m after the knot [s]",
            _largest(rec),
            0.3,
        )
    )
    smooth = [
        r["max_path_error_after_approach"]
        for r in continuous
        if r["case"] in ("Frenet k=4", "Bishop k=3")
    ]
    out.append(
        _at_most(
            "knot spikes, Frenet k=4 and Bishop k=3: max ‖d − d_d‖ after the approach [m]",
            _largest(smooth),
            PATH_ERROR_BOUND_M,
        )
    )
    kick = {
        (r["offset_m"], r["kd_scale"]): r["knot_kick_m"]
        for r in pick("Frenet k=3", sample_time_s=0.0)
    }
    out.append(
        _within(
            "knot spikes, Frenet k=3: path error kick at 0.1 m / at 0.05 m",
            _ratio(kick.get((0.1, 1.0)), kick.get((0.05, 1.0))),
            1.6,
            2.4,
        )
    )
    for lo, hi in ((1.0, 2.0), (2.0, 4.0)):
        out.append(
            _at_most(
                f"knot spikes, Frenet k=3: kick at K_d × {hi:g} / at K_d × {lo:g}",
                _ratio(kick.get((0.05, hi)), kick.get((0.05, lo))),
                0.7,
            )
        )
    return out


# ---------------------------------------------------------------------- robustness study


def robustness_checks(rows: Sequence[Mapping[str, Any]]) -> list[Check]:
    """The robustness study's findings, from ``robustness.json``'s rows."""
    by = {r["case"]: r for r in rows}

    def err(case: str) -> float | None:
        r = by.get(case)
        return r["max_path_error_after_approach"] if r and r["completed"] else None

    out = [
        _at_most(
            "robustness, payload 0 kg: max ‖d − d_d‖ after the approach [m]",
            err("payload 0 kg"),
            PATH_ERROR_BOUND_M,
        ),
        _at_least(
            "robustness, payload 0.5 kg: max ‖d − d_d‖ after the approach [m]",
            err("payload 0.5 kg"),
            1e-5,
        ),
        _within(
            "robustness: path error at 1 kg / at 0.5 kg (linear in the load)",
            _ratio(err("payload 1 kg"), err("payload 0.5 kg")),
            1.8,
            2.2,
        ),
    ]
    e = {x: err(f"masses {x} %") for x in ("-50", "-20", "+20", "+50")}
    known = all(_finite(v) for v in e.values())
    out.append(
        _at_least(
            "robustness: path error at masses ±50 % / at ±20 %",
            _ratio(min(e["-50"], e["+50"]), max(e["-20"], e["+20"])) if known else None,
            1.0,
        )
    )
    lo, hi = by.get("masses -50 %"), by.get("masses +50 %")
    cosine = None
    if lo and hi and lo.get("final_error_vector") and hi.get("final_error_vector"):
        a, b = lo["final_error_vector"], hi["final_error_vector"]
        na, nb = math.hypot(*a), math.hypot(*b)
        cosine = sum(x * y for x, y in zip(a, b, strict=True)) / (na * nb) if na * nb else None
    out.append(
        _at_most("robustness: cosine of the steady errors at masses −50 % and +50 %", cosine, -0.5)
    )
    small, large = err("noise σ_q = 1e-05"), err("noise σ_q = 0.0001")
    out.append(
        _at_least("robustness: path error at σ_q = 1e-4 / at σ_q = 1e-5", _ratio(large, small), 3.0)
    )
    return out


# -------------------------------------------------------------------------- torque study


def torque_checks(rows: Sequence[Mapping[str, Any]]) -> list[Check]:
    """The torque study's findings, from ``torques.json``'s rows."""
    by = {r["run"]: r for r in rows}
    k4, soft = by.get("paper-k4", {}), by.get("paper-k4-soft", {})
    lim = by.get("paper-k4-limits", {})
    return [
        _holds("torques: every run completed", bool(rows) and all(r["completed"] for r in rows)),
        _at_least(
            "torques: largest control after 1 s, published law / with redundancy and soft start",
            _ratio(k4.get("max_abs_control_after_1s"), soft.get("max_abs_control_after_1s")),
            2.0,
        ),
        _at_most(
            "torques, paper-k4-soft: max ‖d − d_d‖ after the approach [m]",
            soft.get("max_path_error_after_approach"),
            PATH_ERROR_BOUND_M,
        ),
        _at_most(
            "torques, paper-k4-limits: largest demand / effort limit",
            lim.get("max_demand_ratio"),
            1.0,
        ),
        _at_most(
            "torques, paper-k4-limits: max ‖d − d_d‖ after the approach [m]",
            lim.get("max_path_error_after_approach"),
            PATH_ERROR_BOUND_M,
        ),
    ]


# ------------------------------------------------------------------------------ report.md


def paper_checks(
    summaries: Mapping[str, Mapping[str, Any]],
    spikes: Sequence[Mapping[str, Any]] | None = None,
    robustness: Sequence[Mapping[str, Any]] | None = None,
    torques: Sequence[Mapping[str, Any]] | None = None,
) -> list[Check]:
    """Every check of the study, for the parts that were run (None: not run)."""
    out = case_checks(summaries)
    for rows, fn in (
        (spikes, knot_spike_checks),
        (robustness, robustness_checks),
        (torques, torque_checks),
    ):
        if rows is not None:
            out += fn(rows)
    return out


def render_checks(checks: Sequence[Check]) -> str:
    """The markdown section: a count, then one table row per check."""
    met = sum(c.met for c in checks)
    lines = [
        HEADING,
        "",
        f"{met} of {len(checks)} checks met. Each bound is the one the claim is held to; "
        "`make demo` fails when one is not met.",
        "",
        "| check | value | bound | met |",
        "|---|---|---|---|",
    ]
    lines += [f"| {c.name} | {c.value} | {c.bound} | {'yes' if c.met else 'no'} |" for c in checks]
    return "\n".join(lines)


def parse_checks(report_md: str) -> list[Check]:
    """The rows of report.md's *Checks* table (empty when it has none)."""
    text = report_md.split(HEADING + "\n", 1)
    if len(text) < 2:
        return []
    out = []
    for line in text[1].splitlines():
        if line.startswith("## "):
            break
        m = _ROW.match(line)
        if m and m["name"] != "check":
            out.append(Check(m["name"], m["value"], m["bound"], m["met"] == "yes"))
    return out


def folder_checks(folder: Path, cases: Sequence[str]) -> list[Check]:
    """:func:`paper_checks` recomputed from a finished ``pathfollow paper`` folder."""

    def rows(path: Path) -> list[dict[str, Any]] | None:
        return json.loads(path.read_text(encoding="utf-8"))["rows"] if path.is_file() else None

    summaries = {
        c: json.loads((folder / c / "summary.json").read_text(encoding="utf-8")) for c in cases
    }
    return paper_checks(
        summaries,
        rows(folder / KNOT_SPIKE_FOLDER / "knot-spikes.json"),
        rows(folder / ROBUSTNESS_FOLDER / "robustness.json"),
        rows(folder / TORQUE_FOLDER / "torques.json"),
    )


_LINK = re.compile(r"\]\(([^)\s]+)\)")


def verify_report(folder: Path, cases: Sequence[str] | None = None) -> list[str]:
    """What is wrong with a finished ``pathfollow paper`` folder; empty when nothing is.

    Holds the folder to what report.md states: report.md and each case's report.html
    exist, every relative link of report.md names a file that exists, the *Checks* table
    equals the checks recomputed from the saved results (so the numbers it quotes are the
    runs' own), and every check is met.

    Parameters
    ----------
    folder
        The folder ``pathfollow paper --out`` wrote.
    cases
        The paper's cases expected in it (default
        :data:`pathfollow.studies.paper_layout.PAPER_CASES`).

    Returns
    -------
    list of str
        One line per problem.
    """

    cases = tuple(PAPER_CASES if cases is None else cases)
    report = folder / "report.md"
    if not report.is_file():
        return [f"{report}: missing"]
    text = report.read_text(encoding="utf-8")
    problems: list[str] = []
    for case in cases:
        for name in ("summary.json", "trajectory.npz", "report.html"):
            if not (folder / case / name).is_file():
                problems.append(f"{folder / case / name}: missing")
    for target in _LINK.findall(text):
        if urlsplit(target).scheme or target.startswith("#"):
            continue
        path = folder / target
        if not path.is_file() or path.stat().st_size == 0:
            problems.append(f"report.md links to {target}, which is missing or empty")
    stated = parse_checks(text)
    if not stated:
        return [*problems, f"{report}: no '{HEADING}' table"]
    try:
        measured = folder_checks(folder, cases)
    except (OSError, KeyError, ValueError) as exc:
        return [*problems, f"the saved results cannot be read: {exc}"]
    if stated != measured:
        diff = _differences(stated, measured)
        problems.append("report.md's checks differ from the saved results: " + "; ".join(diff))
    problems += [f"not met: {c.name} = {c.value} (bound {c.bound})" for c in stated if not c.met]
    return problems


def _differences(stated: Sequence[Check], measured: Sequence[Check]) -> list[str]:
    a, b = {c.name: c for c in stated}, {c.name: c for c in measured}
    out = [f"'{n}' only in report.md" for n in a if n not in b]
    out += [f"'{n}' missing from report.md" for n in b if n not in a]
    out += [
        f"'{n}': report.md {a[n].value} {a[n].bound}, results {b[n].value} {b[n].bound}"
        for n in a
        if n in b and a[n] != b[n]
    ]
    return out or ["the rows are in another order"]
