"""The reference robot: a differential-drive (unicycle) platform carrying an RPR arm.

Geometry, masses and inertias are those of ``docs/robots.md``, every one
overridable through :class:`UnicycleRPRParams`. Coordinates

    q = (x, y, theta, q1, q2, q3),   z = (omega_R, omega_L, q1dot, q2dot, q3dot),
    u = (tau_R, tau_L, tau_1, f_2, tau_3),

the names of files and figures (:data:`LABELS`). Its skeleton and shapes
(:meth:`UnicycleRPR.frame_transforms`, :attr:`UnicycleRPR.visuals`) draw it as in the
paper's Fig. 12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.robot.description import (
    WHEEL_AXES,
    MobileManipulator,
    RobotLabels,
    Visual,
    homogeneous,
    placement,
)
from pathfollow.robot.mechanism import ArmBody, MobileTree
from pathfollow.robot.params import RobotParams, param
from pathfollow.small_linalg import mm, rot_y, rot_z


@dataclass(frozen=True)
class UnicycleRPRParams(RobotParams):
    """Parameters of the reference robot (SI units), validated at construction.

    Raises
    ------
    pathfollow.errors.InputError
        Named ``robot.params.<name>``: masses, lengths and the wheel radius must be > 0,
        inertias and gravity >= 0, the mount position finite.
    """

    wheel_radius: float = param(0.1, "m", "wheel radius R", "positive")
    half_track: float = param(0.3, "m", "half the distance between the wheels b", "positive")
    platform_mass: float = param(
        30.0, "kg", "platform mass m_p (CoM at the axle midpoint)", "positive"
    )
    platform_inertia: float = param(1.5, "kg m^2", "platform yaw inertia I_p", "nonnegative")
    mount_offset: float = param(
        0.2, "m", "arm mount ahead of the axle midpoint l (signed)", "finite"
    )
    mount_height: float = param(0.3, "m", "arm mount height h (signed)", "finite")
    link1_mass: float = param(
        2.0, "kg", "link 1 mass m1 (on the joint-1 axis at height h)", "positive"
    )
    link1_inertia: float = param(0.02, "kg m^2", "link 1 yaw inertia I1", "nonnegative")
    link2_mass: float = param(2.0, "kg", "link 2 (carriage) mass m2, at M + (0, 0, q2)", "positive")
    link2_inertia: float = param(0.02, "kg m^2", "link 2 yaw inertia I2", "nonnegative")
    link3_mass: float = param(1.5, "kg", "link 3 (uniform rod) mass m3", "positive")
    link3_length: float = param(0.8, "m", "link 3 length l3 (joint 3 to end effector)", "positive")
    gravity: float = param(9.81, "m/s^2", "gravitational acceleration g (along -z)", "nonnegative")


#: The names of the reference robot's coordinates, velocities and inputs (docs/robots.md).
LABELS = RobotLabels(
    q=("x", "y", "theta", "q1", "q2", "q3"),
    q_units=("m", "m", "rad", "rad", "m", "rad"),
    z=("omega_R", "omega_L", "q1dot", "q2dot", "q3dot"),
    z_units=("rad/s", "rad/s", "rad/s", "m/s", "rad/s"),
    u=("tau_R", "tau_L", "tau_1", "f_2", "tau_3"),
    u_units=("N m", "N m", "N m", "N", "N m"),
    q_tex=("x", "y", r"\theta", "q_1", "q_2", "q_3"),
    z_tex=(r"\omega_R", r"\omega_L", r"\dot q_1", r"\dot q_2", r"\dot q_3"),
    u_tex=(r"\tau_R", r"\tau_L", r"\tau_1", "f_2", r"\tau_3"),
)

# Drawing only (no role in the model): the platform box's full lengths (m) along the
# heading, the axle and up, the radius of the link-3 rod and of the joint markers.
BODY_SIZE: tuple[float, float, float] = (0.6, 0.5, 0.15)
_ROD_RADIUS = 0.015
_JOINT_RADIUS = 0.02


def _body_span(wheel_radius: Any, mount_height: Any, xp: Any = np) -> tuple[Any, Any]:
    """Bottom and lid heights of the drawn platform box.

    The box is centred on the axle so that the wheels stand beside it, and its lid never
    rises above the mount M (the column stands on the lid). ``xp`` is ``numpy`` for the
    visuals, ``jax.numpy`` inside :meth:`UnicycleRPR.frame_transforms`.
    """
    bottom = xp.maximum(wheel_radius - 0.5 * BODY_SIZE[2], 0.0)
    return bottom, xp.minimum(bottom + BODY_SIZE[2], mount_height)


class UnicycleRPR(MobileManipulator):
    """Unicycle + RPR arm as a :class:`MobileManipulator` (bodies: platform, links 1-3).

    The parameters are pytree leaves of the model (see :mod:`pathfollow.robot.params`):
    compile-time constants as Python floats, or arguments after
    :func:`~pathfollow.robot.params.traced`, so that a new parameter set (a heavier link)
    reuses the compilation.

    Attributes
    ----------
    params : UnicycleRPRParams
    """

    params: UnicycleRPRParams

    n_p: ClassVar[int] = 3
    n_eta: ClassVar[int] = 2
    n_m: ClassVar[int] = 3

    def platform_G(self, q_p: jax.Array) -> jax.Array:
        """``G(q_p)`` of the differential drive (eq. 10), shape (3, 2)."""
        r, b = self.params.wheel_radius, self.params.half_track
        c, s = jnp.cos(q_p[2]), jnp.sin(q_p[2])
        half = 0.5 * r
        yaw = r / (2.0 * b)
        return jnp.array([[half * c, half * c], [half * s, half * s], [yaw, -yaw]])

    def platform_B(self, q_p: jax.Array) -> jax.Array:
        """``B_p(q_p) = (1/R) [[c, c], [s, s], [b, -b]]``, so ``G^T B_p = I_2``; shape (3, 2)."""
        r, b = self.params.wheel_radius, self.params.half_track
        c, s = jnp.cos(q_p[2]), jnp.sin(q_p[2])
        return jnp.array([[c, c], [s, s], [b, -b]]) / r

    def _carriage(self, q: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        """Mount point ``M``, carriage point ``M + (0, 0, q2)`` and heading ``psi``."""
        x, y, theta, q1, q2 = q[0], q[1], q[2], q[3], q[4]
        l, h = self.params.mount_offset, self.params.mount_height
        mount = jnp.stack([x + l * jnp.cos(theta), y + l * jnp.sin(theta), jnp.full_like(x, h)])
        carriage = mount + jnp.stack([jnp.zeros_like(q2), jnp.zeros_like(q2), q2])
        return mount, carriage, theta + q1

    def body_poses(self, q: jax.Array) -> tuple[jax.Array, jax.Array]:
        """CoM positions (4, 3) and rotations (4, 3, 3) of platform, link 1, 2, 3.

        Link 3's axes are ``Rz(psi) Ry(q3)``: its local +z runs along the rod, so q3 = 0
        points it up and q3 = pi/2 along the heading psi.
        """
        theta, q3 = q[2], q[5]
        mount, carriage, psi = self._carriage(q)
        rz_psi = rot_z(psi)
        rot3 = mm(rz_psi, rot_y(q3))
        c3 = carriage + 0.5 * self.params.link3_length * rot3[:, 2]
        platform = jnp.stack([q[0], q[1], jnp.zeros_like(q[0])])
        positions = jnp.stack([platform, mount, carriage, c3])
        rotations = jnp.stack([rot_z(theta), rz_psi, rz_psi, rot3])
        return positions, rotations

    def body_inertias(self) -> tuple[jax.Array, jax.Array]:
        """Masses (4,) and body-frame inertias (4, 3, 3).

        Only yaw inertias are given for the platform and links 1-2 (they only ever yaw);
        link 3 is a thin uniform rod, ``m3 l3^2 / 12`` transverse and zero axial.
        """
        p = self.params
        transverse = p.link3_mass * p.link3_length**2 / 12.0
        masses = jnp.array([p.platform_mass, p.link1_mass, p.link2_mass, p.link3_mass])
        inertias = jnp.stack(
            [
                jnp.diag(jnp.array([0.0, 0.0, p.platform_inertia])),
                jnp.diag(jnp.array([0.0, 0.0, p.link1_inertia])),
                jnp.diag(jnp.array([0.0, 0.0, p.link2_inertia])),
                jnp.diag(jnp.array([transverse, transverse, 0.0])),
            ]
        )
        return masses, inertias

    def gravity(self) -> jax.Array:
        """``(0, 0, -g)``."""
        return jnp.array([0.0, 0.0, -self.params.gravity])

    def guidance_point(self, q: jax.Array) -> jax.Array:
        """End effector at the tip of link 3 (docs/robots.md), shape (3,)."""
        _, carriage, psi = self._carriage(q)
        q3 = q[5]
        direction = jnp.stack([jnp.sin(q3) * jnp.cos(psi), jnp.sin(q3) * jnp.sin(psi), jnp.cos(q3)])
        return carriage + self.params.link3_length * direction

    # -- names and drawing ------------------------------------------------------------------
    @property
    def labels(self) -> RobotLabels:
        """The names of docs/robots.md: ``q = (x, y, theta, q1, q2, q3)``,
        ``z = (omega_R, omega_L, q1dot, q2dot, q3dot)``, ``u = (tau_R, tau_L, tau_1, f_2,
        tau_3)``."""
        return LABELS

    @property
    def frame_parents(self) -> tuple[int, ...]:
        """Platform, column foot, mount M, carriage: a chain."""
        return (-1, 0, 1, 2)

    def frame_transforms(self, q: jax.Array) -> jax.Array:
        """World poses of the skeleton's frames, shape (4, 4, 4).

        0. the platform at the axle midpoint on the floor, axes of the heading theta;
        1. the foot of the column on the drawn box's lid, below the mount (drawing only);
        2. the mount M (joint 1), axes yawed by ``psi = theta + q1``;
        3. the carriage ``M + (0, 0, q2)`` (joint 3), axes ``Rz(psi) Ry(q3)`` of link 3,
           whose rod runs along their +z to the end effector.
        """
        p = self.params
        x, y, theta, q3 = q[0], q[1], q[2], q[5]
        mount, carriage, psi = self._carriage(q)
        _, lid = _body_span(p.wheel_radius, p.mount_height, jnp)
        foot = jnp.stack([mount[0], mount[1], lid + jnp.zeros_like(x)])
        base = jnp.stack([x, y, jnp.zeros_like(x)])
        rz_theta, rz_psi = rot_z(theta), rot_z(psi)
        rotations = jnp.stack([rz_theta, rz_theta, rz_psi, mm(rz_psi, rot_y(q3))])
        positions = jnp.stack([base, foot, mount, carriage])
        return homogeneous(rotations, positions)

    @property
    def visuals(self) -> tuple[Visual, ...]:
        """The paper's Fig. 12: the platform box, two wheel discs at ``+-b`` on the axle, the
        joints M and carriage, and the link-3 rod from the carriage to the end effector.

        The column of links 1-2 (lid, M, carriage) is the skeleton itself: its length
        changes with ``q2``, which no shape fixed to one frame can follow.
        """
        p = self.params
        r, b, l3 = float(p.wheel_radius), float(p.half_track), float(p.link3_length)
        bottom, lid = _body_span(r, float(p.mount_height))
        bottom, lid = float(bottom), float(lid)
        length, width, _ = BODY_SIZE
        eye = np.eye(3)
        return (
            Visual(
                0,
                placement(eye, (0.0, 0.0, 0.5 * (bottom + lid))),
                "box",
                (length, width, lid - bottom),
                "body",
            ),
            # Flat discs (zero width), right wheel first: the model has no wheel width.
            Visual(0, placement(WHEEL_AXES, (0.0, -b, r)), "cylinder", (r, 0.0), "wheel"),
            Visual(0, placement(WHEEL_AXES, (0.0, b, r)), "cylinder", (r, 0.0), "wheel"),
            Visual(2, np.eye(4), "sphere", (_JOINT_RADIUS,), "link"),
            Visual(3, np.eye(4), "sphere", (_JOINT_RADIUS,), "link"),
            Visual(3, placement(eye, (0.0, 0.0, 0.5 * l3)), "cylinder", (_ROD_RADIUS, l3), "tool"),
        )

    def mechanism(self) -> MobileTree:
        """The reference robot (docs/robots.md): mount M at ``(l, 0, h)``, joint 1 yaw at M,
        joint 2 sliding up from M, joint 3 pitching (about y) at the carriage, link 3 along
        its local +z; massless wheels, no effort limits."""
        p = self.params
        eye, zero = np.eye(3), np.zeros(3)
        ez, ey = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
        rod = p.link3_mass * p.link3_length**2 / 12.0

        def diag(*values: float) -> np.ndarray:
            return np.diag(np.array(values, dtype=float))

        mount = np.array([p.mount_offset, 0.0, p.mount_height], dtype=float)
        arm = (
            ArmBody(
                "link1", -1, mount, eye, ez, False, p.link1_mass, zero, diag(0, 0, p.link1_inertia)
            ),
            ArmBody(
                "link2", 0, zero, eye, ez, True, p.link2_mass, zero, diag(0, 0, p.link2_inertia)
            ),
            ArmBody(
                "link3",
                1,
                zero,
                eye,
                ey,
                False,
                p.link3_mass,
                np.array([0.0, 0.0, 0.5 * p.link3_length]),
                diag(rod, rod, 0.0),
            ),
        )
        return MobileTree(
            name="unicycle_rpr",
            platform_mass=float(p.platform_mass),
            platform_com=np.zeros(3),
            platform_inertia=diag(0, 0, p.platform_inertia),
            wheel_radius=float(p.wheel_radius),
            half_track=float(p.half_track),
            wheel_signs=(1.0, 1.0),
            wheel_inertia=(0.0, 0.0),
            arm=arm,
            ee_body=2,
            ee_point=np.array([0.0, 0.0, p.link3_length]),
            payload=0.0,
            gravity=np.array([0.0, 0.0, -p.gravity]),
            effort_limits=(math.inf,) * 5,
        )


class UnicycleRPRClosedForm(UnicycleRPR):
    """The reference robot with its energies in closed form (docs/robots.md).

    Same bodies, constraint and guidance point as :class:`UnicycleRPR`; only ``T``, ``Q``
    and ``V`` are written as scalar expressions. ``C``, ``D`` and the reduction still come
    from autodiff. Why: XLA fuses scalar arithmetic into a few kernels, whereas the
    rotation-matrix route spends most of its time in many tiny array kernels. Measured (CPU,
    float64): the state Jacobian of ``forward_dynamics``, which an implicit solver's Newton
    iteration needs, costs ~0.13 ms instead of ~1.2 ms, one ``reduced_dynamics`` call
    ~60 us instead of ~100 us. Tests hold both versions equal to 1e-12.
    """

    def kinetic_energy(self, q: jax.Array, qdot: jax.Array) -> jax.Array:
        """``T`` as written in docs/robots.md, shape ()."""
        p = self.params
        theta, q1, q3 = q[2], q[3], q[5]
        xd, yd, thd, q1d, q2d, q3d = (qdot[i] for i in range(6))
        l, half = p.mount_offset, 0.5 * p.link3_length
        c, s = jnp.cos(theta), jnp.sin(theta)
        psi = theta + q1
        cp, sp = jnp.cos(psi), jnp.sin(psi)
        s3, c3 = jnp.sin(q3), jnp.cos(q3)
        psid = thd + q1d
        vmx, vmy = xd - l * s * thd, yd + l * c * thd
        v3x = vmx + half * (c3 * cp * q3d - s3 * sp * psid)
        v3y = vmy + half * (c3 * sp * q3d + s3 * cp * psid)
        v3z = q2d - half * s3 * q3d
        vm2 = vmx * vmx + vmy * vmy
        rod = p.link3_mass * p.link3_length**2 / 12.0
        two_t = (
            p.platform_mass * (xd * xd + yd * yd)
            + p.platform_inertia * thd * thd
            + p.link1_mass * vm2
            + (p.link1_inertia + p.link2_inertia) * psid * psid
            + p.link2_mass * (vm2 + q2d * q2d)
            + p.link3_mass * (v3x * v3x + v3y * v3y + v3z * v3z)
            + rod * (psid * psid * s3 * s3 + q3d * q3d)
        )
        return 0.5 * two_t

    def mass_matrix(self, q: jax.Array) -> jax.Array:
        """``Q(q)``: the Hessian in ``qdot`` of the closed-form ``T``, shape (6, 6).

        ``T`` is quadratic in ``qdot``, so its gradient there is ``Q(q) qdot`` exactly and
        column ``j`` of the Hessian is that gradient at the unit vector ``e_j``: one
        reverse pass, vmapped over the six columns, instead of ``jax.hessian``'s forward
        passes over a reverse one (178 instead of 411 traced operations, a quarter of the
        time, equal to rounding).
        """
        return jax.vmap(lambda e: self._times_mass(q, e))(jnp.eye(6, dtype=q.dtype))

    def _times_mass(self, q: jax.Array, v: jax.Array) -> jax.Array:
        """``Q(q) v = grad_qdot T(q, v)``, exact because ``T`` is quadratic in ``qdot``."""
        return jax.grad(self.kinetic_energy, argnums=1)(q, v)

    def coriolis_product(self, q: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
        """``C(q, a) b`` from ``T`` itself, without forming ``Q(q)`` or its derivatives.

        ``T`` is quadratic in ``qdot``, so ``Q(x) v`` is exactly ``grad_qdot T(x, v)``
        and ``(C(q, a) b)_i = 1/2 [(DQ[a] b)_i + (DQ[b] a)_i - d_i (b^T Q(q) a)]`` needs
        two ``jax.jvp`` and one gradient of that first derivative: second derivatives of
        ``T``, where the generic route differentiates its Hessian (third). Why: in the
        closed loop this product was most of the explicit field's graph; measured on one
        core, 640 instead of 2 382 traced operations and a fraction of the time (agreeing
        to rounding, ~4e-16).

        Parameters
        ----------
        q, a, b : jax.Array, shape (6,)

        Returns
        -------
        jax.Array, shape (6,)
        """

        # DQ[a] b and DQ[b] a as one vmapped jvp (one traced copy instead of two), and
        # b^T Q(x) a as the derivative of T along b at a (first order in T).
        both = jax.vmap(lambda v, d: jax.jvp(lambda x: self._times_mass(x, v), (q,), (d,))[1])(
            jnp.stack([b, a]), jnp.stack([a, b])
        )
        grad = jax.grad(lambda x: jax.jvp(lambda v: self.kinetic_energy(x, v), (a,), (b,))[1])(q)
        return 0.5 * (both[0] + both[1] - grad)

    def potential(self, q: jax.Array) -> jax.Array:
        """``V = g (m1 h + m2 (h + q2) + m3 (h + q2 + l3/2 cos q3))``, shape ()."""
        p = self.params
        h, q2 = p.mount_height, q[4]
        return p.gravity * (
            p.link1_mass * h
            + p.link2_mass * (h + q2)
            + p.link3_mass * (h + q2 + 0.5 * p.link3_length * jnp.cos(q[5]))
        )


def unicycle_rpr(
    params: UnicycleRPRParams | None = None, *, closed_form: bool = True
) -> UnicycleRPR:
    """The reference robot.

    Parameters
    ----------
    params
        Its parameters; default: the values of docs/robots.md.
    closed_form
        ``True`` (default): :class:`UnicycleRPRClosedForm`, the fast one for the closed loop.
        ``False``: :class:`UnicycleRPR`, energies derived from the bodies' poses.
    """
    params = params if params is not None else UnicycleRPRParams()
    return UnicycleRPRClosedForm(params) if closed_form else UnicycleRPR(params)
