"""``pathfollow run``, ``pathfollow scenarios`` and ``pathfollow paper``."""

from __future__ import annotations

import contextlib
import os
import statistics
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from pathfollow.cli._app import app
from pathfollow.errors import InputError

if TYPE_CHECKING:
    from pathfollow.runner import ProgressSink, Setup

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


def _progress_lines(name: str, kind: str, t_end: float) -> ProgressSink:
    """A progress sink printing ``name (kind): 4 / 40 s simulated`` now and then."""
    shown = [-1]

    def sink(fraction: float) -> None:
        tenth = int(fraction * 10 + 1e-9)
        if fraction > 0 and tenth > shown[0]:
            shown[0] = tenth
            console.print(f"{name} ({kind}): {fraction * t_end:.3g} / {t_end:g} s simulated")

    return sink


@contextlib.contextmanager
def console_stage(stage: str, setup: Setup, out: Path) -> Iterator[ProgressSink | None]:
    """Show a run's stages on stderr (a :data:`pathfollow.runner.StageHook`).

    A progress bar over simulated time while simulating (compilation comes first), a
    status line while the results are written.
    """
    name = setup.scenario.name
    if stage == "simulate":
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        from pathfollow.runner import check_sample_time

        # Said before the wait: the run goes ahead only because the scenario allows it.
        allowed = setup.scenario.controller.allow_unstable_sample_time
        beyond = check_sample_time(setup) if allowed else None
        if beyond is not None:
            print(f"pathfollow: warning: {beyond}", file=sys.stderr)

        t_end = setup.options.t_end
        # Continuous options have no sample time.
        ts = getattr(setup.options, "sample_time", 0.0)
        kind = f"digital, Ts = {ts:g} s" if ts else "continuous"
        if not console.is_terminal:
            # A log file or a pipe gets no bar: a line at the first progress (compiled,
            # simulating) and at each further tenth of the run.
            yield _progress_lines(name, kind, t_end)
            return
        with Progress(
            TextColumn(f"[bold]{name}[/] ({kind})"),
            BarColumn(),
            TextColumn("{task.fields[sim]:>6.2f} / {task.total:g} s simulated"),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        ) as bar:
            task = bar.add_task("run", total=t_end, sim=0.0)

            def sink(fraction: float) -> None:
                bar.update(task, completed=fraction * t_end, sim=fraction * t_end)

            yield sink
    elif stage == "write":
        with console.status(f"[bold]{name}[/]: writing results to {out}"):
            yield None
    else:
        yield None


