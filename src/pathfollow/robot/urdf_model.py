"""The mobile manipulator of a URDF: a differential-drive platform carrying a tree of joints.

:class:`UrdfMobileManipulator` holds what :func:`pathfollow.robot.urdf_robot.urdf_robot`
reduced the URDF to (one rigid body per moving frame, the conventions of docs/robots.md)
and answers the geometric questions of a description from it: the platform's ``G`` and
``B_p``, the joints' kinematics (Rodrigues rotations along the tree), the mass matrix and
Coriolis product from geometric Jacobians, the skeleton and shapes to draw, the URDF's
limits and its mechanism for a physics engine.

Sizes and names are static fields; every physical number (placements, axes, masses,
inertias, wheel geometry, gravity) is an array leaf, so one compilation serves every
parameter set and a batch may vary them.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.robot.description import (
    WHEEL_AXES,
    MobileManipulator,
    RobotLabels,
    Visual,
    homogeneous,
    joint_labels,
    placement,
)
from pathfollow.robot.mechanism import ArmBody, MobileTree
from pathfollow.small_linalg import mm, mv, rot_z

#: ``-epsilon_ijk``: contracted with a vector ``a`` over ``k``, the matrix of ``a x .``.
_CROSS = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _CROSS[_i, _j, _k], _CROSS[_j, _i, _k] = -1.0, 1.0


def _joint_rotations(axes: jax.Array, angles: jax.Array) -> jax.Array:
    """Rotations by ``angles`` (n,) about the unit ``axes`` (n, 3), shape (n, 3, 3).

    Rodrigues' formula for every joint at once: ``I + sin(a) K + (1 - cos(a)) K K``, the
    cross-product matrices ``K`` one contraction with the Levi-Civita symbol. The whole
    tree's joints are a handful of operations rather than a dozen per joint, in a graph that
    repeats the kinematics for every derivative (a 13-joint tree's evaluator was a fifth
    these rotations).
    """
    cross = jnp.asarray(_CROSS, dtype=angles.dtype)
    k = jnp.einsum("ijk,nk->nij", cross, axes.astype(angles.dtype))
    s, c = jnp.sin(angles)[:, None, None], jnp.cos(angles)[:, None, None]
    return jnp.eye(3, dtype=angles.dtype) + s * k + (1.0 - c) * (k @ k)


class UrdfMobileManipulator(MobileManipulator):
    """A differential-drive platform carrying the arm of a URDF (see the module docstring).

    Frame 0 is the platform; frame ``k >= 1`` is the child link of actuated joint ``k - 1``
    (``q[3 + k - 1]``). Build it with :func:`pathfollow.robot.urdf_robot.urdf_robot`, not
    by hand.
    """

    name: str = eqx.field(static=True)
    n_p: int = eqx.field(static=True)
    n_eta: int = eqx.field(static=True)
    n_m: int = eqx.field(static=True)
    joint_names: tuple[str, ...] = eqx.field(static=True)
    prismatic: tuple[bool, ...] = eqx.field(static=True)
    parents: tuple[int, ...] = eqx.field(static=True)
    order: tuple[int, ...] = eqx.field(static=True)
    ancestors: tuple[tuple[bool, ...], ...] = eqx.field(static=True)
    wheel_signs: tuple[float, float] = eqx.field(static=True)
    ee_frame: int = eqx.field(static=True)
    end_effector_name: str = eqx.field(static=True)
    # What the URDF states, read through the properties own_base, body_names, effort_limits,
    # velocity_limits and position_limits (a field may not share a property's name).
    base_in_urdf: bool = eqx.field(static=True)
    frame_links: tuple[str, ...] = eqx.field(static=True)
    efforts: tuple[float, ...] = eqx.field(static=True)
    speeds: tuple[float, ...] = eqx.field(static=True)
    ranges: tuple[tuple[float, float], ...] = eqx.field(static=True)
    shapes: tuple[tuple[int, tuple[float, ...], str, tuple[float, ...], str], ...] = eqx.field(
        static=True
    )
    placements: jax.Array
    axes: jax.Array
    masses: jax.Array
    coms: jax.Array
    inertias: jax.Array
    wheel_radius: jax.Array
    half_track: jax.Array
    wheel_inertia: jax.Array
    gravity_vector: jax.Array
    ee_point: jax.Array
    # Reflected rotor inertia per entry of z (wheels, then joints); a leaf like the masses.
    joint_armature: jax.Array

    # -- platform ---------------------------------------------------------------------------
    def platform_G(self, q_p: jax.Array) -> jax.Array:
        """``G(q_p)`` of the differential drive (eq. 10), signed by the wheel axes, (3, 2)."""
        r, b = self.wheel_radius, self.half_track
        s_r, s_l = self.wheel_signs
        c, s = jnp.cos(q_p[2]), jnp.sin(q_p[2])
        col_r = 0.5 * r * s_r * jnp.stack([c, s, 1.0 / b])
        col_l = 0.5 * r * s_l * jnp.stack([c, s, -1.0 / b])
        return jnp.stack([col_r, col_l], axis=1)

    def platform_B(self, q_p: jax.Array) -> jax.Array:
        """``B_p(q_p)`` with ``G^T B_p = I_2`` (wheel torques about the wheel axes), (3, 2)."""
        r, b = self.wheel_radius, self.half_track
        s_r, s_l = self.wheel_signs
        c, s = jnp.cos(q_p[2]), jnp.sin(q_p[2])
        col_r = s_r * jnp.stack([c, s, b]) / r
        col_l = s_l * jnp.stack([c, s, -b]) / r
        return jnp.stack([col_r, col_l], axis=1)

    # -- kinematics -------------------------------------------------------------------------
    def _frames(self, q: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
        """Rotations (n_f, 3, 3), origins (n_f, 3) of the moving frames, and the actuated
        joints' world axes (n_m, 3) and origins (n_m, 3)."""
        rot = [None] * (self.n_m + 1)
        org = [None] * (self.n_m + 1)
        axes = [None] * self.n_m
        points = [None] * self.n_m
        rot[0] = rot_z(q[2])
        org[0] = jnp.stack([q[0], q[1], jnp.zeros_like(q[0])])
        if self.n_m:
            # Each joint's rotation and axis in its parent's frame, for all joints at once:
            # one product per joint along the chain instead of two.
            place_rot = self.placements[:, :3, :3]
            local = mm(place_rot, _joint_rotations(self.axes, q[3:]))
            axis_in_parent = mv(place_rot, self.axes.astype(q.dtype))
        for k in self.order:
            j = k - 1
            p = self.parents[j]
            o_joint = org[p] + rot[p] @ self.placements[j, :3, 3]
            axis_world = rot[p] @ axis_in_parent[j]
            axes[j], points[j] = axis_world, o_joint
            if self.prismatic[j]:
                rot[k] = mm(rot[p], place_rot[j])
                org[k] = o_joint + axis_world * q[3 + j]
            else:
                rot[k] = mm(rot[p], local[j])
                org[k] = o_joint
        if self.n_m == 0:
            empty = jnp.zeros((0, 3), dtype=q.dtype)
            return jnp.stack(rot), jnp.stack(org), empty, empty
        return jnp.stack(rot), jnp.stack(org), jnp.stack(axes), jnp.stack(points)

    def body_poses(self, q: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Centre-of-mass positions (n_f, 3) and rotations (n_f, 3, 3) of the moving frames'
        merged bodies (frame 0: the platform with everything rigidly on it)."""
        rot, org, _, _ = self._frames(q)
        return org + jnp.einsum("bij,bj->bi", rot, self.coms), rot

    def body_inertias(self) -> tuple[jax.Array, jax.Array]:
        """Masses (n_f,) and inertias about the centres of mass, frame axes (n_f, 3, 3)."""
        return self.masses, self.inertias

    def _jacobians(self, q: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        """Bodies' rotations (n_b, 3, 3) and geometric Jacobians: linear velocity of the
        centre of mass and world angular velocity, each (n_b, 3, n_q).

        Columns come from the joints' world axes and origins (revolute:
        ``w x (c_b - o_j), w``; prismatic: ``w, 0``); no derivative of the kinematics.
        """
        rot, org, w, o = self._frames(q)
        c = org + jnp.einsum("bij,bj->bi", rot, self.coms)
        n_b = c.shape[0]
        ez = jnp.array([0.0, 0.0, 1.0], dtype=q.dtype)
        ex = jnp.broadcast_to(jnp.array([1.0, 0.0, 0.0], dtype=q.dtype), (n_b, 3))
        ey = jnp.broadcast_to(jnp.array([0.0, 1.0, 0.0], dtype=q.dtype), (n_b, 3))
        yaw_v = jnp.cross(jnp.broadcast_to(ez, (n_b, 3)), c - org[0])
        yaw_w = jnp.broadcast_to(ez, (n_b, 3))
        zero = jnp.zeros((n_b, 3), dtype=q.dtype)
        platform_v = jnp.stack([ex, ey, yaw_v], axis=-1)
        platform_w = jnp.stack([zero, zero, yaw_w], axis=-1)
        if self.n_m == 0:
            return rot, platform_v, platform_w
        # Every joint's columns at once (bodies x joints), zero where the joint does not
        # move the body: a few operations for the tree instead of some for every joint.
        mask = np.asarray(self.ancestors, dtype=float)[:, :, None]  # (n_b, n_m, 1)
        prismatic = np.asarray(self.prismatic, dtype=float)[None, :, None]
        swing = jnp.cross(jnp.broadcast_to(w[None], (n_b, *w.shape)), c[:, None, :] - o[None])
        arm_v = mask * (prismatic * w[None] + (1.0 - prismatic) * swing)
        arm_w = mask * ((1.0 - prismatic) * w[None])
        jv = jnp.concatenate([platform_v, jnp.swapaxes(arm_v, 1, 2)], axis=-1)
        jw = jnp.concatenate([platform_w, jnp.swapaxes(arm_w, 1, 2)], axis=-1)
        return rot, jv, jw

    def mass_matrix(self, q: jax.Array) -> jax.Array:
        """``Q(q) = sum_b m_b Jv_b^T Jv_b + Jw_b^T I_b^world Jw_b`` with geometric Jacobians.

        Tests hold it equal to the energy route of
        :class:`~pathfollow.robot.description.MobileManipulator` and to Pinocchio.

        Returns
        -------
        jax.Array, shape (n_q, n_q)
        """
        rot, jv_a, jw_a = self._jacobians(q)
        inertia_world = jnp.einsum("bij,bjk,blk->bil", rot, self.inertias, rot)
        trans = jnp.einsum("b,bik,bil->kl", self.masses, jv_a, jv_a)
        spin = jnp.einsum("bik,bij,bjl->kl", jw_a, inertia_world, jw_a)
        return trans + spin

    def coriolis_product(self, q: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
        """``C(q, a) b`` from Newton-Euler bias terms, by polarization.

        Along a velocity ``v`` the bodies' bias accelerations are ``Jdot v`` (one
        ``jax.jvp`` of the Jacobians) and the velocity-quadratic force is
        ``h(v) = sum_b Jv^T m Jdot_v v + Jw^T (I Jdot_w v + omega x I omega)`` (world frame);
        ``C(q, a) b`` is the symmetric bilinear form of ``h``:
        ``(h(a + b) - h(a - b)) / 4``. About a third of the cost of the Christoffel route
        on TIAGo; tests hold the two equal.

        Parameters
        ----------
        q, a, b : jax.Array, shape (n_q,)

        Returns
        -------
        jax.Array, shape (n_q,)
        """

        # One linearization: the Jacobians at q, and their derivative along any velocity.
        (rot, jv_a, jw_a), jacobians_along = jax.linearize(self._jacobians, q)
        inertia_world = jnp.einsum("bij,bjk,blk->bil", rot, self.inertias, rot)

        def quadratic(v: jax.Array) -> jax.Array:
            _, djv, djw = jacobians_along(v)
            omega = jnp.einsum("bik,k->bi", jw_a, v)
            acc = jnp.einsum("bik,k->bi", djv, v)
            alpha = jnp.einsum("bik,k->bi", djw, v)
            i_omega = jnp.einsum("bij,bj->bi", inertia_world, omega)
            torque = jnp.einsum("bij,bj->bi", inertia_world, alpha) + jnp.cross(omega, i_omega)
            force = self.masses[:, None] * acc
            return jnp.einsum("bik,bi->k", jv_a, force) + jnp.einsum("bik,bi->k", jw_a, torque)

        both = jax.vmap(quadratic)(jnp.stack([a + b, a - b]))
        return 0.25 * (both[0] - both[1])

    def gravity(self) -> jax.Array:
        """Gravitational acceleration in the world frame, shape (3,)."""
        return self.gravity_vector

    def guidance_point(self, q: jax.Array) -> jax.Array:
        """The origin of the end-effector link, shape (3,)."""
        rot, org, _, _ = self._frames(q)
        return org[self.ee_frame] + rot[self.ee_frame] @ self.ee_point

    def armature(self) -> jax.Array:
        """Wheel spin inertias on ``omega_R, omega_L`` plus the rotors' reflected inertia
        (``urdf_robot(armature=...)``) on every entry of ``z``, shape (n_z,)."""
        spin = jnp.concatenate(
            [self.wheel_inertia, jnp.zeros(self.n_m, dtype=self.wheel_inertia.dtype)]
        )
        return spin + self.joint_armature

    # -- names and drawing ------------------------------------------------------------------
    @property
    def labels(self) -> RobotLabels:
        """``q = (x, y, theta, <joint names>)``, ``z = (omega_R, omega_L, <joint>dot)``."""
        return joint_labels(self.joint_names, self.prismatic)

    @property
    def frame_parents(self) -> tuple[int, ...]:
        """Platform (-1), the moving frames' parents, then the end effector on its frame."""
        return (-1, *self.parents, self.ee_frame)

    def frame_transforms(self, q: jax.Array) -> jax.Array:
        """World poses of the platform, the actuated joints' frames and the end effector,
        shape (n_m + 2, 4, 4)."""
        rot, org, _, _ = self._frames(q)
        rot = jnp.concatenate([rot, rot[self.ee_frame][None]], axis=0)
        ee = org[self.ee_frame] + rot[self.ee_frame] @ self.ee_point
        return homogeneous(rot, jnp.concatenate([org, ee[None]], axis=0))

    @property
    def visuals(self) -> tuple[Visual, ...]:
        """The URDF's boxes, cylinders and spheres on their frames, and the two wheels."""
        r, b = float(self.wheel_radius), float(self.half_track)
        out = [
            Visual(0, placement(WHEEL_AXES, (0.0, side * b, r)), "cylinder", (r, 0.25 * r), "wheel")
            for side in (-1.0, 1.0)
        ]
        for frame, flat, shape, size, role in self.shapes:
            out.append(
                Visual(frame, np.asarray(flat, dtype=float).reshape(4, 4), shape, size, role)
            )
        return tuple(out)

    # -- what the URDF states ----------------------------------------------------------------
    @property
    def own_base(self) -> bool:
        """True when the URDF contains the base (wheel joints), False for an arm-only URDF on
        a :class:`~pathfollow.robot.urdf_base.BaseParams` platform."""
        return self.base_in_urdf

    @property
    def body_names(self) -> tuple[str, ...]:
        """The link of each moving frame: the root (or ``"platform"``), then the actuated
        joints' child links."""
        return self.frame_links

    @property
    def effort_limits(self) -> tuple[float, ...]:
        """The URDF's ``<limit effort>`` per input: the two wheels, then the actuated
        joints (``inf``: none)."""
        return self.efforts

    @property
    def velocity_limits(self) -> tuple[float, ...]:
        """The URDF's ``<limit velocity>`` per entry of ``z`` (``inf``: none)."""
        return self.speeds

    @property
    def position_limits(self) -> tuple[tuple[float, float], ...]:
        """The URDF's ``(lower, upper)`` of each actuated joint."""
        return self.ranges

    @property
    def joint_limits(self) -> dict[str, tuple[float, float, float, float]]:
        """``{joint: (lower, upper, velocity, effort)}`` of the actuated joints (URDF)."""
        return {
            n: (lo, hi, v, e)
            for n, (lo, hi), v, e in zip(
                self.joint_names,
                self.position_limits,
                self.velocity_limits[2:],
                self.effort_limits[2:],
                strict=True,
            )
        }

    def mechanism(self) -> MobileTree:
        """Frame ``k >= 1`` is the child of actuated joint ``k - 1``, placed by
        ``placements[k - 1]`` in its parent frame and moving about ``axes[k - 1]``; the
        wheels, effort limits and rotor armature are the URDF's."""
        arm = []
        for j in range(self.n_m):
            place = np.asarray(self.placements[j], dtype=float)
            arm.append(
                ArmBody(
                    name=self.body_names[j + 1],
                    parent=int(self.parents[j]) - 1,
                    pos=place[:3, 3].copy(),
                    rot=place[:3, :3].copy(),
                    axis=np.asarray(self.axes[j], dtype=float),
                    prismatic=bool(self.prismatic[j]),
                    mass=float(self.masses[j + 1]),
                    com=np.asarray(self.coms[j + 1], dtype=float),
                    inertia=np.asarray(self.inertias[j + 1], dtype=float),
                )
            )
        spin = np.asarray(self.wheel_inertia, dtype=float)
        return MobileTree(
            name=self.name,
            platform_mass=float(self.masses[0]),
            platform_com=np.asarray(self.coms[0], dtype=float),
            platform_inertia=np.asarray(self.inertias[0], dtype=float),
            wheel_radius=float(self.wheel_radius),
            half_track=float(self.half_track),
            wheel_signs=(float(self.wheel_signs[0]), float(self.wheel_signs[1])),
            wheel_inertia=(float(spin[0]), float(spin[1])),
            arm=tuple(arm),
            ee_body=int(self.ee_frame) - 1,
            ee_point=np.asarray(self.ee_point, dtype=float),
            payload=0.0,
            gravity=np.asarray(self.gravity_vector, dtype=float),
            effort_limits=tuple(float(e) for e in self.effort_limits),
            armature=tuple(float(a) for a in np.asarray(self.joint_armature)),
        )
