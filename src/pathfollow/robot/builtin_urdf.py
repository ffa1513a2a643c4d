"""Robots built from URDFs that nobody here wrote: PAL TIAGo and a UR5 on a base.

The URDFs come from ``example-robot-data`` (``pip install pathfollow[robots]``), found at
run time under its share folder in site-packages; none is copied into this repository.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from types import MappingProxyType

from pathfollow.errors import InputError
from pathfollow.robot.urdf_base import BaseParams
from pathfollow.robot.urdf_model import UrdfMobileManipulator
from pathfollow.robot.urdf_robot import urdf_robot
from pathfollow.robot.urdf_tree import UrdfTree, read_urdf

_SHARE = "cmeel.prefix/share/example-robot-data/robots"

TIAGO_ARM = tuple(f"arm_{i}_joint" for i in range(1, 8))

#: The rotor inertia reflected through each of TIAGo's gearboxes, ``N^2 I_rotor`` (kg m^2;
#: kg for the prismatic torso), of the model ``tiago-geared``. An assumption, not PAL's
#: data: the URDF has no rotor inertia and PAL's transmissions give reduction 1 (torques
#: at the joint). Taken as harmonic drives of N = 100 with rotors of 5e-5 (shoulder,
#: 39 N m), 2e-5 (elbow, 17.9 N m) and 3e-6 kg m^2 (wrist, 3-6.6 N m); a 4 mm-lead screw
#: with a 1e-5 kg m^2 rotor on the torso ((2 pi / 0.004)^2 1e-5 = 25 kg); N = 25 and
#: 1e-5 kg m^2 on each wheel. docs/robots.md gives the reasoning and the resulting
#: lambda_min(Q*).
TIAGO_ARMATURE: Mapping[str, float] = MappingProxyType(
    {
        "wheel_right_joint": 6.25e-3,
        "wheel_left_joint": 6.25e-3,
        "torso_lift_joint": 25.0,
        "arm_1_joint": 0.5,
        "arm_2_joint": 0.5,
        "arm_3_joint": 0.2,
        "arm_4_joint": 0.2,
        "arm_5_joint": 0.03,
        "arm_6_joint": 0.03,
        "arm_7_joint": 0.03,
    }
)


def example_robot_data(relative: str) -> Path:
    """The file ``relative`` (e.g. ``"ur_description/urdf/ur5_robot.urdf"``) of the
    installed ``example-robot-data``.

    Raises
    ------
    InputError
        ``robot.model``: the package is not installed, or lacks the file.
    """
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise InputError(
            "robot.model",
            "the built-in URDF robots need example-robot-data: pip install 'pathfollow[robots]'",
        ) from None
    path = Path(str(dist.locate_file(f"{_SHARE}/{relative}")))
    if not path.is_file():
        raise InputError(
            "robot.model", f"example-robot-data {dist.version} has no {relative} (looked in {path})"
        )
    return path


@functools.cache
def _tree(relative: str) -> UrdfTree:
    return read_urdf(example_robot_data(relative))


def tiago(
    params: BaseParams | None = None,
    armature: Mapping[str, float] | None = None,
    name: str = "tiago",
) -> UrdfMobileManipulator:
    """PAL TIAGo (``tiago_no_hand.urdf``): its own differential-drive base, the prismatic
    torso and the 7-DOF arm actuated (``n_z = 10``), the head locked at 0, the guidance
    point at the origin of ``arm_tool_link``.

    Parameters
    ----------
    params
        Only ``gravity`` applies (the platform is the URDF's).
    armature
        ``{joint: reflected rotor inertia}`` (default none, as the URDF).
    name
        The model's name.
    """
    given = {"gravity": params.gravity} if params is not None else None
    return urdf_robot(
        _tree("tiago_description/robots/tiago_no_hand.urdf"),
        end_effector="arm_tool_link",
        actuated=("torso_lift_joint", *TIAGO_ARM),
        locked={"head_1_joint": 0.0, "head_2_joint": 0.0},
        base=given,
        wheels=("wheel_right_joint", "wheel_left_joint"),
        name=name,
        armature=armature,
    )


def tiago_geared(
    params: BaseParams | None = None, armature: Mapping[str, float] | None = None
) -> UrdfMobileManipulator:
    """:func:`tiago` with :data:`TIAGO_ARMATURE` on its joints and wheels; ``armature``
    overrides it joint by joint."""
    return tiago(params, {**TIAGO_ARMATURE, **(armature or {})}, name="tiago-geared")


def ur5_on_base(
    params: BaseParams | None = None, armature: Mapping[str, float] | None = None
) -> UrdfMobileManipulator:
    """A UR5 (``ur5_robot.urdf``) on the reference robot's differential-drive platform, its
    ``base_link`` at (0.2, 0, 0.3) m in the platform frame with aligned axes (``n_z = 8``);
    the guidance point is the origin of ``tool0``.

    Parameters
    ----------
    params
        The platform (defaults: the reference robot's).
    armature
        ``{joint: reflected rotor inertia}`` of the arm's joints (default none, as the
        URDF); the platform's wheels have ``params.wheel_inertia``.
    """
    return urdf_robot(
        _tree("ur_description/urdf/ur5_robot.urdf"),
        end_effector="tool0",
        base=params if params is not None else BaseParams(),
        name="ur5-on-base",
        armature=armature,
    )
