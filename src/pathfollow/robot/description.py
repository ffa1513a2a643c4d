"""The description of a type-(nh,h) mobile manipulator (paper §3).

A description holds parameters only and answers geometric questions about a configuration
``q = (q_p, q_m)``: the platform's constraint matrix ``G(q_p)`` (eq. 10) and input matrix
``B_p``, the pose (centre-of-mass position and orientation) of every rigid body, the bodies'
masses and body-frame inertias, gravity and the guidance point ``p(q)``. From the bodies it
derives its energies: the kinetic energy ``T(q, qdot)``, its Hessian ``Q(q)`` and the
potential ``V(q)``. A description may override those three with closed forms (equal by
test), which is what :class:`pathfollow.robot.reference_robot.UnicycleRPRClosedForm` does
for speed. Everything else (``C``, ``D``, the reduction of eq. 14) is derived by autodiff
in :mod:`pathfollow.robot.dynamics` and :mod:`pathfollow.robot.reduction`.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.small_linalg import mm, tmm

if TYPE_CHECKING:
    from pathfollow.robot.mechanism import MobileTree


class RobotLabels(NamedTuple):
    """Names and units of a model's coordinates, velocities and inputs, for files and figures.

    Attributes
    ----------
    q, z, u : tuple of str
        Plain names (CSV headers, summaries), e.g. ``("x", "y", "theta", "arm_1_joint")``.
    q_units, z_units, u_units : tuple of str
        SI units per entry, e.g. ``"rad"``, ``"m/s"``, ``"N m"``.
    q_tex, z_tex, u_tex : tuple of str
        Mathtext labels for figures (without ``$``), e.g. ``r"\\omega_R"``.
    """

    q: tuple[str, ...]
    q_units: tuple[str, ...]
    z: tuple[str, ...]
    z_units: tuple[str, ...]
    u: tuple[str, ...]
    u_units: tuple[str, ...]
    q_tex: tuple[str, ...]
    z_tex: tuple[str, ...]
    u_tex: tuple[str, ...]


class Visual(NamedTuple):
    """A simple shape attached to one of the model's frames, for drawing.

    Attributes
    ----------
    frame : int
        Index into :meth:`MobileManipulator.frame_transforms`.
    placement : numpy.ndarray, shape (4, 4)
        Homogeneous pose of the shape in that frame.
    shape : str
        ``"box"`` (``size`` = full lengths along x, y, z), ``"cylinder"`` (``size`` = radius,
        length; axis along the local z, centred) or ``"sphere"`` (``size`` = radius,).
    size : tuple of float
    role : str
        ``"body"``, ``"wheel"``, ``"link"`` or ``"tool"``: picks the colour.
    """

    frame: int
    placement: np.ndarray
    shape: str
    size: tuple[float, ...]
    role: str = "link"


#: Axes of a wheel disc fixed to the platform: local x along the heading, local y up, so the
#: disc's axis (local z) lies on the axle.
WHEEL_AXES = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def placement(rotation: np.ndarray, translation: tuple[float, float, float]) -> np.ndarray:
    """A :class:`Visual`'s placement: the homogeneous pose (4, 4) of ``rotation`` (3, 3)
    and ``translation`` (3,)."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def homogeneous(rotations: jax.Array, positions: jax.Array) -> jax.Array:
    """Homogeneous poses (n, 4, 4) of rotations (n, 3, 3) and positions (n, 3), in JAX."""
    top = jnp.concatenate([rotations, positions[:, :, None]], axis=2)
    bottom = jnp.broadcast_to(
        jnp.array([0.0, 0.0, 0.0, 1.0], dtype=top.dtype), (top.shape[0], 1, 4)
    )
    return jnp.concatenate([top, bottom], axis=1)


