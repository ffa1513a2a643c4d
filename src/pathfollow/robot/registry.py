"""The robot models a scenario or the CLI can name (``[robot] model = "..."``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from pathfollow.errors import InputError
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.params import RobotParams
from pathfollow.robot.reference_robot import UnicycleRPRParams, unicycle_rpr
from pathfollow.robot.urdf import to_urdf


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
    """

    name: str
    summary: str
    params_type: type[RobotParams]
    build: Callable[[Any], MobileManipulator]
    urdf: Callable[[Any], str] | None = None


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


def make_robot(name: str, params: Mapping[str, Any] | None = None) -> MobileManipulator:
    """Build the model ``name`` with parameters overridden by ``params``.

    Parameters
    ----------
    name
        A key of :data:`ROBOT_MODELS`.
    params
        ``{parameter: value}`` overrides (a scenario's ``[robot.params]``); ``None``: defaults.

    Raises
    ------
    InputError
        Unknown model (``robot.model``), unknown or invalid parameter (``robot.params.*``).
    """
    entry = robot_entry(name)
    return entry.build(entry.params_type.from_mapping(params))
