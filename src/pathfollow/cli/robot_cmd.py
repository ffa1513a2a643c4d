"""``pathfollow robot MODEL|FILE.urdf|SCENARIO``: a robot's joints, limits, masses and
parameters, and the sample time its reduced inertia allows a digital controller."""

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


#: ``--Kd`` when neither it nor a scenario gives one: the paper's k_d.
DEFAULT_KD = 500.0


def _format_time(seconds: float) -> str:
    if not np.isfinite(seconds):
        return f"{seconds:g} s"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if abs(seconds) >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-9:.3g} ns"


def _sample_time_lines(
    model: MobileManipulator, q0: np.ndarray, kd: float, where: str
) -> list[str]:
    """``lambda_min(Q*(q0))``, the velocity it lies along, and the sample-time bound."""
    import equinox as eqx

    from pathfollow._jax import require_x64
    from pathfollow.robot.reduction import reduced_mass_matrix
    from pathfollow.runner import sample_time_bound

    require_x64()
    if q0.size != model.n_q:
        raise InputError("robot.q0", f"needs {model.n_q} values, got {q0.size}")
    q_star = np.asarray(eqx.filter_jit(reduced_mass_matrix)(model, q0))
    values, vectors = np.linalg.eigh(q_star)
    lam = float(values[0])
    k = int(np.argmax(np.abs(vectors[:, 0])))
    along = model.labels.z[k]
    bound = sample_time_bound(lam, kd)
    lines = [
        f"reduced inertia Q* at {where}: lambda_min = {lam:.4g} (kg m^2 or kg), mostly along "
        f"{along}"
    ]
    fixes = "a smaller K_d raises it"
    if hasattr(model, "joint_armature"):
        rotors = ", ".join(
            f"{name} {value:.4g}"
            for name, value in zip(model.labels.z, np.asarray(model.armature()), strict=True)
            if value > 0
        )
        lines.append(f"armature (wheel spin and robot.armature): {rotors or 'none'}")
        joint = "the wheels" if k < model.n_eta else model.joint_names[k - model.n_eta]
        fixes = f"more robot.armature on {joint}, or a smaller K_d, raises it"
    lines.append(
        f"digital controller: stable for Ts < 2 lambda_min(Q*)/K_d = {_format_time(bound)} at "
        f"K_d = {kd:g} ({fixes})"
    )
    return lines


def _model_tables(model: MobileManipulator, console: Console) -> None:
    labels = model.labels
    joints = Table(title="coordinates q and inputs u (z: the wheels' and joints' rates)")
    for column in ("q", "u", "range", "max speed", "max effort"):
        joints.add_column(column, justify="left" if column in ("q", "u") else "right")
    limits = model.joint_limits
    efforts = model.effort_limits
    speeds = model.velocity_limits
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
    names = model.body_names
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
    kd: Annotated[
        float | None,
        typer.Option(
            "--Kd",
            help=f"Velocity gain k_d of the sample-time bound (default {DEFAULT_KD:g}, or a "
            "scenario's largest controller.Kd).",
        ),
    ] = None,
) -> None:
    """Print a robot's joints, limits, masses, parameters and redundancy, lambda_min(Q*) and
    the largest stable sample time; optionally export URDF. A scenario (built-in name or
    .toml) gives its robot, armature, q0 and K_d."""
    console = Console()
    if kd is not None and not (np.isfinite(kd) and kd > 0):
        raise InputError("--Kd", f"must be a finite gain > 0, got {kd:g}")
    from pathfollow.scenario import builtin_names

    if model.lower().endswith(".toml") or (model not in ROBOT_MODELS and model in builtin_names()):
        _scenario_robot(model, kd, urdf, end_effector, console)
        return
    if model.lower().endswith(".urdf") or Path(model).is_file():
        from pathfollow.robot.urdf_robot import urdf_robot
        from pathfollow.robot.urdf_tree import read_urdf

        path = Path(model)
        tree = read_urdf(path)
        built = urdf_robot(tree, end_effector=end_effector or _deepest_link(tree))
        console.print(f"[bold]{built.name}[/bold] from {path}")
        _model_tables(built, console)
        for line in _sample_time_lines(built, np.zeros(built.n_q), kd or DEFAULT_KD, "q = 0"):
            console.print(line, soft_wrap=True)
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
    own = built.own_base
    for name, value, unit, meaning in params.rows():
        if not own or name == "gravity":
            table.add_row(name, f"{value:.12g}", unit, meaning)
    console.print(table)
    _model_tables(built, console)
    # The reference robot's q0 is the paper's (a scenario's default); others start at zero.
    if entry.name == "unicycle-rpr":
        from pathfollow.scenario_spec import RobotSpec

        q0, where = np.asarray(RobotSpec().q0, dtype=float), "the paper's q0"
    else:
        q0, where = np.zeros(built.n_q), "q = 0 (a scenario's q0: pathfollow robot SCENARIO)"
    for line in _sample_time_lines(built, q0, kd or DEFAULT_KD, where):
        console.print(line, soft_wrap=True)
    console.print(
        "Coordinates, geometry and conventions: the Robots page of the documentation "
        "(docs/robots.md)."
    )
    if urdf is not None:
        if entry.urdf is None:
            raise InputError("--urdf", f"model {entry.name!r} has no URDF export")
        path = write_text_atomic(urdf, entry.urdf(params))
        console.print(f"wrote {path}")


def _scenario_robot(
    name: str, kd: float | None, urdf: Path | None, end_effector: str | None, console: Console
) -> None:
    """``pathfollow robot SCENARIO``: the scenario's robot at its q0 and its K_d."""
    from pathfollow.scenario import load_scenario, robot_model

    if urdf is not None or end_effector is not None:
        raise InputError(
            "--urdf" if urdf is not None else "--end-effector", "does not apply to a scenario"
        )
    sc = load_scenario(name)
    built = robot_model(sc)
    gain = kd if kd is not None else float(np.max(np.asarray(sc.controller.Kd, dtype=float)))
    console.print(f"[bold]{sc.robot.model}[/bold] of scenario {sc.name}")
    _model_tables(built, console)
    q0 = np.asarray(sc.robot.q0, dtype=float)
    for line in _sample_time_lines(built, q0, gain, "the scenario's q0"):
        console.print(line, soft_wrap=True)
    ts = sc.controller.sample_time
    if ts > 0:
        console.print(f"the scenario's controller.sample_time: {_format_time(ts)}")
