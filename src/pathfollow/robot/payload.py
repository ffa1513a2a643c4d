"""A point mass carried at the guidance point: the unmodelled payload of a robustness study.

``with_payload(model, mass)`` is ``model`` plus a point mass ``m`` at its guidance point
``p(q)`` (the end effector): kinetic energy ``+ 1/2 m |pdot|^2``, inertia
``Q + m J^T J`` with ``J = dp/dq``, potential ``- m g . p``. Everything downstream
(Christoffel ``C``, ``D``, the reduction) follows by autodiff as for any description.
The payload is an energy term, not a drawn body; the mass is an array leaf, so models
with different payloads share one compilation.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.errors import InputError
from pathfollow.robot.description import MobileManipulator
from pathfollow.small_linalg import tmm

if TYPE_CHECKING:
    from pathfollow.robot.mechanism import MobileTree


@functools.cache
def _payload_class(base: type) -> type:
    """``base`` with a point mass at the guidance point (one class per base type)."""

    class WithPayload(base):  # type: ignore[misc, valid-type]
        # Not ``payload_mass``: that is the property below (a field named like an inherited
        # property would be shadowed by it).
        payload: jax.Array

        @property
        def payload_mass(self) -> jax.Array:
            """The payload's mass (kg), shape ()."""
            return self.payload

        def bare(self) -> MobileManipulator:
            """The robot without the payload.

            Its energies are called on this instance, not through ``super()``: a base whose
            ``Q`` is the Hessian of its own ``T`` would otherwise see the payload twice.
            """
            return base(**{f.name: getattr(self, f.name) for f in dataclasses.fields(base)})

        def kinetic_energy(self, q: jax.Array, qdot: jax.Array) -> jax.Array:
            pdot = jax.jvp(self.guidance_point, (q,), (qdot,))[1]
            extra = 0.5 * self.payload_mass * jnp.sum(pdot * pdot)
            return self.bare().kinetic_energy(q, qdot) + extra

        def mass_matrix(self, q: jax.Array) -> jax.Array:
            jac = jax.jacfwd(self.guidance_point)(q)
            return self.bare().mass_matrix(q) + self.payload_mass * tmm(jac, jac)

        def potential(self, q: jax.Array) -> jax.Array:
            lift = jnp.sum(self.gravity() * self.guidance_point(q))
            return self.bare().potential(q) - self.payload_mass * lift

        def coriolis_product(self, q: jax.Array, a: jax.Array, b: jax.Array) -> None:
            # A base's own fast product (a URDF robot's Newton-Euler terms) knows nothing of
            # the payload: the Christoffel symbols of the mass matrix above do.
            return None

        def mechanism(self) -> MobileTree | None:
            """The base's mechanism with the payload welded at the guidance point."""
            tree = self.bare().mechanism()
            if tree is None:
                return None
            return dataclasses.replace(tree, payload=float(self.payload))

    WithPayload.__name__ = WithPayload.__qualname__ = f"{base.__name__}WithPayload"
    return WithPayload


def with_payload(model: MobileManipulator, mass: float) -> MobileManipulator:
    """``model`` carrying a point mass ``mass`` (kg) at its guidance point.

    Parameters
    ----------
    model
        Any description.
    mass
        Payload mass, >= 0 (0 gives a model with the same dynamics as ``model``).

    Raises
    ------
    InputError
        ``plant.payload.mass``: negative or not finite.
    """
    m = float(mass)
    if not np.isfinite(m) or m < 0:
        raise InputError("plant.payload.mass", f"must be a finite number >= 0 kg, got {mass!r}")
    cls = _payload_class(type(model))
    fields = {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}
    return cls(**fields, payload=np.float64(m))
