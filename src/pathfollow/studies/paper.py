"""``pathfollow paper``: the paper's whole study, run into one folder and written up in report.md.

Runs ``paper-k3`` (C2 path) and ``paper-k4`` (C3 path), plus the offset scenarios that
show where the knot spikes really come from when they are shipped, and the robustness
study (paper-k4 under payloads, mass errors, noise and delay), writes Fig. 3 and every run
figure, and tables the headline numbers beside the paper's claims
(:mod:`pathfollow.studies.paper_report` writes report.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console

from pathfollow.side_process import SideProcess
from pathfollow.studies.paper_layout import (
    KNOT_SPIKE_FOLDER,
    ORDERS_FIGURE,
    PAPER_CASES,
    ROBUSTNESS_FOLDER,
    TORQUE_FOLDER,
)
from pathfollow.studies.paper_report import write_report_md

if TYPE_CHECKING:
    from pathfollow.runner import StageHook


def run_paper_study(
    out: Path,
    animation: bool = True,
    *,
    log: Callable[[str], None] | None = None,
    stage: StageHook | None = None,
    console: Console | None = None,
) -> dict[str, dict[str, Any]]:
    """Run the paper's cases into ``out/<case>/``, write Fig. 3 and ``out/report.md``.

    Prints nothing itself; the CLI passes the three reporting hooks.

    Parameters
    ----------
    out
        The report's folder.
    animation
        Also write each case's ``animation.gif``.
    log
        Receives one line per step (``"1/2: paper-k3"``, ``"knot-spike study"``,
        ``"robustness study"``).
    stage
        Progress of each case's run, see :data:`pathfollow.runner.StageHook`.
    console
        Where the knot-spike and robustness studies show their progress; default: nowhere.

    Returns
    -------
    dict
        Case name -> its ``summary.json`` content.

    Raises
    ------
    PathfollowError
        JAX's float64 is off (call :func:`pathfollow.configure` first).
    NumericalError
        A case failed (its partial results are written).
    """
    from pathfollow._jax import require_x64
    from pathfollow.runner import run_scenario
    from pathfollow.scenario import builtin_names
    from pathfollow.viz.path_figures import orders_figure

    require_x64()
    say = log or (lambda line: None)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    orders_figure(out / ORDERS_FIGURE)
    summaries: dict[str, dict[str, Any]] = {}
    cases = list(PAPER_CASES)
    spikes = "paper-k3-offset" in builtin_names()
    quiet = console or Console(quiet=True)

    def robustness() -> dict[str, Any]:
        from pathfollow.studies.robustness import robustness_study

        say("robustness study")
        return robustness_study(out / ROBUSTNESS_FOLDER, console=quiet)

    def torques() -> dict[str, Any]:
        from pathfollow.studies.torques import torque_study

        say("torque study")
        return torque_study(out / TORQUE_FOLDER, console=quiet, published=out / "paper-k4")

    with SideProcess() as side:
        # The knot-spike study (the longest stage) needs nothing of the rest: with a
        # second core it runs beside them, its progress not shown from there; else after
        # the cases, in the order of the report.
        pending = None
        if spikes:
            pending = side.submit(
                _knot_spike_study, out / KNOT_SPIKE_FOLDER, None if side.parallel else quiet
            )
            if side.parallel:
                say("knot-spike study: in a second process")
        for i, name in enumerate(cases, 1):
            say(f"{i}/{len(cases)}: {name}")
            run = run_scenario(name, out / name, figures=True, animation=animation, stage=stage)
            summaries[name] = run.result.summary
        if side.parallel:
            robust, torque_result = robustness(), torques()
        if pending is not None:
            say(f"knot-spike study{': waiting for the second process' if side.parallel else ''}")
        knot_spikes = pending.get() if pending is not None else None
        if not side.parallel:
            robust, torque_result = robustness(), torques()
    write_report_md(
        out,
        summaries,
        knot_spikes,
        animation,
        time.perf_counter() - t0,
        robustness=robust,
        torques=torque_result,
    )
    return summaries


def _knot_spike_study(out: Path, console: Console | None) -> dict[str, Any]:
    from pathfollow.studies.knot_spikes import knot_spike_study

    return knot_spike_study(out, console=console or Console(quiet=True))
