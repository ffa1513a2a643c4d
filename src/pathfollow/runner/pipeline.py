"""The whole of ``pathfollow run``: load, prepare, run and write one scenario
(:func:`run_scenario`)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pathfollow.errors import Interrupted, NumericalError
from pathfollow.runner.artefacts import _html_report
from pathfollow.runner.assembly import Setup, check_sample_time, prepare
from pathfollow.runner.execution import RunResult, run_setup
from pathfollow.runner.results import write_partial, write_results
from pathfollow.scenario import Scenario
from pathfollow.sim.interruptible import taken

#: Receives the progress of a compiled run, a fraction in [0, 1].
ProgressSink = Callable[[float], None]
#: ``stage(name, setup, out)``: a context manager around each stage of
#: :func:`run_scenario`, ``"simulate"`` then ``"write"``. What it yields for
#: ``"simulate"`` (a :data:`ProgressSink` or None) receives the run's progress.
StageHook = Callable[[str, Setup, Path], contextlib.AbstractContextManager[ProgressSink | None]]


@dataclass(frozen=True, eq=False)
class ScenarioRun:
    """What :func:`run_scenario` did.

    Attributes
    ----------
    result : RunResult
    out : pathlib.Path
        The result folder.
    files : list of pathlib.Path
        Every file written, ``summary.json`` last.
    """

    result: RunResult
    out: Path
    files: list[Path]


def _no_stage(name: str, setup: Setup, out: Path) -> contextlib.AbstractContextManager[None]:
    return contextlib.nullcontext()


def run_scenario(
    scenario: str | os.PathLike[str] | Scenario,
    out: str | os.PathLike[str] | None = None,
    *,
    figures: bool = True,
    animation: bool = True,
    csv: bool = False,
    check: bool = True,
    stage: StageHook | None = None,
) -> ScenarioRun:
    """Load, prepare, simulate and write one scenario: the whole of ``pathfollow run``.

    Prints one thing only, on stderr and once per process: with a MuJoCo plant whose
    animation MuJoCo cannot render here (no OpenGL backend), ``note: MuJoCo cannot render
    here (<reason>); the animation is matplotlib's drawing of the reduced model``. A
    caller that wants to show progress passes ``stage``.

    Parameters
    ----------
    scenario
        A built-in scenario name, a TOML file, or a loaded :class:`Scenario`.
    out
        Result folder (docs/results.md), default ``results/<scenario name>``. It is
        created only when the results are written, after the run; check it beforehand
        if a late failure would be costly (the CLI does).
    figures, animation, csv
        Also write the PNG figures, ``animation.gif`` and ``trajectory.csv``.
    check
        Raise :class:`NumericalError` when the run failed (after writing its partial
        trajectory and summary); with False the failed result is returned.
    stage
        See :data:`StageHook`; default: no output.

    Returns
    -------
    ScenarioRun

    Raises
    ------
    PathfollowError
        JAX's float64 is off (call :func:`pathfollow.configure` first), or the folder
        cannot be written.
    InputError
        Invalid scenario (nothing is written).
    NumericalError
        With ``check``: the run failed.
    """
    from pathfollow._jax import require_x64
    from pathfollow.scenario import load_scenario
    from pathfollow.sim.progress import progress_sink

    require_x64()
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    folder = Path(out) if out is not None else Path("results") / sc.name
    setup = prepare(sc)
    # Here, not in prepare: studies and sweeps run beyond the bound on purpose.
    check_sample_time(setup)
    hook = stage or _no_stage
    try:
        with hook("simulate", setup, folder) as sink, progress_sink(sink):
            result = run_setup(setup)
    except Interrupted as exc:
        taken()  # handled here: the partial is written before the interruption goes on
        if exc.partial is not None:
            exc.saved = str(write_partial(exc.partial, setup, folder))
        raise
    with hook("write", setup, folder):
        files = write_results(result, folder, figures=figures, animation=animation, csv=csv)
        files += _html_report(result, folder, figures)
    if check and not result.completed:
        partial = folder / "trajectory.partial.npz"
        raise NumericalError(f"{result.summary['failure']}; partial trajectory in {partial}")
    return ScenarioRun(result, folder, files)
