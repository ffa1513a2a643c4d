"""The digital controller driving a host-loop plant: an external engine stepped from Python.

Per controller sample ``k`` (period ``Ts``): read ``(q, z)`` from the plant (plus seeded
measurement noise), compute the torques with the compiled
:class:`~pathfollow.control.realtime.RealTimeController` (the same law and backward
difference as the compiled digital loop), hold them (after the computation delay) while
the plant advances by ``Ts``, and advance the controller's own path parameter. A physics
engine plugs in through :class:`~pathfollow.sim.plants.HostPlant`; :class:`RK4HostPlant`
is the reduced model behind that interface, which makes the host loop testable against
the compiled one. Signals are handled between samples. With a speed governor the law
keeps its speed factor between calls (as the compiled digital loop does), the path
parameter advances at ``s udot_nom``, ``s`` is saved after ``u``, and the run ends at
the first saved sample at or past the end of the path.

Per sample the loop makes one compiled call: the law, with the loop's own two numbers
beside it (:class:`_LoopLaw`: the path parameter after the sample and the path error
checked at a saved sample), each behind an optimization barrier so that the law is
compiled, and rounds, as the :class:`RealTimeController` alone does. It is built once
per controller, sample time and mode in a process (:func:`_loop_functions`): a second
run with the same controller does not trace it again.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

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
from pathfollow.sim.plants import HostPlant, ModelPlant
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
def _path_error_body(controller: PathFollowingController, q, u, t) -> jax.Array:
    proj = controller.z_ref(q, u, t)[1][0]
    return jnp.linalg.norm(proj.d - controller.reference.d_des(t))


def _advance_body(controller, reference, u, t, h, n: int, speed=None) -> jax.Array:
    """``u`` after ``n`` sub-steps of ``h`` from ``t`` at the rate held over each (as the
    compiled digital loop's frozen-time RK4 advances it). Unrolled: the same operations
    in the same order, without an XLA loop (whose iterations are dispatched one by one).
    ``speed`` (governed): sub-step ``i -> s`` at its start, which scales the rate."""
    if speed is not None:
        ctrl = eqx.tree_at(lambda c: c.reference, controller, reference)

        # The governed loop's own field: u at s udot_nom by RK4 at the frozen time.
        def body(i, uu):
            return rk4(lambda w: ctrl.path_rate(t + i * h, speed(i), w), uu, h)

    elif reference.speed is None:
        body = lambda i, uu: uu + h * reference.udot(t + i * h)  # noqa: E731
    else:
        # By speed the rate v / |r'(u)| depends on u: RK4 in u at the frozen time, as the
        # compiled loop's plant step takes it.
        ctrl = eqx.tree_at(lambda c: c.reference, controller, reference)

        def body(i, uu):
            return rk4(lambda w: ctrl.nominal_rate(t + i * h, w), uu, h)

    return jax.lax.fori_loop(0, n, body, u, unroll=True)


@eqx.filter_jit
def _path_error(controller: PathFollowingController, q, u, t) -> jax.Array:
    """The path error the loop checks, for a state ``(q, u)`` at ``t`` (np.float64 ``u`` and
    ``t``: filter_jit holds Python floats static)."""
    return _path_error_body(controller, q, u, t)


@eqx.filter_jit
def _noise(noise: SensorNoise, k: jax.Array) -> tuple[jax.Array, jax.Array]:
    return noise.sample(k)


class _LoopLaw(RealTimeController):
    """:class:`RealTimeController` whose call also gives the loop's path parameter and path
    error: :meth:`sample`.

    The extra inputs ``(q, u, t, h, t_out, reference arrays)`` follow the law's own in the
    input vector; the outputs ``(u after the sample, path error of (q, u) at t_out)``
    follow ``(tau, z_ref, zdot_ref)``. Optimization barriers keep the three apart, so the
    law's part is the same program as :class:`RealTimeController`'s and gives the same
    bits (checked over paper-k4-mujoco's run). The reference's float arrays are inputs
    (as :func:`_advance` under ``filter_jit`` had them), so the path parameter's
    arithmetic is not folded with them as constants.
    """

    def __init__(self, controller: PathFollowingController, zdot_ref: str, ts: float, n: int):
        self._substeps = int(n)
        dyn, static = eqx.partition(controller.reference, eqx.is_array)
        leaves, treedef = jax.tree_util.tree_flatten(dyn)
        self._ref_parts = (leaves, treedef, static)
        self._ref_packed = [
            i for i, a in enumerate(leaves) if jnp.asarray(a).dtype == jnp.float64
        ]  # the others stay constants
        self._ref_values = np.concatenate(
            [np.ravel(np.asarray(leaves[i], dtype=float)) for i in self._ref_packed] or [[]]
        )
        n_q = int(controller.model.n_q)
        self._n_extra = n_q + 4 + self._ref_values.size
        super().__init__(controller, zdot_ref, ts)

    def _make_law(self):
        law = super()._make_law()
        c, n = self._controller, self._substeps
        n_q, n_law = self._n_q, self._n_in - self._n_extra
        leaves, treedef, static = self._ref_parts
        sizes = [int(np.size(leaves[i])) for i in self._ref_packed]
        shapes = [np.shape(leaves[i]) for i in self._ref_packed]
        barrier = jax.lax.optimization_barrier

        n_z, governed = self._n_z, self._governed

        def merged(x: jax.Array) -> jax.Array:
            out = barrier(law(barrier(x[:n_law])))
            e = barrier(x[n_law:])
            q, u, t, h, t_out = e[:n_q], e[n_q], e[n_q + 1], e[n_q + 2], e[n_q + 3]
            arrays, at = list(leaves), n_q + 4
            for i, size, shape in zip(self._ref_packed, sizes, shapes, strict=True):
                arrays[i] = e[at : at + size].reshape(shape)
                at += size
            reference = eqx.combine(jax.tree_util.tree_unflatten(treedef, arrays), static)
            speed = None
            if governed:
                # The s this sample used (an input) and the sdot it chose.
                s, sdot = x[n_q + n_z + 2], out[3 * n_z + 1]
                speed = lambda i: c.governor.speed_after(s, sdot, i * h)  # noqa: E731
            u_next = _advance_body(c, reference, u, t, h, n, speed)
            err = _path_error_body(c, q, u, t_out)
            return jnp.concatenate([out, jnp.stack([u_next, err])])

        return merged

    @property
    def zdot_ref(self) -> np.ndarray:
        """``zdot_ref`` used by the last call, shape (n_z,) (not the extra outputs)."""
        n_z = self._n_z
        return self._last[2 * n_z : 3 * n_z].copy()

    def reset(self) -> None:
        super().reset()
        self._x[self._n_in - self._ref_values.size :] = self._ref_values

    def sample(self, q_seen, z_seen, q, u, t, h, t_out) -> tuple[np.ndarray, np.float64, float]:
        """Torques for the measured ``(q_seen, z_seen)`` (as :meth:`step`), ``u`` after the
        sample from ``t`` in sub-steps of ``h``, and the path error of the true ``(q, u)``
        at ``t_out``."""
        x, b = self._x, self._n_in - self._n_extra
        n_q = self._n_q
        x[b : b + n_q] = q
        x[b + n_q : b + n_q + 4] = (u, t, h, t_out)
        tau = self.step(q_seen, z_seen, u, t)
        last, m = self._last, self._n_law_out
        return tau, last[m], float(last[m + 1])


class _LoopFunctions:
    """The host loop's compiled law for one controller, sample time, mode and sub-steps."""

    def __init__(self, controller: PathFollowingController, zdot_ref: str, ts: float, n: int):
        self.controller = controller
        self.law = _LoopLaw(controller, zdot_ref, ts, n)
        self.busy = False


#: The last few controllers' laws, ``(id(controller), mode, Ts, sub-steps) -> them``; each
#: holds its controller (so the id stays its own).
_LOOP_FUNCTIONS: OrderedDict[tuple[int, str, float, int], _LoopFunctions] = OrderedDict()
_LOOP_CACHE_SIZE = 4
_LOOP_LOCK = threading.Lock()


def _loop_functions(
    controller: PathFollowingController, zdot_ref: str, ts: float, n: int
) -> _LoopFunctions:
    """The compiled law for ``controller``, built on its first run in this process.

    The last :data:`_LOOP_CACHE_SIZE` are kept. A run takes them for itself: a second run
    on another thread at the same time builds its own (the law keeps the previous
    sample's ``z_ref`` in backward-difference mode).
    """
    key = (id(controller), zdot_ref, float(ts), int(n))
    with _LOOP_LOCK:
        fns = _LOOP_FUNCTIONS.get(key)
        if fns is not None and fns.controller is controller and not fns.busy:
            fns.busy = True
            _LOOP_FUNCTIONS.move_to_end(key)
            return fns
    fresh = _LoopFunctions(controller, zdot_ref, ts, n)
    fresh.busy = True
    with _LOOP_LOCK:
        held = _LOOP_FUNCTIONS.get(key)
        if held is None or held.controller is not controller:
            _LOOP_FUNCTIONS[key] = fresh
            while len(_LOOP_FUNCTIONS) > _LOOP_CACHE_SIZE:
                _LOOP_FUNCTIONS.popitem(last=False)
    return fresh


class RK4HostPlant:
    """The reduced model of ``model`` as a :class:`HostPlant`: compiled RK4 sub-steps.

    A :class:`~pathfollow.sim.plants.Plant` with no engine of its own: no records, never
    unstable, no frames of its own; :attr:`reduced` is ``ModelPlant(model)``.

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
        self.reduced = ModelPlant(model)
        self.unstable_at: float | None = None
        self.warnings: list[str] = []

    def records(self) -> dict[str, np.ndarray]:
        """No per-step records: ``{}``."""
        return {}

    def describe(self) -> dict[str, Any]:
        """No engine settings: ``{}``."""
        return {}

    def frames(self) -> None:
        """None: drawn from the trajectory like a compiled run."""
        return None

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
    substeps = options.substeps()
    fns = _loop_functions(controller, options.zdot_ref, ts_ctrl, substeps)
    try:
        return _run(plant, controller, fns, q0, z0, u0, options, noise, forces)
    finally:
        fns.busy = False


def _run(
    plant: HostPlant,
    controller: PathFollowingController,
    fns: _LoopFunctions,
    q0: np.ndarray,
    z0: np.ndarray,
    u0: float,
    options: DigitalOptions,
    noise: SensorNoise | None,
    forces: ForceSchedule | None,
) -> RawSolution:
    ts_ctrl = float(options.sample_time)
    per_out = options.samples_per_output()
    ts = options.output_times()
    n_q, n_z = controller.model.n_q, controller.model.n_z
    law = fns.law
    law.reset()
    noisy = noise is not None and noise.active
    plant.reset(q0, z0)
    u = np.float64(u0)
    pending = [np.zeros(n_z)] * options.delay_samples
    # Governed: the law's speed factor is saved after u, and the run ends at the first
    # saved sample at or past the end of the path (as the compiled loop's).
    governed = controller.governor is not None
    u_end = float(np.asarray(controller.path.data.breaks)[-1]) if governed else np.inf
    ys = np.full((ts.size, n_q + n_z + 1 + governed), np.nan)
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
            y = ys[j]
            y[:n_q], y[n_q : n_q + n_z], y[n_q + n_z] = q, z, u
            if governed:
                y[-1] = law.speed_factor
                if u >= u_end:
                    # The torque held into the last sample, as the compiled loop saves it.
                    taus[j], zrds[j] = taus[j - 1], zrds[j - 1]
                    ts, ys, taus, zrds = ts[: j + 1], ys[: j + 1], taus[: j + 1], zrds[: j + 1]
                    break
            # Diverged: a non-finite state, or (found at the interval's first sample) too
            # far from the path.
            failed = not np.isfinite(y).all()
            for i in range(0 if failed else per_out):
                t = k * ts_ctrl
                if i > 0:
                    q, z = plant.state()
                q_seen, z_seen = q, z
                if noisy:
                    dq, dz = _noise(noise, jnp.asarray(k))
                    q_seen, z_seen = q + np.asarray(dq), z + np.asarray(dz)
                # The law, u after this sample, and the path error at ts[j] (checked at
                # the interval's first sample, before its torques are used).
                tau, u_next, err = law.sample(q_seen, z_seen, q, u, t, h, ts[j])
                if i == 0 and err >= options.max_path_error:
                    failed = True
                    break
                if pending:
                    pending.append(tau)
                    tau = pending.pop(0)
                if limits is not None:
                    # What the actuators deliver: the saved controls are the applied ones.
                    tau = np.clip(tau, -limits, limits)
                f = forces.active(t + 0.5 * ts_ctrl) if forces is not None else None
                plant.step(tau, ts_ctrl, f)
                # The controller's clock, integrated as the compiled loop does.
                u = u_next
                k += 1
            if failed:
                ys[j] = np.nan
                status, t_fail = "diverged", float(ts[j])
                break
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
