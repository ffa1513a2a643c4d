"""The digital controller driving a host-loop plant: an external engine stepped from Python.

Per controller sample ``k`` (period ``Ts``): read ``(q, z)`` from the plant (plus seeded
measurement noise), compute the torques with the compiled
:class:`~pathfollow.control.realtime.RealTimeController` (the same law and backward
difference as the compiled digital loop), hold them (after the computation delay) while
the plant advances by ``Ts``, and advance the controller's own path parameter. A physics
engine plugs in through :class:`~pathfollow.sim.plants.HostPlant`; :class:`RK4HostPlant`
is the reduced model behind that interface, which makes the host loop testable against
the compiled one. Signals are handled between samples.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.control.controller import PathFollowingController
from pathfollow.control.realtime import RealTimeController
from pathfollow.errors import Interrupted
from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.reduction import forward_dynamics
from pathfollow.sim.digital import rk4
from pathfollow.sim.disturbances import ForceSchedule, SensorNoise
from pathfollow.sim.options import DigitalOptions
from pathfollow.sim.plants import HostPlant
from pathfollow.sim.progress import report
from pathfollow.sim.solution import RawSolution


@eqx.filter_jit
def _rk4_steps(model, q, z, tau, force, h, n):
    def field(y):
        return jnp.concatenate(forward_dynamics(model, y[: q.size], y[q.size :], tau, force))

    y = jax.lax.fori_loop(0, n, lambda i, y: rk4(field, y, h), jnp.concatenate([q, z]))
    return y[: q.size], y[q.size :]


# Module-level and taking their pytrees as arguments, so that every run reuses one
# compilation of each (a lambda closing over the controller would compile per run).
@eqx.filter_jit
def _path_error(controller: PathFollowingController, q, u, t) -> jax.Array:
    proj = controller.z_ref(q, u, t)[1][0]
    return jnp.linalg.norm(proj.d - controller.reference.d_des(t))


@eqx.filter_jit
def _advance(reference, u, t, h, n: int) -> jax.Array:
    """``u`` after ``n`` sub-steps of ``h`` from ``t`` at the rate held over each (as the
    compiled digital loop's frozen-time RK4 advances it); one dispatch per sample."""
    return jax.lax.fori_loop(0, n, lambda i, uu: uu + h * reference.udot(t + i * h), u)


@eqx.filter_jit
def _noise(noise: SensorNoise, k: jax.Array) -> tuple[jax.Array, jax.Array]:
    return noise.sample(k)


class RK4HostPlant:
    """The reduced model of ``model`` as a :class:`HostPlant`: compiled RK4 sub-steps.

    Parameters
    ----------
    model
        The simulated robot.
    max_step
        Largest RK4 step (s); a ``step(tau, dt)`` takes ``ceil(dt / max_step)`` of them.
    """

    def __init__(self, model: MobileManipulator, max_step: float = 1e-4) -> None:
        self.model = model
        self.max_step = float(max_step)
        self.n_q, self.n_z = int(model.n_q), int(model.n_z)
        self._q = np.zeros(self.n_q)
        self._z = np.zeros(self.n_z)

    def reset(self, q0: np.ndarray, z0: np.ndarray) -> None:
        """Put the robot at ``(q0, z0)``."""
        self._q, self._z = np.array(q0, dtype=float), np.array(z0, dtype=float)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The current ``(q, z)``."""
        return self._q.copy(), self._z.copy()

    def step(self, tau: np.ndarray, dt: float, force: np.ndarray | None = None) -> None:
        """Advance by ``dt`` under ``tau`` and ``force`` (n_q) held constant."""
        n = max(1, int(np.ceil(dt / self.max_step - 1e-9)))
        f = np.zeros(self.n_q) if force is None else np.asarray(force, dtype=float)
        q, z = _rk4_steps(self.model, self._q, self._z, jnp.asarray(tau), jnp.asarray(f),
                          jnp.asarray(dt / n), jnp.asarray(n))  # fmt: skip
        self._q, self._z = np.asarray(q), np.asarray(z)


def simulate_host(
    plant: HostPlant,
    controller: PathFollowingController,
    q0: np.ndarray,
    z0: np.ndarray,
    u0: float,
    options: DigitalOptions,
    noise: SensorNoise | None = None,
    forces: ForceSchedule | None = None,
) -> RawSolution:
    """Run the digital controller on a host-loop plant; the results contract of any run.

    The saved sample ``j`` holds the state at ``t_j`` and the torque applied from there on
    (the last controller sample of the interval), as in the compiled digital loop. A run
    whose state stops being finite, or whose path error (checked at the saved samples)
    exceeds ``options.max_path_error``, is ``"diverged"``.

    Parameters
    ----------
    plant
        Any :class:`HostPlant` (a physics engine, or :class:`RK4HostPlant`).
    controller
        The controller, with its own model.
    q0, z0, u0
        Start state and path parameter.
    options
        Sample time, ``zdot_ref`` mode, delay, output grid. ``plant_step`` is the plant's.
    noise, forces
        Measurement noise and external generalized forces (default none).
    """
    ts_ctrl = float(options.sample_time)
    per_out = options.samples_per_output()
    ts = options.output_times()
    n_q, n_z = controller.model.n_q, controller.model.n_z
    law = RealTimeController(controller, options.zdot_ref, ts_ctrl)
    ref = controller.reference
    noisy = noise is not None and noise.active
    plant.reset(q0, z0)
    # np.float64, never a Python float, wherever a compiled function takes it: filter_jit
    # holds Python floats static, which would compile _path_error and _advance once per value.
    u = np.float64(u0)
    pending = [np.zeros(n_z)] * options.delay_samples
    ys = np.full((ts.size, n_q + n_z + 1), np.nan)
    taus = np.full((ts.size, n_z), np.nan)
    zrds = np.full((ts.size, n_z), np.nan)
    substeps = options.substeps()
    h = ts_ctrl / substeps
    limits = getattr(plant, "limits", None)
    status, t_fail = "completed", None
    report(0.0)
    k = 0
    try:
        for j in range(ts.size):
            q, z = plant.state()
            ys[j] = np.concatenate([q, z, [u]])
            bad = not np.all(np.isfinite(ys[j]))
            if bad or float(_path_error(controller, q, u, ts[j])) >= options.max_path_error:
                ys[j] = np.nan
                status, t_fail = "diverged", float(ts[j])
                break
            for _ in range(per_out):
                t = k * ts_ctrl
                q, z = plant.state()
                if noisy:
                    dq, dz = _noise(noise, jnp.asarray(k))
                    q, z = q + np.asarray(dq), z + np.asarray(dz)
                tau = law.step(q, z, u, t)
                if pending:
                    pending.append(tau)
                    tau = pending.pop(0)
                if limits is not None:
                    # What the actuators deliver: the saved controls are the applied ones.
                    tau = np.clip(tau, -limits, limits)
                f = forces.active(t + 0.5 * ts_ctrl) if forces is not None else None
                plant.step(tau, ts_ctrl, f)
                # The controller's clock, integrated as the compiled loop does.
                u = np.float64(_advance(ref, u, np.float64(t), np.float64(h), substeps))
                k += 1
            taus[j], zrds[j] = tau, law.zdot_ref
            if j % max(1, ts.size // 100) == 0:
                report(j / ts.size)
    except Interrupted as exc:
        exc.t = float(ts[j])
        exc.partial = RawSolution(ts, ys, taus, zrds, "interrupted", exc.t, {"samples": k})
        raise
    report(1.0)
    stats = {"samples": k, "plant_substeps": options.substeps()}
    return RawSolution(ts, ys, taus, zrds, status, t_fail, stats)
