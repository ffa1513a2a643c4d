"""``pathfollow report DIR``: an interactive, self-contained ``report.html`` of a folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from pathfollow.cli._app import app
from pathfollow.errors import InputError

console = Console(stderr=True)


@app.command("report")
def report_command(
    folder: Annotated[
        Path, typer.Argument(help="A run folder (pathfollow run) or a sweep folder.")
    ],
) -> None:
    """Write DIR/report.html: the run in 3D with a time slider and its plots, or a sweep's
    variants (parallel coordinates, a clickable scatter, a table). Opens offline."""
    from pathfollow.cli.run_cmd import check_out_dir
    from pathfollow.viz.html_report import folder_kind, write_report

    if folder_kind(folder) is None:
        # write_report says why (missing, a file, neither kind) before anything is imported.
        write_report(folder)
    try:
        check_out_dir(folder, "DIR")
    except InputError as exc:
        raise InputError("DIR", f"{exc.message} (report.html is written into it)") from None
    if folder_kind(folder) == "run":
        # Drawing the robot compiles its kinematics: the persistent cache spares a rerun.
        from pathfollow._jax import enable_compilation_cache

        enable_compilation_cache()
    with console.status(f"writing {folder / 'report.html'}"):
        path = write_report(folder)
    print(path)
