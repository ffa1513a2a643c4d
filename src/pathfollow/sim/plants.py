"""Plants: what a closed-loop simulation integrates, apart from the controller's model.

The controller keeps its own model of the robot (``controller.model``); a plant is the
robot that is simulated. Two kinds:

* a continuous plant (:class:`ModelPlant`): the reduced (nh,h) model of any
  :class:`~pathfollow.robot.MobileManipulator` with its own parameters, as a pure JAX
  right-hand side that the compiled loops integrate;
* a host-loop plant (:class:`HostPlant`): an external engine stepped from Python
  (``reset``, then ``step(tau, dt)`` per controller sample), such as a physics simulator.

Both are a :class:`Plant`: what a run reports of its plant beyond the states (per-step
records, when the engine found the run unstable, its settings and its own frames) and the
reduced model (:attr:`Plant.reduced`) along which the run's outputs are evaluated.

When the plant is the controller's own model (no ``[plant]`` table), the continuous loop
takes the exact cancellation of eq. 29 and integrates the velocity error alone
(:func:`pathfollow.sim.fields.matched_explicit`).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.persistent_jit import persistent_jit
from pathfollow.robot import G_f
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.reduction import forward_dynamics


class ModelPlant(eqx.Module):
    """The reduced model of ``model`` as the simulated robot (eq. 12, 14).

    Attributes
    ----------
    model : MobileManipulator
        The true robot: its own masses, inertias, geometry (may differ from the
        controller's model).
    limits : jax.Array, shape (n_z,), optional
        Actuator effort limits (N m or N; ``inf`` for none): the plant's input saturates
        there, ``tau -> clip(tau, -limits, limits)``. None: ideal actuators.
    """

    model: MobileManipulator
    limits: jax.Array | None = None

    def saturate(self, tau: jax.Array) -> jax.Array:
        """What the actuators deliver of a demanded ``tau``, shape (n_z,)."""
        if self.limits is None:
            return tau
        return jnp.clip(tau, -self.limits, self.limits)

    def rhs(
        self, q: jax.Array, z: jax.Array, tau: jax.Array, force: jax.Array | None = None
    ) -> tuple[jax.Array, jax.Array]:
        """``qdot = G_f z``, ``zdot = Q*^-1 (B* tau - C* z - D* + G_f^T f)``.

        Parameters
        ----------
        q : jax.Array, shape (n_q,)
        z : jax.Array, shape (n_z,)
        tau : jax.Array, shape (n_z,)
            Inputs (wheel torques, joint torques/forces) as delivered (after
            :meth:`saturate`).
        force : jax.Array, shape (n_q,), optional
            External generalized force on ``q``.

        Returns
        -------
        qdot : jax.Array, shape (n_q,)
        zdot : jax.Array, shape (n_z,)
        """
        return forward_dynamics(self.model, q, z, tau, force)

    # -- Plant: a compiled plant has no engine of its own beside the model --------------
    @property
    def reduced(self) -> ModelPlant:
        """The plant itself: its outputs are its own model's."""
        return self

    @property
    def unstable_at(self) -> None:
        """None: the compiled loop reports a divergence in its own status."""
        return None

    @property
    def warnings(self) -> list[str]:
        """No engine warnings: ``[]``."""
        return []

    def records(self) -> dict[str, np.ndarray]:
        """No per-step records: ``{}``."""
        return {}

    def describe(self) -> dict[str, Any]:
        """No engine settings: ``{}``."""
        return {}

    def frames(self) -> None:
        """None: the run is drawn from its trajectory
        (:func:`pathfollow.viz.animation.write_animation`)."""
        return None


@runtime_checkable
class Plant(Protocol):
    """What a run simulates, as the runner sees it: a :class:`ModelPlant` or a host-loop
    plant (:class:`HostPlant`, e.g. :class:`~pathfollow.sim.mujoco_plant.MujocoPlant`).

    Attributes
    ----------
    reduced : ModelPlant
        The reduced model along which the run's outputs (``d``, ``z_ref``, ...) are
        evaluated and on which a host-loop run's twin runs; a :class:`ModelPlant` is its
        own.
    unstable_at : float or None
        When the engine found the simulation unstable (s), else None.
    warnings : list of str
        The engine's own warnings since the run started (the first few).
    """

    @property
    def reduced(self) -> ModelPlant: ...

    @property
    def unstable_at(self) -> float | None: ...

    @property
    def warnings(self) -> list[str]: ...

    def records(self) -> dict[str, np.ndarray]:
        """Per-step measurements of the last run, written as ``plant_contacts.npz``
        (docs/results.md); ``{}`` for none."""

    def describe(self) -> dict[str, Any]:
        """The engine's settings as ``summary.json``'s ``plant`` entries (``{}``: none)."""

    def frames(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The engine's own states over the last run, from which its renderer redraws it
        (MuJoCo's: ``(times, qpos)`` of
        :meth:`~pathfollow.sim.mujoco_plant.MujocoPlant.qpos_history`), or None: the run
        is drawn from its trajectory.

        Returns
        -------
        times : numpy.ndarray, shape (K,)
        states : numpy.ndarray, shape (K, n)
        """


@runtime_checkable
class HostPlant(Protocol):
    """A plant stepped from the host, one controller sample at a time.

    :func:`pathfollow.sim.host_loop.simulate_host` calls :meth:`reset` once, then per
    controller sample reads the state, computes the torques and calls :meth:`step` with
    them held for ``dt``. :class:`pathfollow.sim.host_loop.RK4HostPlant` is the reduced
    model behind this interface.
    """

    n_q: int
    n_z: int

    def reset(self, q0: np.ndarray, z0: np.ndarray) -> None:
        """Put the robot at ``(q0, z0)``."""

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The current ``(q, z)``, shapes (n_q,) and (n_z,)."""

    def step(self, tau: np.ndarray, dt: float, force: np.ndarray | None = None) -> None:
        """Advance by ``dt`` under torques ``tau`` (and an external force) held constant."""


def same_model(a: MobileManipulator, b: MobileManipulator) -> bool:
    """True when two models are the same robot: same type, structure and parameters."""
    if type(a) is not type(b):
        return False
    la, ta = jax.tree.flatten(a)
    lb, tb = jax.tree.flatten(b)
    return ta == tb and all(
        np.shape(x) == np.shape(y) and np.array_equal(np.asarray(x), np.asarray(y))
        for x, y in zip(la, lb, strict=True)
    )


@persistent_jit
def _kinematic_terms(model: MobileManipulator, qs: jax.Array):
    return jax.vmap(lambda q: (G_f(model, q), model.guidance_point(q)))(qs)


def same_kinematics(a: MobileManipulator, b: MobileManipulator, q0: np.ndarray) -> bool:
    """True when two models move alike: equal ``G_f(q)`` and guidance point ``p(q)``.

    Checked numerically (to 1e-12 relative) at ``q0`` and at 16 seeded configurations
    around it, so it holds for any pair of descriptions: a payload or a mass error keeps
    the kinematics, a wrong wheel radius or link length does not. When it holds, the
    controller's ``zdot_ref`` (taken along its model's ``G_f z``) is also the true rate of
    ``z_ref`` along the plant's motion.
    """
    if a.n_q != b.n_q or a.n_z != b.n_z:
        return False
    rng = np.random.default_rng(0)
    qs = np.asarray(q0, float) + rng.uniform(-1.0, 1.0, (16, a.n_q))
    qs = jnp.asarray(np.vstack([np.asarray(q0, float), qs]))
    ga, pa = _kinematic_terms(a, qs)
    gb, pb = _kinematic_terms(b, qs)
    return bool(
        np.allclose(np.asarray(ga), np.asarray(gb), rtol=1e-12, atol=1e-12)
        and np.allclose(np.asarray(pa), np.asarray(pb), rtol=1e-12, atol=1e-12)
    )