def summary_table(s: dict[str, Any], out: Path) -> Table:
    """The headline numbers of a finished run (its ``summary.json`` ``s``, written to ``out``)."""
    table = Table(title=f"{s['scenario']} → {out}", show_header=False)
    for key in (
        "max_path_error_after_approach",
        "final_path_error",
        "max_velocity_error_after_1s",
        "max_abs_control_after_1s",
        "knot_control_jump",
        "wall_time_s",
    ):
        names = s.get("robot", {}).get("inputs")
        if key == "max_abs_control_after_1s" and names and len(names) == len(s[key]):
            # Named, so that ten inputs read as what they are.
            table.add_row(
                key, ", ".join(f"{n} {_fmt(v)}" for n, v in zip(names, s[key], strict=True))
            )
        elif key == "knot_control_jump" and isinstance(s[key], list) and len(s[key]) > 8:
            # A fitted path has dozens of knots: the largest says it, summary.json has all.
            jumps = [float(v) for v in s[key] if isinstance(v, int | float)]
            j = max(range(len(jumps)), key=jumps.__getitem__, default=None)
            table.add_row(
                key,
                f"{len(s[key])} knots: largest {_fmt(jumps[j]) if j is not None else 'n/a'}"
                f" (knot {(j or 0) + 1}), median "
                f"{_fmt(statistics.median(jumps)) if jumps else 'n/a'}; all in summary.json",
            )
        else:
            table.add_row(key, _fmt(s[key]))
    acts, names = s.get("actuators"), s.get("robot", {}).get("inputs") or []
    over = s.get("robot", {}).get("over_effort_limit_after_1s")
    if acts is not None and "saturated_s" in acts:
        sat = [f"{n} {_fmt(v)} s" for n, v in zip(names, acts["saturated_s"], strict=False) if v]
        table.add_row("peak demand / effort limit", f"{_fmt(acts['max_demand_ratio'])}")
        table.add_row("saturated", ", ".join(sat) if sat else "never")
    elif over:
        table.add_row(
            "over the effort limit (peak / limit)",
            ", ".join(f"{n} {_fmt(v)}x" for n, v in over.items()) + " (reported, not enforced)",
        )
    gov = s.get("governor")
    if gov is not None:
        arrival = (
            f"arrived at {_fmt(gov['arrival_time'])} s" if gov["arrived"] else "did not arrive"
        )
        table.add_row(
            "speed governor",
            f"slowest {_fmt(gov['min_speed_factor'])}x at t = "
            f"{_fmt(gov['time_of_min_speed_factor'])} s, slowed {_fmt(gov['time_slowed_s'])} s; "
            f"{arrival} "
            f"(nominal {_fmt(gov['nominal_arrival_time'])} s)",
        )
    prof = s.get("speed_profile")
    if prof is not None:
        table.add_row(
            "speed profile",
            f"planned arrival {_fmt(prof['planned_duration_s'])} s, slowest rate "
            f"{_fmt(prof['min_planned_rate'])} 1/s, planned peak demand / limit "
            f"{_fmt(prof['planned_max_demand_ratio'])}; planned in {_fmt(prof['computation_s'])} s",
        )
    plant = s.get("plant", {"matches_model": True})
    saturated = acts is not None and any(acts.get("saturated_s", []))
    if saturated:
        # Saturation breaks eq. 29's cancellation: the identity is not expected to hold.
        table.add_row("lyapunov_residual", "n/a: inputs saturated")
    elif plant.get("kind") == "mujoco":
        c, twin = plant.get("contacts", {}), plant.get("model_twin", {})
        table.add_row(
            "plant: MuJoCo",
            f"peak slip {_fmt(c.get('peak_slip_lateral_m_s'))} m/s lateral, "
            f"{_fmt(c.get('peak_slip_longitudinal_m_s'))} m/s along; smallest wheel load "
            f"{_fmt(c.get('min_wheel_load_N'))} N; roll/pitch {_fmt(c.get('peak_roll_rad'))}/"
            f"{_fmt(c.get('peak_pitch_rad'))} rad",
        )
        if twin:
            table.add_row(
                "vs the reduced model",
                f"end effectors {_fmt(twin.get('max_end_effector_distance_after_approach_m'))} m "
                f"apart after the approach; the model's path error "
                f"{_fmt(twin.get('max_path_error_after_approach'))} m",
            )
    elif plant.get("matches_model", True) and not plant.get("forces"):
        lyap = s["lyapunov_residual"]
        if lyap.get("samples"):
            table.add_row("lyapunov_residual (median, max)", _fmt([lyap["median"], lyap["max"]]))
        else:
            # e_z never rose above float64's resolution of the identity (a soft start).
            table.add_row("lyapunov_residual", "n/a: e_z stayed at rounding level throughout")
    else:
        # Vdot = -e_z^T K_d e_z holds only when the plant is the model: no residual to show.
        diff = [f"{k} = {_fmt(v)}" for k, v in plant.get("params", {}).items()]
        if plant.get("payload_kg"):
            diff.append(f"payload {_fmt(plant['payload_kg'])} kg")
        if plant.get("forces"):
            diff.append(f"{len(plant['forces'])} external force(s)")
        table.add_row("plant", ", ".join(diff) or "another model")
    table.add_row("solver steps", _fmt(s["solver"].get("num_steps", s["solver"].get("samples"))))
    return table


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
    csv: Annotated[
        bool,
        typer.Option(
            "--csv", help="Also write trajectory.csv (as text: about 1 s per 40 000 samples)."
        ),
    ] = False,
) -> None:
    """Simulate one scenario and write summary.json, trajectory.npz, figures, animation
    (and trajectory.csv with --csv)."""
    from pathfollow._jax import enable_compilation_cache
    from pathfollow.runner import run_scenario
    from pathfollow.scenario import load_scenario

    sc = load_scenario(scenario)
    folder = check_out_dir(out or Path("results") / sc.name)
    enable_compilation_cache()
    run = run_scenario(
        sc,
        folder,
        figures=not no_figures,
        animation=not no_animation,
        csv=csv,
        stage=console_stage,
    )
    Console().print(summary_table(run.result.summary, run.out))
    for warning in run.result.summary.get("warnings", []):
        print(f"pathfollow: warning: {warning}", file=sys.stderr)


