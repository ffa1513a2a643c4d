"""Scenario files (TOML): loading, checks across fields, built-in scenarios.

The schema is :mod:`pathfollow.scenario_spec` (:class:`~pathfollow.scenario_spec.Scenario`
and its tables), the wording of validation errors :mod:`pathfollow.scenario_errors`.
Every field has a default except the path's control points; unknown keys are errors with
the nearest valid key suggested. Any invalid value raises :class:`InputError` naming the
field (dotted, list positions in brackets, e.g. ``controller.Kd`` or
``path.control_points[0][2]``), the value and what would be valid.

Numbers are strict: ``degree = "3"`` or ``udot = true`` are errors, not silently
converted: in a hand-written file a quoted number or a boolean where a number belongs
usually means the file does not say what its author meant.
"""

from __future__ import annotations

import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from pathfollow.errors import InputError, not_found_error
from pathfollow.scenario_errors import describe_error
from pathfollow.scenario_spec import MUJOCO_KEYS, PlantSpec, RobotSpec, Scenario, show_value


def _name_problem(name: str) -> str | None:
    # The name becomes the default result folder results/<name>: one plain path segment.
    if not name.strip() or name != name.strip():
        return "must not be empty or start or end with spaces"
    if any(c in name for c in "/\\") or any(ord(c) < 32 for c in name):
        return "must not contain '/', '\\' or control characters"
    if name.startswith("."):
        return "must not start with '.'"
    if len(name) > 100:
        return f"must be at most 100 characters, got {len(name)}"
    return None


def _check_name(name: str) -> None:
    problem = _name_problem(name)
    if problem:
        raise InputError(
            "name", f"{problem} (it names the result folder results/<name>), got {show_value(name)}"
        )


def _name_from_stem(stem: str) -> str:
    """A valid scenario name made from a file name (used when the file sets none)."""
    if _name_problem(stem) is None:
        return stem
    cleaned = re.sub(r"[\s/\\\x00-\x1f]+", "-", stem).strip("-").lstrip(".")[:100]
    return cleaned or "scenario"


_URDF_KEYS = ("urdf", "end_effector", "actuated", "locked", "wheels")


def _check_robot(robot: RobotSpec, plant: PlantSpec | None) -> None:
    # Unknown or unphysical [robot.params] are reported at load time, before any model is
    # built (the model's own constructor checks them again for the Python API).
    from pathfollow.robot.registry import robot_entry

    entry = robot_entry(robot.model)
    other = "params" if entry.params_key == "base" else "base"
    if getattr(robot, other):
        raise InputError(
            f"robot.{other}",
            f"model {robot.model!r} takes its parameters from [robot.{entry.params_key}]",
        )
    if robot.model == "urdf":
        for key in ("urdf", "end_effector"):
            if getattr(robot, key) is None:
                raise InputError(f"robot.{key}", 'required with model = "urdf"')
    else:
        for key in _URDF_KEYS:
            value = getattr(robot, key)
            if value not in (None, {}):
                raise InputError(
                    f"robot.{key}", f'only for model = "urdf" (the model is {robot.model!r})'
                )
    entry.params_type.from_mapping(robot.parameters())
    if plant is not None:
        plant_params(robot, plant)
        if plant.kind != "mujoco":
            for key in MUJOCO_KEYS:
                if getattr(plant, key) is not None:
                    raise InputError(f"plant.{key}", 'only for kind = "mujoco"')


def _check_mujoco(scenario: Scenario) -> None:
    # At load, before anything is built: a bad setting would otherwise surface in the
    # middle of a run as MuJoCo's own warning (and a MUJOCO_LOG.TXT in the cwd).
    try:
        from pathfollow.sim.mujoco_model import check_stepping
        from pathfollow.sim.mujoco_settings import MujocoSettings
    except ImportError:
        raise InputError(
            "plant.kind", "\"mujoco\" needs MuJoCo: pip install 'pathfollow[mujoco]'"
        ) from None
    assert scenario.plant is not None
    settings = MujocoSettings(**scenario.plant.mujoco_settings())
    try:
        t_end: float | None = scenario.run_duration()
    except ValueError:
        t_end = None  # by reference.speed: known once prepare has measured the path
    check_stepping(settings, scenario.controller.sample_time, t_end)


def plant_params(robot: RobotSpec, plant: PlantSpec) -> tuple[str, Any]:
    """The plant's model name and validated parameters: ``[robot.params]``, then ``[plant.params]``.

    Raises
    ------
    InputError
        Named ``plant.model`` or ``plant.params.<name>``.
    """
    from pathfollow.robot.registry import robot_entry

    name = plant.model if plant.model is not None else robot.model
    try:
        entry = robot_entry(name)
    except InputError as exc:
        raise InputError("plant.model", exc.message) from None
    # The robot's own overrides carry over only to the same kind of robot.
    base = robot.parameters() if name == robot.model else {}
    try:
        return name, entry.params_type.from_mapping(base | dict(plant.params))
    except InputError as exc:
        # [robot.params] were validated before: the offending key is one of [plant.params].
        field = exc.field.replace(f"robot.{entry.params_key}", "plant.params", 1)
        raise InputError(field, exc.message) from None


