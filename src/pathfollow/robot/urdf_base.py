"""The differential-drive platform of a URDF robot: its parameters, and finding its wheels.

An arm-only URDF is mounted on a platform given by :class:`BaseParams`; a URDF with its own
base has wheel joints, which :func:`find_wheels` finds by name.
"""

from __future__ import annotations

from dataclasses import dataclass

from pathfollow.errors import InputError
from pathfollow.robot.params import RobotParams, param
from pathfollow.robot.urdf_tree import UrdfTree


@dataclass(frozen=True)
class BaseParams(RobotParams):
    """The differential-drive platform of a URDF robot, and gravity (SI units).

    For a URDF that contains the base (wheel joints), only ``gravity`` applies: the rest
    comes from the URDF. For an arm-only URDF the defaults are the reference robot's
    platform, with the arm's root link mounted at ``mount_*`` in the platform frame.
    """

    FIELD_PREFIX = "robot.base"

    wheel_radius: float = param(0.1, "m", "wheel radius R", "positive")
    half_track: float = param(0.3, "m", "half the distance between the wheels b", "positive")
    mass: float = param(30.0, "kg", "platform mass", "positive")
    com_x: float = param(0.0, "m", "platform centre of mass ahead of the axle midpoint", "finite")
    com_y: float = param(0.0, "m", "platform centre of mass left of the axle midpoint", "finite")
    yaw_inertia: float = param(
        1.5, "kg m^2", "platform yaw inertia about its centre of mass", "nonnegative"
    )
    wheel_inertia: float = param(0.0, "kg m^2", "spin inertia of each wheel", "nonnegative")
    wheel_effort: float = param(
        float("inf"), "N m", "wheel torque limit (reported, not enforced)", "positive"
    )
    mount_x: float = param(0.2, "m", "arm root ahead of the axle midpoint", "finite")
    mount_y: float = param(0.0, "m", "arm root left of the axle midpoint", "finite")
    mount_z: float = param(0.3, "m", "arm root above the floor", "finite")
    mount_yaw: float = param(0.0, "rad", "arm root yaw relative to the platform", "finite")
    gravity: float = param(9.81, "m/s^2", "gravitational acceleration g (along -z)", "nonnegative")

    def __post_init__(self) -> None:
        # wheel_effort may be inf (no limit); every other field must be finite.
        effort = self.wheel_effort
        if effort == float("inf"):
            object.__setattr__(self, "wheel_effort", 1.0)
            super().__post_init__()
            object.__setattr__(self, "wheel_effort", float("inf"))
        else:
            super().__post_init__()


#: The platform parameters that a URDF with its own base defines itself.
PLATFORM_FIELDS = (
    "wheel_radius",
    "half_track",
    "mass",
    "com_x",
    "com_y",
    "yaw_inertia",
    "wheel_inertia",
    "wheel_effort",
    "mount_x",
    "mount_y",
    "mount_z",
    "mount_yaw",
)


def find_wheels(tree: UrdfTree) -> tuple[str, str] | None:
    """The ``(right, left)`` drive-wheel joints of ``tree`` by name, or None (no wheels).

    Movable joints whose names contain ``wheel`` and ``right`` / ``left`` (not ``caster``).

    Raises
    ------
    InputError
        ``robot.wheels``: wheels found, but not exactly one on each side.
    """
    movable = [tree.joint_map[n] for n in tree.movable()]

    def side(word: str) -> list[str]:
        return [
            j.name
            for j in movable
            if "wheel" in j.name.lower()
            and word in j.name.lower()
            and "caster" not in j.name.lower()
        ]

    right, left = side("right"), side("left")
    if not right and not left:
        return None
    if len(right) != 1 or len(left) != 1:
        raise InputError(
            "robot.wheels",
            f"{tree.source}: cannot tell the two drive wheels apart (right: {right}, left: "
            f"{left}); name them with wheels = [right, left]",
        )
    return right[0], left[0]