@app.command("scenarios")
def scenarios_command() -> None:
    """List the built-in scenarios."""
    from pathfollow.scenario import builtin_names, load_scenario

    names = builtin_names()
    table = Table(title="built-in scenarios")
    # Whole names: they are what the user types (rich would cut the longer ones at 80 columns).
    table.add_column("name", no_wrap=True, min_width=max(len(n) for n in names))
    table.add_column("degree")
    table.add_column("frame")
    table.add_column("controller")
    table.add_column("description")
    for name in names:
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
    """Reproduce the paper's study: paper-k3 and paper-k4, every figure, the knot-spike,
    robustness and torque studies, report.md."""
    from pathfollow._jax import enable_compilation_cache
    from pathfollow.studies.paper import run_paper_study

    check_out_dir(out)
    enable_compilation_cache()
    summaries = run_paper_study(
        out,
        animation=not no_animation,
        log=lambda line: console.print(f"[bold]paper[/] {line}"),
        stage=console_stage,
        console=console,
    )
    for name, summary in summaries.items():
        Console().print(summary_table(summary, out / name))
    from pathfollow.errors import PathfollowError
    from pathfollow.studies.paper_checks import parse_checks

    checks = parse_checks((out / "report.md").read_text(encoding="utf-8"))
    failed = [c for c in checks if not c.met]
    console.print(
        f"[bold]paper[/] checks: {len(checks) - len(failed)} of {len(checks)} met "
        f"(report.md, {out / 'report.md'})"
    )
    if failed:
        lines = "; ".join(f"{c.name} = {c.value}, bound {c.bound}" for c in failed)
        raise PathfollowError(f"{len(failed)} check(s) of the paper's study not met: {lines}")


STUDIES = ("knot-spikes", "robustness", "torques", "speed-profile")


@app.command("study")
def study_command(
    name: Annotated[
        str,
        typer.Argument(help="The study: knot-spikes, robustness, torques or speed-profile."),
    ],
    out: Annotated[
        Path | None, typer.Option("--out", help="Result folder (default results/<study>).")
    ] = None,
    t_end: Annotated[
        float | None,
        typer.Option(
            "--t-end",
            help="robustness only: horizon of every run in s (default 12: the approach and "
            "the first knot).",
        ),
    ] = None,
) -> None:
    """Run a multi-run study: knot-spikes (control jumps at the knots vs offset and Ts),
    robustness (paper-k4 under payloads, mass errors, measurement noise and delay) or
    torques (paper-k4 against redundancy resolution, a soft start, actuator limits and the
    speed governor) or speed-profile (ur5-paper-path-fast-limits unlimited, with the
    reactive governor, and with the planned speed profile + governor)."""
    if name not in STUDIES:
        raise InputError("study", f"unknown study '{name}'; available: {', '.join(STUDIES)}")
    if t_end is not None and name != "robustness":
        raise InputError("--t-end", f"applies to the robustness study only, not to '{name}'")
    from pathfollow._jax import enable_compilation_cache, require_x64

    out = check_out_dir(out or Path("results") / name)
    if name == "robustness":
        from pathfollow.studies.robustness import robustness_study
        from pathfollow.studies.robustness_cases import DEFAULT_T_END, check_t_end

        horizon = DEFAULT_T_END if t_end is None else t_end
        check_t_end(horizon, "--t-end")
        require_x64()
        enable_compilation_cache()
        result = robustness_study(out, console=console, t_end=horizon)
    elif name == "torques":
        from pathfollow.studies.torques import torque_study

        require_x64()
        enable_compilation_cache()
        result = torque_study(out, console=console)
    elif name == "speed-profile":
        from pathfollow.studies.speed_profile import speed_profile_study

        require_x64()
        enable_compilation_cache()
        result = speed_profile_study(out, console=console)
    else:
        from pathfollow.studies.knot_spikes import knot_spike_study

        require_x64()
        enable_compilation_cache()
        result = knot_spike_study(out, console=console)
    # Plain text: the table's "[m]" and "![...](...)" are not rich markup.
    Console().print(result["markdown"], markup=False, highlight=False, soft_wrap=True)
