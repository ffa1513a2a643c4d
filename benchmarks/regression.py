"""The regression check: a warm paper-k4 solve against its recorded median on this CPU.

``benchmarks/baseline.json`` holds, per CPU model, the median warm solve time of
paper-k4 (the compiled closed loop alone, 40 s, ``summary["wall_time_s"]``) recorded with
``benchmarks/run.py --record-baseline``. ``make bench`` fails (exit 1) with a message when
this run's median is more than :data:`LIMIT` times it. Another CPU has no baseline: the
check says so and passes, since a slower machine is not a slower pathfollow.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

BASELINE = Path(__file__).resolve().parent / "baseline.json"
LIMIT = 2.0
KEY = "paper_k4_warm_solve_s"


def _read(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def check(solve_median: float | None, machine: dict[str, Any], path: Path = BASELINE):
    """``(ratio or None, message, failed)`` for this run's warm solve median (s)."""
    cpu = machine.get("cpu_model", "?")
    recorded = _read(path).get(KEY, {}).get(cpu)
    if solve_median is None:
        return None, "no warm paper-k4 solve in this run: nothing to check", False
    if not recorded:
        return (
            None,
            (
                f"no recorded warm solve for this CPU ({cpu}) in {path.name}: nothing to compare "
                "with; record one on a quiet machine with benchmarks/run.py --record-baseline"
            ),
            False,
        )
    ratio = solve_median / recorded["median"]
    where = (
        f"the recorded median {recorded['median']:.2f} s ({path.name}, {cpu}, "
        f"{recorded.get('date', '?')}, commit {str(recorded.get('commit'))[:10]})"
    )
    if ratio > LIMIT:
        return (
            ratio,
            (
                f"REGRESSION: the warm paper-k4 solve took {solve_median:.2f} s, {ratio:.2f}x "
                f"{where}, over the {LIMIT:g}x limit; find the change that slowed the closed "
                "loop (git bisect with benchmarks/run.py --only paper_k4_warm), or, if the "
                "machine was busy, run again; re-record with --record-baseline only if the "
                "slowdown is intended"
            ),
            True,
        )
    return ratio, f"{solve_median:.2f} s is {ratio:.2f}x {where} (limit {LIMIT:g}x)", False


def record(solve_median: float, machine: dict[str, Any], path: Path = BASELINE) -> str:
    """Store this run's warm solve median as the baseline for this CPU."""
    from pathfollow.sim.io import write_json_atomic

    data = _read(path)
    cpu = machine.get("cpu_model", "?")
    data.setdefault(KEY, {})[cpu] = {
        "median": solve_median,
        "date": machine.get("date"),
        "commit": machine.get("git_commit"),
        "dirty": machine.get("git_dirty"),
    }
    write_json_atomic(path, data)
    return f"recorded {solve_median:.3f} s as the warm paper-k4 solve baseline for {cpu}"
