"""``pathfollow run``, ``pathfollow scenarios`` and ``pathfollow paper``."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from pathfollow.cli._app import app
from pathfollow.errors import InputError, NumericalError

console = Console(stderr=True)


def _can_create_in(folder: Path) -> bool:
    # os.access answers "yes" for root even on a read-only mount or a full quota; an
    # unnamed temporary file (O_TMPFILE where available) asks the file system itself and
    # leaves nothing behind.
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError:
        return False
    return True


def check_out_dir(out: Path, field: str = "--out") -> Path:
    """Refuse an output folder that is a file or cannot be written, before any work.

    Raises
    ------
    InputError
        ``field``: ``out`` is a file (or a dangling link), lies under a file, or its
        nearest existing folder is not writable.
    """
    if out.exists() and not out.is_dir():
        raise InputError(field, f"'{out}' is a file, not a folder; choose another --out")
    if out.is_symlink() and not out.exists():
        raise InputError(field, f"'{out}' is a dangling symbolic link; choose another --out")
    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(field, f"'{out}' cannot be created: '{probe}' is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK) or not _can_create_in(probe):
        raise InputError(field, f"'{probe}' is not writable; choose another --out")
    return out


def _fmt(x: object) -> str:
    if isinstance(x, float):
        return f"{x:.3g}"
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


def simulate_with_progress(setup, label: str):
    """Simulate ``setup`` with a rich progress bar over simulated time (compilation first)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from pathfollow.runner import simulate
    from pathfollow.sim.progress import progress_sink

    opts = setup.options
    kind = f"digital, Ts = {opts.sample_time:g} s" if opts.sample_time else "continuous"
    with Progress(
        TextColumn(f"[bold]{label}[/] ({kind})"),
        BarColumn(),
        TextColumn("{task.fields[sim]:>6.2f} / {task.total:g} s simulated"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task("run", total=opts.t_end, sim=0.0)

        def sink(fraction: float) -> None:
            bar.update(task, completed=fraction * opts.t_end, sim=fraction * opts.t_end)

        with progress_sink(sink):
            return simulate(setup)


def run_one(scenario_ref: str, out: Path | None, figures: bool, animation: bool):
    """Load, validate, simulate and write one scenario; returns the RunResult.

    Raises
    ------
    InputError
        Invalid scenario or output folder (nothing is written).
    NumericalError
        The run failed; its partial trajectory and summary are written first.
    """
    from pathfollow import _jax
    from pathfollow.runner import prepare, write_results
    from pathfollow.scenario import load_scenario

    scenario = load_scenario(scenario_ref)
    out = check_out_dir(out or Path("results") / scenario.name)
    setup = prepare(scenario)
    _jax.enable_compilation_cache()
    result = simulate_with_progress(setup, scenario.name)
    with console.status(f"[bold]{scenario.name}[/]: writing results to {out}"):
        write_results(result, out, figures=figures, animation=animation)
    s = result.summary
    if not result.completed:
        raise NumericalError(
            f"{s['failure']}; partial trajectory in {out / 'trajectory.partial.npz'}"
        )
    table = Table(title=f"{scenario.name} → {out}", show_header=False)
    for key in (
        "max_path_error_after_approach",
        "final_path_error",
        "max_velocity_error_after_1s",
        "max_abs_control_after_1s",
        "knot_control_jump",
        "wall_time_s",
    ):
        table.add_row(key, _fmt(s[key]))
    table.add_row(
        "lyapunov_residual (median, max)",
        _fmt([s["lyapunov_residual"]["median"], s["lyapunov_residual"]["max"]]),
    )
    table.add_row("solver steps", _fmt(s["solver"].get("num_steps", s["solver"].get("samples"))))
    Console().print(table)
    return result


@app.command("run")
def run_command(
    scenario: Annotated[str, typer.Argument(help="A built-in scenario name or a TOML file.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Result folder (default results/<scenario>).")
    ] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the PNG figures.")] = False,
    no_animation: Annotated[
        bool, typer.Option("--no-animation", help="Skip animation.gif.")
    ] = False,
) -> None:
    """Simulate one scenario and write summary.json, trajectory.npz/.csv, figures, animation."""
    run_one(scenario, out, not no_figures, not no_animation)


@app.command("scenarios")
def scenarios_command() -> None:
    """List the built-in scenarios."""
    from pathfollow.scenario import builtin_names, load_scenario

    table = Table(title="built-in scenarios")
    table.add_column("name")
    table.add_column("degree")
    table.add_column("frame")
    table.add_column("controller")
    table.add_column("description")
    for name in builtin_names():
        sc = load_scenario(name)
        ctrl = (
            f"digital Ts={sc.controller.sample_time:g}s, {sc.controller.zdot_ref}"
            if sc.controller.sample_time
            else "continuous, exact"
        )
        table.add_row(name, str(sc.path.degree), sc.path.frame, ctrl, sc.description)
    Console().print(table)


@app.command("paper")
def paper_command(
    out: Annotated[Path, typer.Option("--out", help="Result folder.")] = Path("results/paper"),
    no_animation: Annotated[bool, typer.Option("--no-animation", help="Skip the GIFs.")] = False,
) -> None:
    """Reproduce the paper's study: paper-k3 and paper-k4, every figure, report.md."""
    from pathfollow.report import write_paper_report

    check_out_dir(out)
    write_paper_report(out, animation=not no_animation, console=console)


STUDIES = ("knot-spikes",)


@app.command("study")
def study_command(
    name: Annotated[str, typer.Argument(help="The study: knot-spikes.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Result folder (default results/<study>).")
    ] = None,
) -> None:
    """Run a multi-run study (knot-spikes: control jumps at the knots vs offset and Ts)."""
    if name not in STUDIES:
        raise InputError("study", f"unknown study '{name}'; available: {', '.join(STUDIES)}")
    from pathfollow import _jax
    from pathfollow.study import knot_spike_study

    out = check_out_dir(out or Path("results") / name)
    _jax.enable_compilation_cache()
    result = knot_spike_study(out, console=console)
    Console().print(result["markdown"])