def joint_labels(joint_names: tuple[str, ...], prismatic: tuple[bool, ...]) -> RobotLabels:
    """Labels of a differential-drive platform ``(x, y, theta)``, wheels ``(omega_R, omega_L)``
    and the arm joints ``joint_names`` (prismatic where ``prismatic`` is true).

    Returns
    -------
    RobotLabels
        Joint ``j`` gives ``q = j``, ``z = j + "dot"``, ``u = "tau_" + j`` (``"f_" + j`` when
        prismatic); units follow the joint kind.
    """
    names = tuple(joint_names)
    kinds = tuple(bool(k) for k in prismatic)

    def tex(name: str) -> str:
        return r"\mathrm{" + name.replace("_", r"\_") + "}"

    return RobotLabels(
        q=("x", "y", "theta", *names),
        q_units=("m", "m", "rad", *("m" if k else "rad" for k in kinds)),
        z=("omega_R", "omega_L", *(n + "dot" for n in names)),
        z_units=("rad/s", "rad/s", *("m/s" if k else "rad/s" for k in kinds)),
        u=(
            "tau_R",
            "tau_L",
            *(("f_" if k else "tau_") + n for n, k in zip(names, kinds, strict=True)),
        ),
        u_units=("N m", "N m", *("N" if k else "N m" for k in kinds)),
        q_tex=("x", "y", r"\theta", *(tex(n) for n in names)),
        z_tex=(r"\omega_R", r"\omega_L", *(r"\dot{" + tex(n) + "}" for n in names)),
        u_tex=(
            r"\tau_R",
            r"\tau_L",
            *(
                ("f" if k else r"\tau") + "_{" + tex(n) + "}"
                for n, k in zip(names, kinds, strict=True)
            ),
        ),
    )


def _vee(skew: jax.Array) -> jax.Array:
    """Axial vector of (a batch of) skew matrices, shape (..., 3)."""
    return jnp.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]], axis=-1)


