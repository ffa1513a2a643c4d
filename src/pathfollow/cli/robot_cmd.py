"""``pathfollow robot MODEL|FILE.urdf``: a robot's joints, limits, masses and parameters."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from pathfollow.cli._app import app
from pathfollow.errors import InputError
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.registry import ROBOT_MODELS, build_robot, robot_entry
from pathfollow.robot.urdf import write_text_atomic


def _deepest_link(path: Path) -> str:
    from pathfollow.robot.urdf_tree import read_urdf

    tree = read_urdf(path)
    return max(tree.links, key=lambda link: (len(tree.chain(link)), link))


def _limit(value: float) -> str:
    return "-" if not np.isfinite(value) else f"{value:.6g}"


def _model_tables(model: MobileManipulator, console: Console) -> None:
    labels = model.labels
    joints = Table(title="coordinates q, velocities z and inputs u")
    for column in ("q", "unit", "z", "u", "unit ", "lower", "upper", "max speed", "max effort"):
        joints.add_column(column, justify="left" if column in ("q", "z", "u") else "right")
    limits = getattr(model, "joint_limits", {})
    efforts = getattr(model, "effort_limits", None)
    for i, name in enumerate(labels.q):
        j = i - model.n_p + model.n_eta  # index in z of an arm joint
        z = labels.z[j] if i >= model.n_p else (labels.z[i] if i < model.n_eta else "")
        u = labels.u[j] if i >= model.n_p else (labels.u[i] if i < model.n_eta else "")
        u_unit = (
            labels.u_units[j] if i >= model.n_p else (labels.u_units[i] if i < model.n_eta else "")
        )
        lo, hi, v, e = limits.get(name, (np.inf, np.inf, np.inf, np.inf))
        if i < model.n_eta and efforts is not None:
            e = efforts[i]
            v = model.velocity_limits[i]
        joints.add_row(
            name,
            labels.q_units[i],
            z,
            u,
            u_unit,
            _limit(lo) if i >= model.n_p else "",
            _limit(hi) if i >= model.n_p else "",
            _limit(v),
            _limit(e),
        )
    console.print(joints)
    masses, _ = model.body_inertias()
    masses = np.asarray(masses)
    console.print(
        f"bodies: {len(masses)} (fixed and locked links merged), total mass "
        f"{masses.sum():.6g} kg; platform (with everything rigidly on it) {masses[0]:.6g} kg"
    )
    if hasattr(model, "wheel_radius"):
        console.print(
            f"differential drive: wheel radius {float(model.wheel_radius):.6g} m, half track "
            f"{float(model.half_track):.6g} m, wheel spin inertia "
            f"{', '.join(f'{v:.6g}' for v in np.asarray(model.wheel_inertia))} kg m^2"
        )
    if hasattr(model, "end_effector_name"):
        console.print(f"guidance point: the origin of link {model.end_effector_name!r}")
    console.print(
        f"n_q = {model.n_q}, n_z = {model.n_z}: redundancy n_z - 3 = {model.n_z - 3} "
        "(velocities beyond the three the path constraint fixes)"
    )


@app.command("robot")
def robot(
    model: Annotated[
        str,
        typer.Argument(
            help=f"A robot model ({', '.join(n for n in ROBOT_MODELS if n != 'urdf')}) or a "
            ".urdf file (an arm on a differential-drive base)."
        ),
    ],
    end_effector: Annotated[
        str | None,
        typer.Option(
            "--end-effector",
            help="For a .urdf file: the guidance-point link (default: the deepest link).",
        ),
    ] = None,
    urdf: Annotated[
        Path | None,
        typer.Option("--urdf", help="Write the model (default parameters) as a URDF file."),
    ] = None,
) -> None:
    """Print a robot's joints, limits, masses, parameters and redundancy; optionally export URDF."""
    console = Console()
    if model.lower().endswith(".urdf") or Path(model).is_file():
        from pathfollow.robot.urdf_robot import urdf_robot

        path = Path(model)
        link = end_effector or _deepest_link(path) if path.is_file() else end_effector
        built = urdf_robot(path, end_effector=link or "")
        console.print(f"[bold]{built.name}[/bold] from {path}")
        _model_tables(built, console)
        if urdf is not None:
            raise InputError("--urdf", "exports the built-in models only")
        return
    if end_effector is not None:
        raise InputError("--end-effector", "applies to .urdf files only")
    entry = robot_entry(model)
    if entry.build is None:
        raise InputError("model", "give the .urdf file itself: pathfollow robot path/to/robot.urdf")
    params = entry.params_type()
    built = build_robot(entry.name, params)
    table = Table(title=f"{entry.name}: {entry.summary}")
    for column in ("name", "value", "unit", "meaning"):
        table.add_column(column, justify="right" if column == "value" else "left")
    # A URDF with its own base defines its platform: of [robot.base] only gravity applies.
    own = getattr(built, "own_base", False)
    for name, value, unit, meaning in params.rows():
        if not own or name == "gravity":
            table.add_row(name, f"{value:.12g}", unit, meaning)
    console.print(table)
    _model_tables(built, console)
    console.print(
        "Coordinates, geometry and conventions: the Robots page of the documentation "
        "(docs/robots.md)."
    )
    if urdf is not None:
        if entry.urdf is None:
            raise InputError("--urdf", f"model {entry.name!r} has no URDF export")
        path = write_text_atomic(urdf, entry.urdf(params))
        console.print(f"wrote {path}")
