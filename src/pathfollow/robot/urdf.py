"""The reference robot as a URDF, generated from the same parameters as the JAX model.

The URDF describes the *unconstrained* system of eq. 13 (the rolling constraint is not
expressible in URDF): the planar base is a chain prismatic x -> prismatic y -> revolute z
whose three joint coordinates are ``(x, y, theta)``, followed by the arm. Every joint has
one position coordinate (URDF ``revolute``, never ``continuous``, which Pinocchio would
represent by ``(cos, sin)``), so the configuration vector is exactly
``q = (x, y, theta, q1, q2, q3)`` and the velocity vector is ``qdot``. Rigid-body
dynamics libraries (Pinocchio) then give the same ``Q``, ``C qdot`` and ``D``.

Frames: link frames sit at the joint origins. ``mount`` is fixed to the platform at
``(l, 0, h)``; joint 1 (z) and the carriage's prismatic joint 2 (z) start there, joint 3
(y) at the carriage, and link 3 runs along its local +z, so ``q3 = pi/2`` points it along
the arm's heading (a rotation by +q3 about +y takes +z to +x). The fixed frame
``end_effector`` is the rod's tip, the guidance point ``p(q)``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import quoteattr

from pathfollow.errors import InputError
from pathfollow.robot.reference_robot import UnicycleRPRParams

# Limits are required by the URDF schema for revolute/prismatic joints; dynamics
# algorithms ignore them, so they are set wide enough never to matter.
_BIG = 1.0e4


def _num(value: float) -> str:
    return repr(float(value))


def _link(name: str, mass: float | None = None, com_z: float = 0.0, diag=(0.0, 0.0, 0.0)) -> str:
    if mass is None:
        # No <inertial>: a massless dummy link (Pinocchio gives it zero inertia).
        return f"  <link name={quoteattr(name)}/>\n"
    ixx, iyy, izz = (_num(v) for v in diag)
    return (
        f"  <link name={quoteattr(name)}>\n"
        "    <inertial>\n"
        f'      <origin xyz="0 0 {_num(com_z)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_num(mass)}"/>\n'
        f'      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>\n'
        "    </inertial>\n"
        "  </link>\n"
    )


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0),
    axis: tuple[int, int, int] | None = None,
) -> str:
    origin = " ".join(_num(v) for v in xyz)
    lines = [
        f"  <joint name={quoteattr(name)} type={quoteattr(kind)}>",
        f"    <parent link={quoteattr(parent)}/>",
        f"    <child link={quoteattr(child)}/>",
        f'    <origin xyz="{origin}" rpy="0 0 0"/>',
    ]
    if axis is not None:
        lines.append(f'    <axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>')
        lines.append(
            f'    <limit lower="{-_BIG:g}" upper="{_BIG:g}" effort="{_BIG:g}" velocity="{_BIG:g}"/>'
        )
    lines.append("  </joint>")
    return "\n".join(lines) + "\n"


def to_urdf(
    params: UnicycleRPRParams | None = None,
    name: str = "unicycle_rpr",
    base: Literal["planar", "wheels"] = "planar",
) -> str:
    """URDF text of the reference robot (unconstrained, eq. 13) for ``params``.

    Parameters
    ----------
    params
        The robot's parameters; default: the reference robot's values (docs/robots.md).
    name
        The ``<robot name>``.
    base
        ``"planar"``: the platform on the chain prismatic x, prismatic y, revolute yaw (for
        rigid-body libraries). ``"wheels"``: the platform on a root link ``base_footprint``
        on the floor with two massless drive wheels (continuous joints
        ``wheel_right_joint``, ``wheel_left_joint`` at ``(0, -+b, R)``, axis +y), the form
        a mobile robot's URDF takes, which pathfollow's URDF route loads as a mobile
        manipulator.

    Returns
    -------
    str
        A URDF document. Joint order (and Pinocchio's ``q``): ``base_x, base_y, base_yaw,
        joint1, joint2, joint3`` = ``(x, y, theta, q1, q2, q3)``. Gravity is not part of
        URDF: set the simulator's gravity to ``(0, 0, -params.gravity)``.
    """
    p = params if params is not None else UnicycleRPRParams()
    rod = p.link3_mass * p.link3_length**2 / 12.0
    if base == "planar":
        root = [
            _link("world"),
            _link("base_x"),
            _link("base_y"),
            _joint("base_x", "prismatic", "world", "base_x", axis=(1, 0, 0)),
            _joint("base_y", "prismatic", "base_x", "base_y", axis=(0, 1, 0)),
            _joint("base_yaw", "revolute", "base_y", "platform", axis=(0, 0, 1)),
        ]
    elif base == "wheels":
        root = [_link("base_footprint"), _link("wheel_right_link"), _link("wheel_left_link")]
        root.append(_joint("base_footprint_joint", "fixed", "base_footprint", "platform"))
        for side, sign in (("right", -1.0), ("left", 1.0)):
            root.append(
                _joint(
                    f"wheel_{side}_joint",
                    "continuous",
                    "platform",
                    f"wheel_{side}_link",
                    xyz=(0.0, sign * p.half_track, p.wheel_radius),
                    axis=(0, 1, 0),
                )
            )
    else:
        raise InputError("base", f"must be 'planar' or 'wheels', got {base!r}")
    parts = [
        '<?xml version="1.0"?>\n',
        f"<!-- Generated by pathfollow from UnicycleRPRParams{p.to_dict()!r} -->\n",
        f"<robot name={quoteattr(name)}>\n",
        *root,
        _link("platform", p.platform_mass, 0.0, (0.0, 0.0, p.platform_inertia)),
        _link("mount"),
        _link("link1", p.link1_mass, 0.0, (0.0, 0.0, p.link1_inertia)),
        _link("link2", p.link2_mass, 0.0, (0.0, 0.0, p.link2_inertia)),
        _link("link3", p.link3_mass, 0.5 * p.link3_length, (rod, rod, 0.0)),
        _link("end_effector"),
        _joint(
            "mount_fixed", "fixed", "platform", "mount", xyz=(p.mount_offset, 0.0, p.mount_height)
        ),
        _joint("joint1", "revolute", "mount", "link1", axis=(0, 0, 1)),
        _joint("joint2", "prismatic", "link1", "link2", axis=(0, 0, 1)),
        _joint("joint3", "revolute", "link2", "link3", axis=(0, 1, 0)),
        _joint(
            "end_effector_fixed", "fixed", "link3", "end_effector", xyz=(0.0, 0.0, p.link3_length)
        ),
        "</robot>\n",
    ]
    return "".join(parts)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically: a temporary file in the same folder, then
    :func:`os.replace`, so a reader never sees a half-written file.

    Parameters
    ----------
    path
        Target file; missing parent folders are created.
    text
        Content (UTF-8).

    Returns
    -------
    Path
        The written path.

    Raises
    ------
    InputError
        ``--urdf``: the target is a directory or cannot be written.
    """
    target = Path(path)
    if target.is_dir():
        raise InputError("--urdf", f"{str(target)!r} is a directory, expected a file name")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise InputError("--urdf", f"cannot write {str(target)!r}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp creates the file 0600; give it the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
