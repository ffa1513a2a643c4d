"""A MuJoCo model of a mobile manipulator: the controller's bodies on wheels, on a floor.

:func:`mujoco_spec` builds, with :class:`mujoco.MjSpec`, the robot that the reduced model
(eq. 14) idealizes: the platform is a *free* body (six degrees of freedom, not three),
carried by two hinge wheels (cylinders of the model's wheel radius on the model's axle)
and passive casters (frictionless spheres) that touch a floor plane. Rolling without slip
is not imposed: it comes from friction at the contacts, so the lateral slip, the tilt of
the base and a wheel's lift-off, which the non-holonomic model rules out, can happen and
be measured (:class:`pathfollow.sim.mujoco_plant.MujocoPlant`).

The arm is the model's kinematic tree, body for body, with the model's masses, centres of
mass and inertias, so that with the base held on the floor the two are the same
mechanism; a URDF robot's rotor inertia (``robot.armature``) is each joint's and wheel
hinge's ``joint.armature``, as it is a diagonal term of ``Q*``. Two things the model
does not have must be given to MuJoCo:

* *Roll and pitch inertia of bodies that only ever yaw* (the reference robot's platform
  and links 1-2 have only a yaw inertia). MuJoCo needs physically realizable inertias
  (each principal moment at most the sum of the other two); the missing moments are
  filled with the smallest realizable values (a flat lamina: ``I_x = I_y = I_z / 2``).
  They act only when the base tilts, which the model excludes, so they change nothing
  the two can be compared on. :attr:`MujocoBuild.inertia_fill` says what was added.
* *Wheel bodies*. MuJoCo needs mass and inertia on every moving body; the model keeps
  its wheels inside the platform (rotors whose spin inertia is an armature of ``Q*``).
  Each wheel is a body of ``plant.wheel_mass``
  (:attr:`~pathfollow.sim.mujoco_settings.MujocoSettings.wheel_mass`) with the model's
  spin inertia, or ``plant.wheel_inertia`` where the model has none (the
  reference robot's massless wheels); the platform body gets the model's platform minus
  the wheels, so platform + wheels weigh what the model's platform does. The reduced
  model with that spin as its armature is the exact counterpart; without it the
  difference is ~1e-3 of ``Q*`` for the default.

The model also carries read-only sensors (:data:`BASE_POS_SENSOR`,
:data:`BASE_AXIS_SENSORS`, :data:`WHEEL_POS_SENSORS`, :data:`WHEEL_CONTACT_SENSORS`): MuJoCo
evaluates them inside each step, so the plant's per-step records need no Python between
steps (a :mod:`mujoco.rollout` returns them); they change nothing in the dynamics.

The mechanism comes from the description itself
(:meth:`~pathfollow.robot.description.MobileManipulator.mechanism`, a
:class:`~pathfollow.robot.mechanism.MobileTree`); this module only writes it as MuJoCo
bodies, joints, contacts and actuators. The reference robot
(:class:`~pathfollow.robot.UnicycleRPR`, and its closed form) and URDF robots
(:class:`~pathfollow.robot.urdf_model.UrdfMobileManipulator`) state theirs, each with or
without a payload (:func:`~pathfollow.robot.payload.with_payload`, a point mass at the
guidance point).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import mujoco
import numpy as np

from pathfollow.errors import InputError
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.mechanism import MobileTree
from pathfollow.sim.mujoco_inertia import (
    about_com,
    quat,
    realizable,
    realizable_keeping_yaw,
    set_inertial,
)
from pathfollow.sim.mujoco_settings import INTEGRATORS, MujocoSettings

#: Names of the MuJoCo elements the plant looks up.
BASE_BODY = "platform"
FLOOR_GEOM = "floor"
WHEEL_JOINTS = ("wheel_right", "wheel_left")
WHEEL_GEOMS = ("wheel_right_geom", "wheel_left_geom")
#: Sensors the plant's contact records are read from, evaluated by MuJoCo inside each step:
#: the base frame's origin and axes (its rotation's columns), each wheel body's origin
#: (on the axle), and each wheel's contacts with the floor (their number and forces).
BASE_POS_SENSOR = "platform_pos"
BASE_AXIS_SENSORS = ("platform_xaxis", "platform_yaxis", "platform_zaxis")
WHEEL_POS_SENSORS = ("wheel_right_pos", "wheel_left_pos")
WHEEL_CONTACT_SENSORS = ("wheel_right_contact", "wheel_left_contact")

#: Most MuJoCo steps per controller sample (``controller.sample_time / plant.timestep``).
#: At ~30 us a step (the reference robot on this project's machine) that is 0.3 s of work
#: per 1 ms sample; beyond it a mistyped timestep would run for days with no output.
MAX_STEPS_PER_SAMPLE = 10_000
#: Most MuJoCo steps in a run (``t_end / plant.timestep``): the plant keeps ~300 bytes of
#: records per step, so this is ~1.5 GB and ~3 minutes of MuJoCo steps.
MAX_STEPS = 5_000_000


def check_stepping(settings: MujocoSettings, sample_time: float, t_end: float | None) -> int:
    """MuJoCo steps per controller sample, checked against the bounds.

    Parameters
    ----------
    settings
        The plant's settings (its ``timestep``).
    sample_time
        ``controller.sample_time`` (s); MuJoCo is stepped once per sample.
    t_end
        The run's duration (s), or None when not known yet (no total bound then).

    Returns
    -------
    int
        ``sample_time / timestep``, a whole number in ``[1, MAX_STEPS_PER_SAMPLE]``.

    Raises
    ------
    InputError
        ``plant.kind`` for a continuous controller; ``plant.timestep`` when it does not
        divide the sample time, or makes more than :data:`MAX_STEPS_PER_SAMPLE` steps per
        sample or :data:`MAX_STEPS` in the run.
    """
    h = settings.timestep
    # The smallest timestep both bounds allow, for the messages.
    floor = sample_time / MAX_STEPS_PER_SAMPLE
    if t_end is not None and math.isfinite(t_end):
        floor = max(floor, t_end / MAX_STEPS)
    if not sample_time > 0:
        raise InputError(
            "plant.kind",
            '"mujoco" is stepped once per controller sample: it needs a digital controller '
            "(controller.sample_time > 0; e.g. 1e-3 s with controller.Kd = 50)",
        )
    ratio = sample_time / h
    if ratio > MAX_STEPS_PER_SAMPLE:
        raise InputError(
            "plant.timestep",
            f"= {h:g} s makes {ratio:.3g} MuJoCo steps per controller sample "
            f"(controller.sample_time = {sample_time:g} s), more than {MAX_STEPS_PER_SAMPLE}; "
            f"use timestep >= {floor:.3g} s",
        )
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise InputError(
            "plant.timestep",
            f"= {h:g} s must divide controller.sample_time = {sample_time:g} s "
            "(MuJoCo takes whole steps per controller sample)",
        )
    if t_end is not None and t_end / h > MAX_STEPS:
        raise InputError(
            "plant.timestep",
            f"= {h:g} s over t_end = {t_end:g} s makes {t_end / h:.3g} MuJoCo steps, more "
            f"than {MAX_STEPS:.0e} (the plant keeps a record per step); use timestep >= "
            f"{floor:.3g} s (dividing the sample time) or a shorter run",
        )
    return n


@contextlib.contextmanager
def captured_warnings(into: list[str]) -> Iterator[list[str]]:
    """Collect MuJoCo's warnings into ``into`` instead of MuJoCo's own printing.

    Without a handler MuJoCo prints each warning to stdout and appends it to
    ``MUJOCO_LOG.TXT`` in the working directory; pathfollow reports them in its own
    one line (the run's failure names the instability). The previous handler is restored
    on exit; MuJoCo's handler is global, so nested uses share ``into`` only inside.
    """
    saved = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(into.append)
    try:
        yield into
    finally:
        mujoco.set_mju_user_warning(saved)


@dataclass(frozen=True)
class MujocoBuild:
    """A compiled MuJoCo model of a mobile manipulator and what was added to the model.

    Attributes
    ----------
    spec : mujoco.MjSpec
        The specification (``spec.to_xml()`` writes it as MJCF).
    model : mujoco.MjModel
    tree : MobileTree
        The mechanism it was built from.
    body_names : tuple of str
        MuJoCo body of each of the description's bodies (``body_inertias()`` order).
    arm_joints : tuple of str
        MuJoCo joint of each arm coordinate (``q_m`` order).
    actuators : tuple of str
        MuJoCo actuator of each input (``u`` order: right wheel, left wheel, arm joints).
    inertia_fill : dict
        ``{body: (3, 3) array}``: the inertia (about the centre of mass, body axes) added
        to make a body realizable (see :func:`~pathfollow.sim.mujoco_inertia.realizable`);
        absent bodies have none.
    wheel_inertia : tuple of float
        The wheels' spin inertia about the axle (right, left); where the model has one it
        is the model's, so only the reference robot's massless wheels differ from it.
    """

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    tree: MobileTree
    body_names: tuple[str, ...]
    arm_joints: tuple[str, ...]
    actuators: tuple[str, ...]
    inertia_fill: dict[str, np.ndarray] = field(default_factory=dict)
    wheel_inertia: tuple[float, float] = (0.0, 0.0)


def wheel_contact_slots(settings: MujocoSettings) -> int:
    """Contacts each wheel's contact sensor holds: the most a wheel geom can have with the
    floor (a sphere touches a plane at one point, a cylinder at up to four)."""
    return 1 if settings.wheel_contact == "point" else 4


def _add_record_sensors(spec: mujoco.MjSpec, st: MujocoSettings) -> None:
    """The sensors of :data:`BASE_POS_SENSOR`, :data:`BASE_AXIS_SENSORS`,
    :data:`WHEEL_POS_SENSORS` and :data:`WHEEL_CONTACT_SENSORS`.

    MuJoCo evaluates them in each step's forward pass (the state the step starts from),
    so a rollout returns them per step with no Python in between. They only read the
    simulation: the dynamics are the same with or without them.
    """
    frames = [
        (BASE_POS_SENSOR, mujoco.mjtSensor.mjSENS_FRAMEPOS, BASE_BODY),
        (BASE_AXIS_SENSORS[0], mujoco.mjtSensor.mjSENS_FRAMEXAXIS, BASE_BODY),
        (BASE_AXIS_SENSORS[1], mujoco.mjtSensor.mjSENS_FRAMEYAXIS, BASE_BODY),
        (BASE_AXIS_SENSORS[2], mujoco.mjtSensor.mjSENS_FRAMEZAXIS, BASE_BODY),
    ]
    frames += [
        (name, mujoco.mjtSensor.mjSENS_FRAMEPOS, joint + "_link")
        for name, joint in zip(WHEEL_POS_SENSORS, WHEEL_JOINTS, strict=True)
    ]
    for name, kind, body in frames:
        sensor = spec.add_sensor()
        sensor.name = name
        sensor.type = kind
        sensor.objtype = mujoco.mjtObj.mjOBJ_XBODY  # the body's frame, not its inertial one
        sensor.objname = body
    # Contact sensor: intprm = (data fields as bits, reduction, slots); per slot "found"
    # (how many contacts match) and "force" (in the contact's frame, the normal first, as
    # mj_contactForce gives it); no reduction: the matching contacts in MuJoCo's order.
    fields = (1 << mujoco.mjtConDataField.mjCONDATA_FOUND.value) | (
        1 << mujoco.mjtConDataField.mjCONDATA_FORCE.value
    )
    for name, geom in zip(WHEEL_CONTACT_SENSORS, WHEEL_GEOMS, strict=True):
        sensor = spec.add_sensor()
        sensor.name = name
        sensor.type = mujoco.mjtSensor.mjSENS_CONTACT
        sensor.objtype = mujoco.mjtObj.mjOBJ_GEOM
        sensor.objname = geom
        sensor.reftype = mujoco.mjtObj.mjOBJ_GEOM
        sensor.refname = FLOOR_GEOM
        sensor.intprm = np.array([fields, 0, wheel_contact_slots(st)])


def mujoco_spec(model: MobileManipulator, settings: MujocoSettings | None = None) -> MujocoBuild:
    """Build the MuJoCo model of ``model`` (see the module docstring).

    Parameters
    ----------
    model
        The robot to simulate: a description that states its mechanism (the reference
        robot or a URDF robot, with or without a payload).
    settings
        Contacts, wheels, casters and integration (default
        :class:`~pathfollow.sim.mujoco_settings.MujocoSettings`).

    Returns
    -------
    MujocoBuild

    Raises
    ------
    InputError
        ``plant.kind``: a description without a mechanism; ``plant.caster_x``: casters
        that leave the base unsupported.
    """
    st = settings if settings is not None else MujocoSettings()
    tree = model.mechanism()
    if tree is None:
        raise InputError(
            "plant.kind",
            f"no MuJoCo model for {type(model).__name__}: its description states no mechanism "
            "(bodies, joints, wheels); the reference robot and URDF robots do",
        )
    r, b = tree.wheel_radius, tree.half_track
    if any(abs(x) <= st.caster_radius for x in st.caster_x):
        raise InputError("plant.caster_x", "a caster must not sit on the wheel axle")

    spec = mujoco.MjSpec()
    spec.modelname = tree.name
    # Every inertial is explicit: geoms are for contact and drawing only.
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    opt = spec.option
    opt.timestep = st.timestep
    opt.integrator = INTEGRATORS[st.integrator]
    opt.gravity = tree.gravity
    opt.cone = (
        mujoco.mjtCone.mjCONE_ELLIPTIC if st.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    )
    opt.noslip_iterations = int(st.noslip_iterations)

    world = spec.worldbody
    floor = world.add_geom()
    floor.name = FLOOR_GEOM
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = np.array([0.0, 0.0, 0.05])  # infinite plane
    # The floor's friction is the lowest the pair can have: MuJoCo takes the maximum of the
    # two geoms' values, so the wheels' and casters' own values decide.
    floor.friction = np.zeros(3)
    floor.condim = 1
    floor.rgba = np.array([0.8, 0.8, 0.8, 1.0])

    fill: dict[str, np.ndarray] = {}
    # The wheels are bodies of their own here (MuJoCo needs mass and inertia on a hinge);
    # the model has them inside the platform (as rotors whose spin is an armature). So the
    # platform body gets the model's platform minus the two wheels, and platform + wheels
    # is the model's platform again (mass, centre of mass, inertia).
    spins = [s if s > 0 else st.wheel_inertia for s in tree.wheel_inertia]
    centres = [np.array([0.0, -b, r]), np.array([0.0, b, r])]
    wheel_inertias = [np.diag([0.5 * s, s, 0.5 * s]) for s in spins]  # discs, axle along y
    mass = tree.platform_mass - 2.0 * st.wheel_mass
    if not mass > 0:
        raise InputError("plant.wheel_mass", f"the wheels weigh more than the platform ({mass})")
    com = (tree.platform_mass * tree.platform_com - st.wheel_mass * sum(centres)) / mass
    inertia = about_com(tree.platform_mass, tree.platform_com, tree.platform_inertia, com)
    for c, i in zip(centres, wheel_inertias, strict=True):
        inertia = inertia - about_com(st.wheel_mass, c, i, com)
    # The platform only ever yaws: fill its roll and pitch, never its yaw.
    inertia, added = realizable_keeping_yaw(inertia)
    if np.any(added):
        fill[BASE_BODY] = added

    base = world.add_body()
    base.name = BASE_BODY
    base.add_freejoint().name = "base"
    set_inertial(base, mass, com, inertia)
    box = base.add_geom()
    box.type = mujoco.mjtGeom.mjGEOM_BOX
    box.size = np.array([0.3, max(b - 0.5 * st.wheel_width - 0.01, 0.05), 0.05])
    box.pos = np.array([0.0, 0.0, r])
    box.contype = box.conaffinity = 0
    box.rgba = np.array([0.3, 0.4, 0.6, 1.0])

    for x, y in st.caster_positions():
        caster = base.add_geom()
        caster.name = f"caster_{x:+.3f}" if not st.caster_y else f"caster_{x:+.3f}_{y:+.3f}"
        caster.type = mujoco.mjtGeom.mjGEOM_SPHERE
        caster.size = np.array([st.caster_radius, 0.0, 0.0])
        # Touching the floor when the axle is at height R: the base stands level.
        caster.pos = np.array([x, y, st.caster_radius])
        caster.condim = 1  # frictionless: a passive caster only pushes up
        caster.friction = np.zeros(3)
        caster.solref = np.asarray(st.solref, dtype=float)
        caster.solimp = np.asarray(st.solimp, dtype=float)
        caster.rgba = np.array([0.2, 0.2, 0.2, 1.0])

    rotors = tree.armature or (0.0,) * (2 + len(tree.arm))
    for side, (joint_name, geom_name, sign) in enumerate(
        zip(WHEEL_JOINTS, WHEEL_GEOMS, tree.wheel_signs, strict=True)
    ):
        wheel = base.add_body()
        wheel.name = joint_name + "_link"
        wheel.pos = centres[side]
        set_inertial(wheel, st.wheel_mass, np.zeros(3), wheel_inertias[side])
        hinge = wheel.add_joint()
        hinge.name = joint_name
        hinge.type = mujoco.mjtJoint.mjJNT_HINGE
        hinge.axis = np.array([0.0, sign, 0.0])
        hinge.armature = rotors[side]
        disc = wheel.add_geom()
        disc.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        disc.size = np.array([r, 0.5 * st.wheel_width, 0.0])
        # A cylinder's axis is its local z: turn it onto the axle (y).
        disc.quat = quat(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]))
        disc.rgba = np.array([0.1, 0.1, 0.1, 1.0])
        contact = disc
        if st.wheel_contact == "point":
            # The cylinder is drawn; a sphere of the wheel's radius touches the floor at one
            # point under the axle, as the model's wheel does.
            disc.contype = disc.conaffinity = 0
            contact = wheel.add_geom()
            contact.type = mujoco.mjtGeom.mjGEOM_SPHERE
            contact.size = np.array([r, 0.0, 0.0])
            contact.rgba = np.array([0.1, 0.1, 0.1, 0.0])
        contact.name = geom_name
        contact.condim = st.condim
        contact.friction = np.asarray(st.friction, dtype=float)
        contact.solref = np.asarray(st.solref, dtype=float)
        contact.solimp = np.asarray(st.solimp, dtype=float)

    bodies: list[mujoco.MjsBody] = []
    joints = []
    for arm in tree.arm:
        parent = base if arm.parent < 0 else bodies[arm.parent]
        body = parent.add_body()
        body.name = arm.name
        body.pos = np.asarray(arm.pos, dtype=float)
        body.quat = quat(arm.rot)
        inertia, added = realizable(arm.inertia)
        if np.any(added):
            fill[arm.name] = added
        set_inertial(body, arm.mass, arm.com, inertia)
        joint = body.add_joint()
        joint.name = f"{arm.name}_joint"
        joint.type = mujoco.mjtJoint.mjJNT_SLIDE if arm.prismatic else mujoco.mjtJoint.mjJNT_HINGE
        joint.axis = np.asarray(arm.axis, dtype=float)
        joint.armature = rotors[2 + len(joints)]
        joints.append(joint.name)
        # Drawing only: a sphere at the joint and a capsule to the centre of mass.
        ball = body.add_geom()
        ball.type = mujoco.mjtGeom.mjGEOM_SPHERE
        ball.size = np.array([0.03, 0.0, 0.0])
        ball.contype = ball.conaffinity = 0
        if np.linalg.norm(arm.com) > 1e-6:
            rod = body.add_geom()
            rod.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            rod.fromto = np.concatenate([np.zeros(3), 2.0 * np.asarray(arm.com, dtype=float)])
            rod.size = np.array([0.015, 0.0, 0.0])
            rod.contype = rod.conaffinity = 0
        bodies.append(body)

    ee_parent = base if tree.ee_body < 0 else bodies[tree.ee_body]
    site = ee_parent.add_site()
    site.name = "end_effector"
    site.pos = np.asarray(tree.ee_point, dtype=float)
    if tree.payload > 0:
        # A point mass welded at the guidance point, as with_payload adds it to the energies.
        load = ee_parent.add_body()
        load.name = "payload"
        load.pos = np.asarray(tree.ee_point, dtype=float)
        set_inertial(load, tree.payload, np.zeros(3), np.zeros((3, 3)))

    actuators = []
    for name, limit in zip((*WHEEL_JOINTS, *joints), tree.effort_limits, strict=True):
        act = spec.add_actuator()
        act.name = f"motor_{name}"
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.gear = np.array([1.0, 0, 0, 0, 0, 0])
        if math.isfinite(limit):
            act.ctrllimited = True
            act.ctrlrange = np.array([-limit, limit])
        actuators.append(act.name)

    _add_record_sensors(spec, st)
    try:
        with captured_warnings([]):
            compiled = spec.compile()
    except ValueError as exc:
        # MuJoCo's compiler refuses the model (its message says which element).
        raise InputError("plant", f"MuJoCo cannot compile the robot: {exc}") from None
    return MujocoBuild(
        spec=spec,
        model=compiled,
        tree=tree,
        body_names=(BASE_BODY, *(a.name for a in tree.arm)),
        arm_joints=tuple(joints),
        actuators=tuple(actuators),
        inertia_fill=fill,
        wheel_inertia=(float(spins[0]), float(spins[1])),
    )
