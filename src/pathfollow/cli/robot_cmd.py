"""``pathfollow robot MODEL [--urdf FILE]``: a robot's parameters; export it as URDF."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from pathfollow.cli._app import app
from pathfollow.errors import InputError
from pathfollow.robot.registry import robot_entry
from pathfollow.robot.urdf import write_text_atomic


@app.command("robot")
def robot(
    model: Annotated[str, typer.Argument(help="Robot model name, e.g. unicycle-rpr.")],
    urdf: Annotated[
        Path | None,
        typer.Option("--urdf", help="Write the model (default parameters) as a URDF file."),
    ] = None,
) -> None:
    """Print a robot model's parameters (name, value, unit, meaning); optionally export URDF."""
    entry = robot_entry(model)
    params = entry.params_type()
    table = Table(title=f"{entry.name}: {entry.summary}")
    for column in ("name", "value", "unit", "meaning"):
        table.add_column(column, justify="right" if column == "value" else "left")
    for name, value, unit, meaning in params.rows():
        table.add_row(name, f"{value:.12g}", unit, meaning)
    console = Console()
    console.print(table)
    console.print(
        "Coordinates, geometry and conventions: the Robots page of the documentation "
        "(docs/robots.md)."
    )
    if urdf is not None:
        if entry.urdf is None:
            raise InputError("--urdf", f"model {entry.name!r} has no URDF export")
        path = write_text_atomic(urdf, entry.urdf(params))
        console.print(f"wrote {path}")
