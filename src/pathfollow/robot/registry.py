"""The robot models a scenario or the CLI can name (``[robot] model = "..."``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

from pathfollow.errors import InputError
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.params import RobotParams
from pathfollow.robot.reference_robot import UnicycleRPRParams, unicycle_rpr
from pathfollow.robot.urdf import to_urdf
from pathfollow.robot.urdf_base import BaseParams


@dataclass(frozen=True)
class RobotEntry:
    """How to build one named robot model.

    Attributes
    ----------
    name : str
        The registry key, e.g. ``"unicycle-rpr"``.
    summary : str
        One line for listings.
    params_type : type[RobotParams]
        Its parameter dataclass (defaults, validation, units).
    build : Callable[[RobotParams], MobileManipulator]
        Parameters to model.
    urdf : Callable[[RobotParams], str] or None
        Parameters to URDF text, where the model has one.
    params_key : str
        The scenario table of its parameters: ``"params"`` (``[robot.params]``) for models
        written here, ``"base"`` (``[robot.base]``, :class:`BaseParams`) for URDF robots.
    """

    name: str
    summary: str
    params_type: type[RobotParams]
    build: Callable[[Any], MobileManipulator] | None
    urdf: Callable[[Any], str] | None = None
    params_key: Literal["params", "base"] = "params"


@dataclass(frozen=True)
class UrdfSource:
    """A scenario's own URDF robot (``[robot] model = "urdf"``).

    Attributes
    ----------
    urdf : str
        The file.
    end_effector : str
        The link whose origin is the guidance point.
    actuated : tuple of str or None
        Joints of ``q`` (default: every movable joint but the wheels).
    locked : dict
        ``{joint: value}`` of the other movable joints (default 0).
    wheels : tuple of str or None
        ``(right, left)`` drive wheels, default found by name.
    """

    urdf: str
    end_effector: str
    actuated: tuple[str, ...] | None = None
    locked: Mapping[str, float] = field(default_factory=dict)
    wheels: tuple[str, str] | None = None


def _builtin(name: str) -> Callable[..., MobileManipulator]:
    def build(params: BaseParams, armature: Mapping[str, float] | None = None) -> MobileManipulator:
        from pathfollow.robot import builtin_urdf

        return getattr(builtin_urdf, name)(params, armature=armature)

    return build


ROBOT_MODELS: Mapping[str, RobotEntry] = MappingProxyType(
    {
        "unicycle-rpr": RobotEntry(
            name="unicycle-rpr",
            summary="differential-drive (unicycle) platform carrying an RPR arm "
            "(the reference robot, docs/robots.md)",
            params_type=UnicycleRPRParams,
            build=unicycle_rpr,
            urdf=to_urdf,
        ),
        "tiago": RobotEntry(
            name="tiago",
            summary="PAL TIAGo (example-robot-data): its differential drive, torso and 7-DOF "
            "arm, head locked",
            params_type=BaseParams,
            build=_builtin("tiago"),
            params_key="base",
        ),
        "tiago-geared": RobotEntry(
            name="tiago-geared",
            summary="tiago with an assumed rotor inertia (armature) on every actuated joint "
            "and wheel (N^2 I_rotor, docs/robots.md)",
            params_type=BaseParams,
            build=_builtin("tiago_geared"),
            params_key="base",
        ),
        "ur5-on-base": RobotEntry(
            name="ur5-on-base",
            summary="a UR5 arm (example-robot-data) on the reference robot's "
            "differential-drive platform",
            params_type=BaseParams,
            build=_builtin("ur5_on_base"),
            params_key="base",
        ),
        "urdf": RobotEntry(
            name="urdf",
            summary="your own URDF: an arm on a differential-drive base ([robot] urdf = ...)",
            params_type=BaseParams,
            build=None,
            params_key="base",
        ),
    }
)


def robot_entry(name: str) -> RobotEntry:
    """The registry entry for ``name``.

    Raises
    ------
    InputError
        ``robot.model``: unknown name (the message lists the available ones).
    """
    try:
        return ROBOT_MODELS[name]
    except (KeyError, TypeError):
        available = ", ".join(ROBOT_MODELS)
        raise InputError("robot.model", f"unknown model {name!r}; available: {available}") from None


def build_robot(
    name: str,
    params: RobotParams,
    urdf: UrdfSource | None = None,
    armature: Mapping[str, float] | None = None,
) -> MobileManipulator:
    """Build the model ``name`` from validated parameters (and its URDF for ``"urdf"``).

    ``armature`` (``{joint: kg m^2 or kg}``, the scenario's ``robot.armature``) applies to
    URDF robots (``params_key == "base"``).

    Raises
    ------
    InputError
        ``robot.urdf`` missing for the model ``"urdf"``, any error of the URDF, an armature
        for a model that is not a URDF robot or on a joint it does not drive.
    """
    entry = robot_entry(name)
    if armature and entry.params_key != "base":
        # The reference robot has no rotors of its own: its joints' inertias are parameters.
        raise InputError(
            f"robot.armature.{next(iter(armature))}",
            f"applies to URDF robots only; model {name!r} has its own parameters "
            "([robot.params]: the link and platform inertias)",
        )
    if entry.build is not None:
        return entry.build(params, armature=armature) if armature else entry.build(params)
    if urdf is None:
        raise InputError("robot.urdf", 'model "urdf" needs urdf = "path/to/robot.urdf"')
    from pathfollow.robot.urdf_robot import urdf_robot

    return urdf_robot(
        urdf.urdf,
        end_effector=urdf.end_effector,
        actuated=urdf.actuated,
        locked=urdf.locked,
        base=params,
        wheels=urdf.wheels,
        armature=armature,
    )


def make_robot(
    name: str,
    params: Mapping[str, Any] | None = None,
    urdf: UrdfSource | None = None,
    armature: Mapping[str, float] | None = None,
) -> MobileManipulator:
    """Build the model ``name`` with parameters overridden by ``params``.

    Parameters
    ----------
    name
        A key of :data:`ROBOT_MODELS`.
    params
        ``{parameter: value}`` overrides (a scenario's ``[robot.params]``, or ``[robot.base]``
        for URDF robots); ``None``: defaults.
    urdf
        The URDF robot, for the model ``"urdf"``.
    armature
        ``{joint: reflected rotor inertia}`` for URDF robots (kg m^2, kg if prismatic).

    Raises
    ------
    InputError
        Unknown model (``robot.model``), unknown or invalid parameter (``robot.params.*``,
        ``robot.base.*``), any error of the URDF.
    """
    entry = robot_entry(name)
    return build_robot(name, entry.params_type.from_mapping(params), urdf, armature)
