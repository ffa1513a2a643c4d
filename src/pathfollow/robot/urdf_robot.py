"""A mobile manipulator described by a URDF: a differential-drive base carrying any arm.

Coordinates (the conventions of docs/robots.md):

    q = (x, y, theta, actuated joints in URDF order),   z = (omega_R, omega_L, joint rates)

where ``(x, y, theta)`` is the pose in the floor plane of the platform frame: the URDF's
root link when the URDF contains the base (its wheel joints found by name), or the frame
of a platform given by :class:`BaseParams` on which the URDF's root is mounted. The root
must lie under the axle midpoint. ``omega_R, omega_L`` are the wheel joints' own rates
(their URDF axis and sign), so ``eta`` is what a wheel encoder reads.

The tree is reduced to one rigid body per *moving frame*: the platform and the child link
of every actuated joint. Every link attached to a moving frame through fixed joints or
locked joints (given values) is merged into it (mass, centre of mass, parallel-axis
inertia). Wheels are merged into the platform as axisymmetric rotors: their mass and
inertia move with the platform, their spin inertia about the axle enters ``Q*`` as an
armature (:meth:`~pathfollow.robot.description.MobileManipulator.armature`). The part of a
wheel's inertia that is not symmetric about its axle (it would make the dynamics depend on
the wheel's angle, which is not a coordinate) is dropped; for TIAGo it is ~1e-8 kg m^2.

Sizes are static fields of the instance; every physical number (placements, axes, masses,
inertias, wheel geometry, gravity) is an array leaf, so one compilation serves every
parameter set and a batch may vary them.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pathfollow.errors import InputError
from pathfollow.robot.description import placement
from pathfollow.robot.urdf_base import PLATFORM_FIELDS, BaseParams, find_wheels
from pathfollow.robot.urdf_model import UrdfMobileManipulator
from pathfollow.robot.urdf_tree import MOVABLE, Joint, UrdfTree, pose_matrix, read_urdf

_AXIS_TOL = 1e-6

#: Most actuated joints (arm coordinates) of a URDF robot, checked before anything is
#: compiled: the closed loop's program grows fast with their number (16 joints: 1.8 GB
#: and 8 minutes to compile and run on the project's 2-core machine; docs/robots.md).
#: TIAGo, the largest built in, has 8.
MAX_ACTUATED = 16


@dataclass
class _Body:
    mass: float = 0.0
    first: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))  # sum m c
    second: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((3, 3))
    )  # sum I + m c c^T terms

    def add(self, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
        """Add a body of ``mass`` at ``com`` with ``inertia`` about its centre (frame axes)."""
        self.mass += mass
        self.first = self.first + mass * com
        # Inertia about the frame origin: I_c + m (|c|^2 1 - c c^T).
        self.second = self.second + inertia + mass * (com @ com * np.eye(3) - np.outer(com, com))

    def central(self) -> tuple[float, np.ndarray, np.ndarray]:
        if self.mass <= 0.0:
            return 0.0, np.zeros(3), np.zeros((3, 3))
        com = self.first / self.mass
        inertia = self.second - self.mass * (com @ com * np.eye(3) - np.outer(com, com))
        return self.mass, com, 0.5 * (inertia + inertia.T)


def _motion(joint: Joint, value: float) -> np.ndarray:
    out = np.eye(4)
    if joint.kind == "prismatic":
        out[:3, 3] = joint.axis * value
    else:
        k = np.array(
            [
                [0.0, -joint.axis[2], joint.axis[1]],
                [joint.axis[2], 0.0, -joint.axis[0]],
                [-joint.axis[1], joint.axis[0], 0.0],
            ]
        )
        out[:3, :3] = np.eye(3) + np.sin(value) * k + (1.0 - np.cos(value)) * (k @ k)
    return out


def urdf_robot(
    urdf: str | Path | UrdfTree,
    *,
    end_effector: str,
    actuated: Sequence[str] | None = None,
    locked: Mapping[str, float] | None = None,
    base: BaseParams | Mapping[str, Any] | None = None,
    wheels: tuple[str, str] | None = None,
    name: str | None = None,
    armature: Mapping[str, float] | None = None,
) -> UrdfMobileManipulator:
    """Build the mobile manipulator of a URDF.

    Parameters
    ----------
    urdf
        A URDF file (or a tree read by :func:`~pathfollow.robot.urdf_tree.read_urdf`).
    end_effector
        The link whose origin is the guidance point ``p(q)``.
    actuated
        Joints that are coordinates of ``q``, in any order (``q`` follows the URDF's order);
        default: every movable joint but the wheels.
    locked
        ``{joint: value}`` for movable joints that are not actuated (default 0).
    base
        :class:`BaseParams` (or a mapping of them). With a URDF that has wheel joints only
        ``gravity`` may be given; otherwise the platform comes from here.
    wheels
        ``(right, left)`` wheel joints; default: the movable joints whose names contain
        ``wheel`` and ``right`` / ``left`` (none: an arm-only URDF).
    name
        The model's name (default: the URDF's ``<robot name>``).
    armature
        ``{joint: value}``: the reflected inertia of the joint's rotor (``N^2 I_rotor``; kg
        m^2 for a revolute joint or a wheel, kg for a prismatic joint), added to ``Q*`` on
        the joint's velocity (:meth:`UrdfMobileManipulator.armature`); actuated joints and
        drive wheels only, default 0.

    Raises
    ------
    InputError
        A named link or joint that does not exist, an actuated joint that is fixed or a
        wheel, wheels not on the root's lateral axis or not symmetric about it, base
        parameters given for a URDF that has its own base, more than
        :data:`MAX_ACTUATED` actuated joints; an armature (``robot.armature.<joint>``) on
        an unknown, fixed or locked joint, or negative or not finite.
    """
    tree = urdf if isinstance(urdf, UrdfTree) else read_urdf(urdf)
    if isinstance(base, BaseParams):
        params = base
        defaults = BaseParams().to_dict()
        given = {k: v for k, v in base.to_dict().items() if v != defaults[k]}
    else:
        given = dict(base) if base is not None else None
        params = BaseParams.from_mapping(given)
    locked = dict(locked or {})
    wheel_names = wheels if wheels is not None else find_wheels(tree)
    if wheel_names is not None:
        for w in wheel_names:
            tree.joint(w, "robot.wheels")
        if given:
            extra = sorted(set(given) & set(PLATFORM_FIELDS))
            if extra:
                raise InputError(
                    f"robot.base.{extra[0]}",
                    f"{tree.source} has its own base (wheel joints {wheel_names[0]!r}, "
                    f"{wheel_names[1]!r}): its platform comes from the URDF; only gravity "
                    "may be set",
                )
    movable = tree.movable()
    if actuated is None:
        act = [n for n in movable if wheel_names is None or n not in wheel_names]
    else:
        for n in actuated:
            j = tree.joint(n, "robot.actuated")
            if j.kind not in MOVABLE:
                raise InputError("robot.actuated", f"joint {n!r} is {j.kind}, not movable")
            if wheel_names is not None and n in wheel_names:
                raise InputError("robot.actuated", f"joint {n!r} is a drive wheel")
        if len(set(actuated)) != len(actuated):
            raise InputError("robot.actuated", "lists a joint twice")
        act = [n for n in movable if n in set(actuated)]
    for n in locked:
        j = tree.joint(n, f"robot.locked.{n}")
        if n in act or j.kind not in MOVABLE or (wheel_names and n in wheel_names):
            raise InputError(
                f"robot.locked.{n}", "only movable joints that are not actuated can be locked"
            )
    tree.link(end_effector, "robot.end_effector")
    if len(act) > MAX_ACTUATED:
        raise InputError(
            "robot.actuated" if actuated is not None else "robot.urdf",
            f"{tree.source}: {len(act)} actuated joints, more than the {MAX_ACTUATED} a model "
            "may have (the compiled program grows fast with their number; docs/robots.md); list at "
            f"most {MAX_ACTUATED} in robot.actuated and lock the others (robot.locked)",
        )

    joints = tree.joint_map
    frame_of_joint = {n: k + 1 for k, n in enumerate(act)}
    parent_joint = tree.parent_joint

    # Every link's moving frame and its pose in that frame (locked joints at their values).
    frame: dict[str, int] = {}
    pose: dict[str, np.ndarray] = {}
    wheel_links: set[str] = set()
    if wheel_names is None:
        mount = pose_matrix(
            (params.mount_x, params.mount_y, params.mount_z), (0, 0, params.mount_yaw)
        )
    else:
        mount = np.eye(4)
    placements = np.tile(np.eye(4), (len(act), 1, 1))

    def visit(start: str) -> None:
        # Iterative: a long chain listed leaf first would otherwise recurse once per link.
        pending = [start]
        while pending[-1] != tree.root and pending[-1] not in frame:
            pending.append(parent_joint[pending[-1]].parent)
        for link in reversed(pending):
            place(link)

    def place(link: str) -> None:
        if link in frame:
            return
        if link == tree.root:
            frame[link], pose[link] = 0, mount
            return
        j = parent_joint[link]
        if j.name in frame_of_joint:
            k = frame_of_joint[j.name]
            placements[k - 1] = pose[j.parent] @ j.origin
            frame[link], pose[link] = k, np.eye(4)
            return
        if j.parent in wheel_links or (wheel_names is not None and j.name in wheel_names):
            wheel_links.add(link)
        value = (
            0.0 if j.kind == "fixed" or j.name in (wheel_names or ()) else locked.get(j.name, 0.0)
        )
        motion = np.eye(4) if j.kind == "fixed" else _motion(j, value)
        frame[link], pose[link] = frame[j.parent], pose[j.parent] @ j.origin @ motion

    for link in tree.links:
        visit(link)
    parents = tuple(frame[joints[n].parent] for n in act)
    # Frames in an order where parents come first (the URDF's joint order may not be).
    depth = {0: 0}
    for k in range(1, len(act) + 1):
        chain, f = 0, k
        while f != 0:
            f = parents[f - 1]
            chain += 1
        depth[k] = chain
    order = tuple(sorted(range(1, len(act) + 1), key=lambda k: depth[k]))
    n_f = len(act) + 1
    ancestors = []
    for b in range(n_f):
        row = [False] * len(act)
        f = b
        while f != 0:
            row[f - 1] = True
            f = parents[f - 1]
        ancestors.append(tuple(row))

    # Wheel geometry, from the URDF where it has wheels.
    bodies = [_Body() for _ in range(n_f)]
    wheel_spin = [params.wheel_inertia, params.wheel_inertia]
    efforts = [params.wheel_effort, params.wheel_effort]
    velocities = [float("inf"), float("inf")]
    signs = (1.0, 1.0)
    r, b = params.wheel_radius, params.half_track
    if wheel_names is None:
        bodies[0].add(
            params.mass,
            np.array([params.com_x, params.com_y, 0.0]),
            np.diag([0.0, 0.0, params.yaw_inertia]),
        )
    else:
        centres, axes_root = [], []
        for w in wheel_names:
            j = joints[w]
            if frame[j.parent] != 0:
                raise InputError(
                    "robot.wheels", f"wheel joint {w!r} does not hang rigidly from the root link"
                )
            place = pose[j.parent] @ j.origin
            centres.append(place[:3, 3])
            axes_root.append(place[:3, :3] @ j.axis)
        sgn = []
        for w, a in zip(wheel_names, axes_root, strict=True):
            if abs(abs(a[1]) - 1.0) > _AXIS_TOL:
                raise InputError(
                    f"urdf joint {w!r}",
                    f"{tree.source}: a drive wheel's axis must be the root link's lateral (y) "
                    f"axis, got {np.round(a, 6).tolist()}",
                )
            sgn.append(float(np.sign(a[1])))
        signs = (sgn[0], sgn[1])
        (xr, yr, zr), (xl, yl, zl) = centres
        if not (yr < 0.0 < yl):
            raise InputError(
                "robot.wheels",
                f"{tree.source}: the right wheel {wheel_names[0]!r} must be at y < 0 and the "
                f"left {wheel_names[1]!r} at y > 0 of the root link (got {yr:g}, {yl:g})",
            )
        if max(abs(xr), abs(xl), abs(yr + yl), abs(zr - zl)) > 1e-6 or zr <= 0.0:
            raise InputError(
                "robot.wheels",
                f"{tree.source}: the root link {tree.root!r} must lie on the floor under the "
                f"axle midpoint (wheel centres {np.round(centres[0], 6).tolist()}, "
                f"{np.round(centres[1], 6).tolist()})",
            )
        r, b = 0.5 * (zr + zl), 0.5 * (yl - yr)
        efforts = [joints[w].effort for w in wheel_names]
        velocities = [joints[w].velocity for w in wheel_names]
        wheel_spin = [0.0, 0.0]

    # Merge every link's inertial into its moving frame.
    wheel_of = {}
    for w_index, w in enumerate(wheel_names or ()):
        wheel_of[joints[w].child] = w_index
    for link in tree.links:
        ine = tree.inertials.get(link)
        if ine is None or ine.mass <= 0.0:
            continue
        f, place = frame[link], pose[link]
        rot = place[:3, :3]
        com = place[:3, 3] + rot @ ine.com
        inertia = rot @ ine.inertia @ rot.T
        if link in wheel_of:
            w_index = wheel_of[link]
            axis = axes_root[w_index] / np.linalg.norm(axes_root[w_index])
            centre = centres[w_index]
            # Axisymmetric rotor: centre of mass on the axle, inertia symmetric about it.
            com = centre + axis * (axis @ (com - centre))
            spin = float(axis @ inertia @ axis)
            transverse = 0.5 * (float(np.trace(inertia)) - spin)
            inertia = spin * np.outer(axis, axis) + transverse * (np.eye(3) - np.outer(axis, axis))
            wheel_spin[w_index] += spin
        elif link in wheel_links:
            raise InputError(
                f"urdf link {link!r}", f"{tree.source}: links below a drive wheel are not supported"
            )
        bodies[f].add(ine.mass, com, inertia)
    masses, coms, inertias = [], [], []
    for k, body in enumerate(bodies):
        m, c, i = body.central()
        if k == 0 and m <= 0.0:
            raise InputError("robot.base", f"{tree.source}: the platform has no mass")
        masses.append(m)
        coms.append(c)
        inertias.append(i)

    ee_frame, ee_pose = frame[end_effector], pose[end_effector]
    shapes = []
    for link, found in tree.shapes.items():
        if link in wheel_links:
            continue
        role = "body" if frame[link] == 0 else ("tool" if link == end_effector else "link")
        for s in found:
            flat = tuple(float(v) for v in (pose[link] @ s.placement).ravel())
            shapes.append((frame[link], flat, s.shape, s.size, role))
    if wheel_names is None:
        flat = tuple(float(v) for v in placement(np.eye(3), (0.0, 0.0, r)).ravel())
        shapes.insert(0, (0, flat, "box", (2.0 * b, 2.0 * b - 0.5 * r, 1.2 * r), "body"))

    prismatic = tuple(joints[n].kind == "prismatic" for n in act)
    rotors = _armature(tree, armature or {}, (*(wheel_names or ("", "")), *act))
    return UrdfMobileManipulator(
        name=name or tree.name,
        n_p=3,
        n_eta=2,
        n_m=len(act),
        joint_names=tuple(act),
        prismatic=prismatic,
        parents=parents,
        order=order,
        ancestors=tuple(ancestors),
        wheel_signs=signs,
        ee_frame=ee_frame,
        end_effector_name=end_effector,
        base_in_urdf=wheel_names is not None,
        frame_links=(
            tree.root if wheel_names is not None else "platform",
            *(joints[n].child for n in act),
        ),
        efforts=(*efforts, *(joints[n].effort for n in act)),
        speeds=(*velocities, *(joints[n].velocity for n in act)),
        ranges=tuple((joints[n].lower, joints[n].upper) for n in act),
        shapes=tuple(shapes),
        placements=np.asarray(placements, dtype=float),
        axes=np.array([joints[n].axis for n in act], dtype=float).reshape(len(act), 3),
        masses=np.asarray(masses, dtype=float),
        coms=np.asarray(coms, dtype=float),
        inertias=np.asarray(inertias, dtype=float),
        wheel_radius=np.float64(r),
        half_track=np.float64(b),
        wheel_inertia=np.asarray(wheel_spin, dtype=float),
        gravity_vector=np.array([0.0, 0.0, -params.gravity]),
        ee_point=np.asarray(ee_pose[:3, 3], dtype=float),
        joint_armature=rotors,
    )


def _armature(tree: UrdfTree, given: Mapping[str, float], z_joints: Sequence[str]) -> np.ndarray:
    """The armature per entry of ``z`` (joint names ``z_joints``; ``""`` for the wheels of a
    platform given by :class:`BaseParams`, which have no joint), shape (n_z,)."""
    out = np.zeros(len(z_joints))
    index = {n: i for i, n in enumerate(z_joints) if n}
    for name, value in given.items():
        field = f"robot.armature.{name}"
        if name not in index:
            if name not in tree.joint_map:
                near = difflib.get_close_matches(str(name), list(index), n=1, cutoff=0.0)
                hint = f"; did you mean {near[0]!r}?" if near else ""
                raise InputError(field, f"{tree.source}: no joint named {name!r}{hint}")
            kind = tree.joint_map[name].kind
            why = "fixed" if kind not in MOVABLE else "locked (not a coordinate of q)"
            raise InputError(
                field,
                f"joint {name!r} is {why}: an armature applies to the actuated joints and the "
                f"drive wheels ({', '.join(index)})",
            )
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(field, f"must be a number (kg m^2, or kg if prismatic), got {value!r}")
        if not (math.isfinite(value) and value >= 0.0):
            raise InputError(
                field, f"must be finite and >= 0 (kg m^2, or kg if prismatic), got {value!r}"
            )
        out[index[name]] = float(value)
    return out
