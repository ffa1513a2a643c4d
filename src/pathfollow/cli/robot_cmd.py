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
from pathfollow.robot.urdf_tree import UrdfTree


def _deepest_link(tree: UrdfTree) -> str:
    return max(tree.links, key=lambda link: (len(tree.chain(link)), link))


def _limit(value: float) -> str:
    return "-" if not np.isfinite(value) else f"{value:.4g}"


def _model_tables(model: MobileManipulator, console: Console) -> None:
    labels = model.labels
    joints = Table(title="coordinates q and inputs u (z: the wheels' and joints' rates)")
    for column in ("q", "u", "range", "max speed", "max effort"):
        joints.add_column(column, justify="left" if column in ("q", "u") else "right")
    limits = getattr(model, "joint_limits", {})
    efforts = getattr(model, "effort_limits", None)
    speeds = getattr(model, "velocity_limits", None)
    wheels = [(labels.z[i], labels.u[i], labels.u_units[i], i) for i in range(model.n_eta)]
    for i, name in enumerate(labels.q[: model.n_p]):
        joints.add_row(f"{name} ({labels.q_units[i]})", "", "", "", "")
    for zname, uname, unit, i in wheels:
        joints.add_row(
            f"{zname} ({labels.z_units[i]})",
            f"{uname} ({unit})",
            "",
            _limit(speeds[i]) if speeds is not None else "-",
            _limit(efforts[i]) if efforts is not None else "-",
        )
    for k, name in enumerate(labels.q[model.n_p :]):
        j = model.n_eta + k
        lo, hi, v, e = limits.get(name, (np.inf, np.inf, np.inf, np.inf))
        joints.add_row(
            f"{name} ({labels.q_units[model.n_p + k]})",
            f"{labels.u[j]} ({labels.u_units[j]})",
            "-" if not (np.isfinite(lo) or np.isfinite(hi)) else f"{_limit(lo)}..{_limit(hi)}",
            _limit(v),
            _limit(e),
        )
    console.print(joints)
    masses, _ = model.body_inertias()
    masses = np.asarray(masses)
    names = getattr(model, "body_names", None)
    if names is not None:
        bodies = Table(title="rigid bodies")
        for column in ("body", "mass (kg)"):
            bodies.add_column(column, justify="left" if column == "body" else "right")
        for name, mass in zip(names, masses, strict=True):
            bodies.add_row(name, f"{mass:.4g}")
        console.print(bodies)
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
        from pathfollow.robot.urdf_tree import read_urdf

        path = Path(model)
        tree = read_urdf(path)
        built = urdf_robot(tree, end_effector=end_effector or _deepest_link(tree))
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