def _fit_waypoints(scenario: Scenario) -> Scenario:
    """The scenario with a path given by waypoints fitted into control points and knots."""
    from pathfollow.geometry.waypoints import WAYPOINT_KEYS, fit_path, has_waypoints

    ps = scenario.path
    table = ps.model_dump()
    if not has_waypoints(table):
        if ps.control_points is None:
            raise InputError("path", "needs one of control_points, waypoints or waypoints_file")
        for key in WAYPOINT_KEYS:
            if table[key] is not None:
                raise InputError(f"path.{key}", "only with waypoints or waypoints_file")
        return scenario
    given = ps.model_fields_set
    table.update({key: None for key in ("degree", "domain") if key not in given})
    fitted = fit_path(table).path
    update: dict[str, Any] = dict.fromkeys(WAYPOINT_KEYS)
    update |= {
        "control_points": fitted.control_points.tolist(),
        "knots": fitted.knots.tolist(),
        "degree": fitted.degree,
        "domain": fitted.domain,
    }
    return scenario.model_copy(update={"path": ps.model_copy(update=update)})


def _waypoints_beside(data: dict[str, Any], folder: Path) -> None:
    """A relative ``path.waypoints_file`` lies beside the scenario file: make it absolute."""
    table = data.get("path")
    if isinstance(table, dict) and isinstance(table.get("waypoints_file"), str):
        name = Path(table["waypoints_file"]).expanduser()
        table["waypoints_file"] = str(name if name.is_absolute() else (folder / name).resolve())


def scenario_from_mapping(data: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a mapping (a parsed TOML file) into a :class:`Scenario`.

    Raises
    ------
    InputError
        Naming the first offending field, its value and what would be valid.
    """
    if not isinstance(data, dict):
        raise InputError(source, f"must be a TOML table, got {show_value(data)}")
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        field, message = describe_error(exc.errors()[0], data)
        raise InputError(field, message) from None
    _check_name(scenario.name)
    scenario = _fit_waypoints(scenario)
    _check_robot(scenario.robot, scenario.plant)
    if scenario.plant is not None and scenario.plant.kind == "mujoco":
        _check_mujoco(scenario)
    if scenario.controller.governor is not None and scenario.robot.effort_limits is None:
        raise InputError(
            "controller.governor",
            "keeps the torques within the actuators' limits: set robot.effort_limits (a list, "
            'one per input, or "urdf" for a URDF robot\'s own)',
        )
    if scenario.controller.speed_profile is not None and scenario.controller.governor is None:
        raise InputError(
            "controller.speed_profile",
            "is followed with the reactive speed governor, which handles what the plan cannot "
            "foresee: add controller.governor (e.g. { margin = 0.9 }) and robot.effort_limits",
        )
    return scenario


def builtin_names() -> list[str]:
    """Names of the scenarios shipped with pathfollow."""
    folder = resources.files("pathfollow") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _read_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("scenario", f"'{source}' is not valid TOML: {exc}") from None
    except RecursionError:
        # tomllib parses nested arrays recursively; no scenario nests more than 3 deep.
        raise InputError("scenario", f"'{source}' nests arrays or tables too deeply") from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file.

    Raises
    ------
    InputError
        Unknown name, missing/unreadable file, a folder, invalid UTF-8 or TOML, invalid
        contents.
    """
    text_name = str(name_or_path)
    if text_name in builtin_names():
        folder = resources.files("pathfollow") / "scenarios"
        text = (folder / f"{text_name}.toml").read_text(encoding="utf-8")
        data = _read_toml(text, text_name)
        _waypoints_beside(data, Path(str(folder)))
        return scenario_from_mapping(data, text_name)
    path = Path(text_name)
    if not text_name.strip() or not path.exists():
        raise not_found_error("scenario", "scenario", text_name, builtin_names())
    if path.is_dir():
        raise InputError("scenario", f"'{text_name}' is a folder, not a TOML file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError("scenario", f"cannot read '{text_name}': {exc.strerror or exc}") from None
    try:
        # utf-8-sig: a byte-order mark, which some editors add, is not an error.
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            "scenario",
            f"'{text_name}' is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
            f"{exc.start}); TOML files must be UTF-8",
        ) from None
    data = _read_toml(text, text_name)
    data.setdefault("name", _name_from_stem(path.stem))
    _waypoints_beside(data, path.parent)
    robot = data.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("urdf"), str):
        # A URDF named by a relative path lies beside the scenario file.
        urdf = Path(robot["urdf"]).expanduser()
        robot["urdf"] = str(urdf if urdf.is_absolute() else (path.parent / urdf).resolve())
    return scenario_from_mapping(data, text_name)


def robot_model(scenario: Scenario) -> Any:
    """The controller's model of the scenario's robot (``[robot]``), as
    :func:`pathfollow.runner.prepare` builds it: a
    :class:`~pathfollow.robot.MobileManipulator`."""
    from pathfollow.robot.registry import make_robot

    return make_robot(
        scenario.robot.model,
        scenario.robot.parameters(),
        scenario.robot.urdf_source(),
        scenario.robot.armature,
    )
