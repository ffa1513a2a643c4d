"""``pathfollow sweep``: many variants of a scenario on Dask, one Parquet row each."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from pathfollow.cli._app import app
from pathfollow.cli.run_cmd import check_out_dir
from pathfollow.errors import PathfollowError

console = Console(stderr=True)


class Save(StrEnum):
    """What ``--save`` may add to the rows."""

    trajectories = "trajectories"


@contextlib.contextmanager
def _progress(name: str) -> Iterator[Any]:
    """A rich progress bar of variants done, with running and failed counts beside it.

    The bar is on stderr, where errors go: it starts with the sweep's first batch (after
    every check) and is cleared, not left as a line, when the sweep ends in an error, so
    the error stays the one line there. Notes (the dashboard, resuming) go to stdout.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(
        TextColumn(f"[bold]{name}[/]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("variants · {task.fields[running]} running · {task.fields[failed]} failed"),
        TimeElapsedColumn(),
        console=console,
    )
    task = bar.add_task("sweep", total=None, running=0, failed=0)
    shown: list[str] = []
    notes = Console()

    def on_event(kind: str, data: dict[str, Any]) -> None:
        if kind == "start":
            if data.get("previous") == "interrupted":
                notes.print("resuming a sweep that was interrupted (or killed) in this folder")
            if data["skipped"]:
                notes.print(
                    f"resuming: {data['skipped']} variants have rows already, "
                    f"{data['total']} to run in {data['batches']} batches"
                )
            bar.update(task, total=data["total"])
            bar.start()
        elif kind == "warning":
            print(f"warning: {data['message']}", file=sys.stderr)
        elif kind == "dashboard" and not shown:
            shown.append(data["address"] or "")
            address = data["address"] or "unavailable (pip install bokeh for the pages)"
            notes.print(f"Dask dashboard: {address}")
        elif kind == "progress":
            bar.update(task, completed=data["done"], running=data["running"], failed=data["failed"])

    try:
        yield on_event
    except BaseException:
        bar.live.transient = True  # the error, printed next, is the one line on stderr
        raise
    finally:
        bar.stop()


def _table(outcome: Any, name: str) -> Table:
    table = Table(title=f"sweep {name} → {outcome.out}", show_header=False)
    counts = ", ".join(f"{k} {v}" for k, v in outcome.counts.items() if v) or "none"
    table.add_row("rows", counts)
    table.add_row("run now", f"{len(outcome.computed)} variants in {outcome.batches} batches")
    if outcome.skipped:
        table.add_row("skipped (rows existed)", str(outcome.skipped))
    table.add_row("wall time", f"{outcome.wall_time_s:.1f} s")
    best = outcome.summary.get("best")
    if best:
        values = ", ".join(
            f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in best["values"].items()
        )
        table.add_row(
            "best (max path error after the approach)",
            f"{best['max_path_error_after_approach']:.3g} m at {values}",
        )
    for b in outcome.summary.get("sample_time", []):
        stable, bound = b["largest_stable_ts"], b["ts_bound"]
        where = ", ".join(f"{k} = {v}" for k, v in b["others"].items())
        text = f"{stable * 1e3:.4g} ms" if stable is not None else "none (the smallest Ts diverged)"
        if bound is not None:
            text += f" against the bound 2 λ_min(Q*)/k_d = {bound * 1e3:.4g} ms"
            if b["ratio"] is not None:
                text += f" (×{b['ratio']:.3g})"
        if b["smallest_unstable_ts"] is not None:
            text += f"; first unstable {b['smallest_unstable_ts'] * 1e3:.4g} ms"
        table.add_row("largest stable Ts" + (f" ({where})" if where else ""), text)
    if outcome.summary.get("figure"):
        table.add_row("figure", outcome.summary["figure"])
    return table


@app.command("sweep")
def sweep_command(
    sweep: Annotated[str, typer.Argument(help="A sweep file (TOML) or a built-in sweep name.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Result folder (default results/sweeps/<name>).")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="A Dask scheduler's address (tcp://host:port) or scheduler file; default: a "
            "local cluster. 'inline' runs the batches in this process, without Dask.",
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Local cluster size: at most one per core."),
    ] = None,
    chunk: Annotated[
        int | None,
        typer.Option("--chunk", min=1, help="Most variants per batch (default: the file's)."),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Skip the variants that have rows in --out.")
    ] = False,
    save: Annotated[
        Save | None, typer.Option("--save", help="Also save each variant's trajectory (npz).")
    ] = None,
) -> None:
    """Run a parameter sweep: variants in vmapped batches on Dask, rows in Parquet.

    Writes OUT/rows/part-*.parquet (a row per variant, a file per batch) and OUT/sweep.json.

    A sweep over controller.sample_time also draws OUT/sample-time.png.

    Exit code 1 when a variant raised (status "failed"); diverged variants are data.
    """
    from pathfollow.sweep import load_sweep
    from pathfollow.sweep.cluster import check_scheduler, check_workers
    from pathfollow.sweep.execution import run_sweep

    check_scheduler(scheduler)
    check_workers(workers, scheduler)
    definition = load_sweep(sweep)
    folder = check_out_dir(out or Path("results") / "sweeps" / definition.spec.name)
    with _progress(definition.spec.name) as on_event:
        outcome = run_sweep(
            definition,
            folder,
            scheduler=scheduler,
            workers=workers,
            chunk=chunk,
            resume=resume,
            save_trajectories=save is Save.trajectories,
            on_event=on_event,
        )
    Console().print(_table(outcome, definition.spec.name))
    from pathfollow.viz.html_report import report_available, write_sweep_report

    if report_available():
        Console().print(f"interactive report: {write_sweep_report(folder)}")
    failed = outcome.counts.get("failed", 0)
    if failed:
        raise PathfollowError(
            f"{failed} variant(s) of the sweep raised (status 'failed'); see the message column"
        )
