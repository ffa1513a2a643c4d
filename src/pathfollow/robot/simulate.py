"""Open-loop forward simulation of a model's reduced dynamics under given inputs (eq. 14).

No controller: the inputs come from a user function of ``(t, q, z)``. Used to check the
model itself (energy balance, constraint) and as a plant for experiments. The closed loop
has its own simulator (``pathfollow.sim``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.errors import NumericalError
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.reduction import forward_dynamics

TorqueFn = Callable[[jax.Array, jax.Array, jax.Array], jax.Array]

_SOLVERS: dict[str, Callable[[], diffrax.AbstractSolver]] = {
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
}


class OpenLoopTrajectory(NamedTuple):
    """A simulated motion, sampled at the requested times.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
    q : numpy.ndarray, shape (N, n_q)
    z : numpy.ndarray, shape (N, n_z)
    num_steps : int
        Accepted solver steps.
    """

    t: np.ndarray
    q: np.ndarray
    z: np.ndarray
    num_steps: int


class _ReducedField(eqx.Module):
    """Vector field of the reduced model; a pytree so diffrax's compile cache keys on the
    model's parameters and the torque function's identity, not on a fresh closure."""

    model: MobileManipulator
    torque_fn: TorqueFn

    def __call__(
        self, t: jax.Array, y: tuple[jax.Array, jax.Array], args: None
    ) -> tuple[jax.Array, jax.Array]:
        q, z = y
        return forward_dynamics(self.model, q, z, self.torque_fn(t, q, z))


def simulate_open_loop(
    model: MobileManipulator,
    q0: jax.Array | np.ndarray,
    z0: jax.Array | np.ndarray,
    torque_fn: TorqueFn,
    t1: float,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    saveat_ts: jax.Array | np.ndarray | None = None,
    *,
    t0: float = 0.0,
    solver: str = "dopri8",
    max_steps: int = 1_000_000,
) -> OpenLoopTrajectory:
    """Integrate ``qdot = G_f z``, ``Q* zdot = B* u - C* z - D*`` from ``t0`` to ``t1``.

    Parameters
    ----------
    model
        The description.
    q0 : array, shape (n_q,)
    z0 : array, shape (n_z,)
    torque_fn
        ``u = torque_fn(t, q, z)``, shape (n_z,), a pure JAX function. Compilation is cached
        per (model, torque_fn) pair, so reuse the same function object across calls.
    t1
        Final time.
    rtol, atol
        Step-size controller tolerances.
    saveat_ts : array, shape (N,), optional
        Output times in ``[t0, t1]``; default ``(t0, t1)``.
    t0
        Initial time.
    solver
        ``"dopri8"`` (default), ``"dopri5"`` or ``"tsit5"`` (the open-loop model is not stiff).
    max_steps
        Step budget.

    Returns
    -------
    OpenLoopTrajectory

    Raises
    ------
    NumericalError
        The solver failed (step budget, step size collapse, non-finite state).
    """
    ts = jnp.asarray([t0, t1] if saveat_ts is None else saveat_ts, dtype=jnp.float64)
    y0 = (jnp.asarray(q0, dtype=jnp.float64), jnp.asarray(z0, dtype=jnp.float64))
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_ReducedField(model, torque_fn)),
        _SOLVERS[solver](),
        # Times as arrays, not Python floats: those would be compile-time constants.
        t0=jnp.asarray(t0, dtype=jnp.float64),
        t1=jnp.asarray(t1, dtype=jnp.float64),
        dt0=None,
        y0=y0,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
        throw=False,
    )
    q, z = (np.asarray(a) for a in sol.ys)
    if sol.result != diffrax.RESULTS.successful:
        finite = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(z), axis=1)
        reached = float(np.asarray(ts)[finite][-1]) if finite.any() else t0
        raise NumericalError(
            f"open-loop simulation failed: {diffrax.RESULTS[sol.result]}", t=reached
        )
    return OpenLoopTrajectory(np.asarray(sol.ts), q, z, int(sol.stats["num_accepted_steps"]))