class MobileManipulator(eqx.Module):
    """Abstract description of a non-holonomic platform carrying a holonomic arm.

    ``q`` has ``n_q = n_p + n_m`` entries (platform first), the auxiliary velocity
    ``z = (eta, qdot_m)`` has ``n_z = n_eta + n_m`` (eq. 12), so ``qdot = G_f(q) z``.

    Subclasses set the sizes ``n_p``, ``n_eta``, ``n_m`` (class variables, or static fields
    of the instance when they are known only at load time, as for a URDF) and implement the
    abstract methods. They must be pure JAX functions of ``q`` so that the model can be
    jitted, vmapped and differentiated to any order.
    """

    n_p: eqx.AbstractVar[int]
    n_eta: eqx.AbstractVar[int]
    n_m: eqx.AbstractVar[int]

    @property
    def n_q(self) -> int:
        """Number of generalized coordinates ``p + m``."""
        return self.n_p + self.n_m

    @property
    def n_z(self) -> int:
        """Number of auxiliary velocities ``n + m`` (eq. 12)."""
        return self.n_eta + self.n_m

    @abc.abstractmethod
    def platform_G(self, q_p: jax.Array) -> jax.Array:
        """Constraint (driftless system) matrix ``G(q_p)``: ``qdot_p = G eta`` (eq. 10).

        Parameters
        ----------
        q_p : jax.Array, shape (n_p,)

        Returns
        -------
        jax.Array, shape (n_p, n_eta)
            Its columns span the null space of the Pfaffian ``A(q_p)`` (eq. 9).
        """

    @abc.abstractmethod
    def platform_B(self, q_p: jax.Array) -> jax.Array:
        """Platform input matrix ``B_p(q_p)``: generalized forces ``B_p u_p`` (eq. 13).

        Parameters
        ----------
        q_p : jax.Array, shape (n_p,)

        Returns
        -------
        jax.Array, shape (n_p, n_eta)
        """

    @abc.abstractmethod
    def body_poses(self, q: jax.Array) -> tuple[jax.Array, jax.Array]:
        """World pose of every rigid body's centre of mass.

        Parameters
        ----------
        q : jax.Array, shape (n_q,)

        Returns
        -------
        positions : jax.Array, shape (n_b, 3)
            Centre-of-mass positions in the world frame.
        rotations : jax.Array, shape (n_b, 3, 3)
            Body-to-world rotation matrices (columns are the body axes).
        """

    @abc.abstractmethod
    def body_inertias(self) -> tuple[jax.Array, jax.Array]:
        """Mass and body-frame inertia about the centre of mass of every body.

        Returns
        -------
        masses : jax.Array, shape (n_b,)
        inertias : jax.Array, shape (n_b, 3, 3)
            Symmetric positive semi-definite, in the body axes of :meth:`body_poses`.
        """

    @abc.abstractmethod
    def gravity(self) -> jax.Array:
        """Gravitational acceleration in the world frame, shape (3,)."""

    @abc.abstractmethod
    def guidance_point(self, q: jax.Array) -> jax.Array:
        """The guidance point ``p(q)`` (the end effector), shape (3,)."""

    def body_velocities(self, q: jax.Array, qdot: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Centre-of-mass velocities (world) and angular velocities (body axes) of all bodies.

        Parameters
        ----------
        q, qdot : jax.Array, shape (n_q,)

        Returns
        -------
        v : jax.Array, shape (n_b, 3)
        omega : jax.Array, shape (n_b, 3)
            ``omega_b = vee(R_b^T Rdot_b)``.
        """
        (_, rot), (v, rot_dot) = jax.jvp(self.body_poses, (q,), (qdot,))
        return v, _vee(tmm(rot, rot_dot))

    def kinetic_energy(self, q: jax.Array, qdot: jax.Array) -> jax.Array:
        """``T = sum_b 1/2 m_b |v_b|^2 + 1/2 omega_b^T I_b omega_b``, shape ().

        Parameters
        ----------
        q, qdot : jax.Array, shape (n_q,)
        """
        v, omega = self.body_velocities(q, qdot)
        masses, inertias = self.body_inertias()
        spin = (omega[:, :, None] * inertias * omega[:, None, :]).sum((1, 2))
        return 0.5 * jnp.sum(masses * jnp.sum(v * v, axis=-1) + spin)

    def mass_matrix(self, q: jax.Array) -> jax.Array:
        """Inertia matrix ``Q(q) = d^2 T / d qdot^2`` (eq. 13), shape (n_q, n_q).

        ``T`` is a quadratic form in ``qdot``, so its Hessian equals
        ``sum_b m_b Jv_b^T Jv_b + Jw_b^T I_b Jw_b`` with the body Jacobians obtained by
        pushing unit velocities through :meth:`body_velocities`: ``n_q`` forward passes and
        no reverse pass, a smaller graph for the higher derivatives taken later.
        """
        n = q.shape[0]
        jv, jw = jax.vmap(lambda e: self.body_velocities(q, e), out_axes=-1)(
            jnp.eye(n, dtype=q.dtype)
        )
        masses, inertias = self.body_inertias()
        translational = (masses[:, None, None, None] * jv[..., :, None] * jv[..., None, :]).sum(
            (0, 1)
        )
        rotational = (jw[..., :, None] * mm(inertias, jw)[..., None, :]).sum((0, 1))
        return translational + rotational

    def potential(self, q: jax.Array) -> jax.Array:
        """Potential energy ``V(q) = -sum_b m_b g . c_b(q)`` (gravity only), shape ().

        Subclasses may add springs etc. by overriding.
        """
        positions, _ = self.body_poses(q)
        masses, _ = self.body_inertias()
        return -jnp.sum(masses * (positions * self.gravity()).sum(axis=-1))

    def coriolis_product(self, q: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array | None:
        """``C(q, a) b`` if the description has a faster route than Christoffel symbols.

        ``C(q, a) b`` is symmetric in ``a, b`` (Christoffel symbols are). None (the default):
        :func:`pathfollow.robot.reduction.christoffel_product` is used.

        Parameters
        ----------
        q, a, b : jax.Array, shape (n_q,)
        """
        return None

    def armature(self) -> jax.Array | None:
        """Inertia felt along each auxiliary velocity beyond the bodies' (wheel spin), or None.

        A wheel's spin is not a coordinate of ``q`` (nothing depends on its angle), so its
        spin inertia ``I_a`` enters the reduced model directly: ``Q* += diag(armature)``.
        Being constant it adds nothing to ``C*`` or ``D*``.

        Returns
        -------
        jax.Array, shape (n_z,), or None
            None (the default) when there is none.
        """
        return None

    @property
    def labels(self) -> RobotLabels:
        """Names and units of ``q``, ``z`` and ``u`` (default: joints ``q1, q2, ...``)."""
        n = int(self.n_m)
        return joint_labels(tuple(f"q{i + 1}" for i in range(n)), (False,) * n)

    @property
    def frame_parents(self) -> tuple[int, ...]:
        """Parent of each frame of :meth:`frame_transforms` (-1 for the platform frame)."""
        return tuple(range(-1, len(self.body_inertias()[0]) - 1))

    def frame_transforms(self, q: jax.Array) -> jax.Array:
        """World poses of the frames drawn as the robot's skeleton, shape (n_f, 4, 4).

        Frame 0 is the platform (at the floor, axes of the heading); the default is the
        bodies' centre-of-mass frames of :meth:`body_poses`, chained in order.
        """
        positions, rotations = self.body_poses(q)
        return homogeneous(rotations, positions)

    @property
    def visuals(self) -> tuple[Visual, ...]:
        """Simple shapes to draw on the frames (default: none, the skeleton only)."""
        return ()

    # -- optional features: what a description may state beyond its dynamics ---------------
    # Plain properties, never fields: a subclass holds the values in fields of other names
    # (a field named like an inherited property would be shadowed by it).
    @property
    def effort_limits(self) -> tuple[float, ...] | None:
        """The actuators' effort limit per input of ``u`` (``inf``: none), or None.

        Returns
        -------
        tuple of float, length n_z, or None
            None (the default): the description states no limits.
        """
        return None

    @property
    def velocity_limits(self) -> tuple[float, ...] | None:
        """The speed limit per entry of ``z`` (``inf``: none), or None (default: not stated).

        Returns
        -------
        tuple of float, length n_z, or None
        """
        return None

    @property
    def position_limits(self) -> tuple[tuple[float, float], ...] | None:
        """``(lower, upper)`` of each arm joint (``q_m`` order; ``-inf``/``inf``: none), or
        None (default: not stated).

        Returns
        -------
        tuple of (float, float), length n_m, or None
        """
        return None

    @property
    def joint_limits(self) -> dict[str, tuple[float, float, float, float]]:
        """``{joint: (lower, upper, velocity, effort)}`` of the arm joints whose limits are
        stated (default: none, ``{}``)."""
        return {}

    @property
    def body_names(self) -> tuple[str, ...] | None:
        """A name per body of :meth:`body_inertias` (platform first), or None (default:
        the bodies are unnamed)."""
        return None

    @property
    def own_base(self) -> bool:
        """True when the description's platform comes from its own source (a URDF with wheel
        joints) rather than from platform parameters (default: False)."""
        return False

    @property
    def payload_mass(self) -> jax.Array | None:
        """A point mass carried at the guidance point (kg, shape ()), or None (default: no
        payload; :func:`pathfollow.robot.payload.with_payload` adds one)."""
        return None

    def mechanism(self) -> MobileTree | None:
        """The description as a mechanism of bodies, joints and wheels, the input of a
        physics engine (:class:`pathfollow.robot.mechanism.MobileTree`), or None.

        Returns
        -------
        MobileTree or None
            None (the default): the description does not say how its bodies are jointed
            (nothing but its own equations can simulate it).
        """
        return None
