"""Closed-loop simulation: the robot under the path-following controller.

Two controllers:

* continuous: the law evaluated at every instant, ``zdot_ref`` exact; integrated by an
  adaptive stiff solver (diffrax, Kvaerno5 by default: the paper's ``K_d = 500`` makes the
  velocity-error modes decay at ~6000 1/s) that steps exactly onto the knot times, where
  ``z_ref`` or its derivative is not smooth;
* digital: the law sampled every ``Ts`` with zero-order hold, ``zdot_ref`` exact or by a
  backward difference between samples; the plant integrated between samples by RK4.

Both are one compiled function each. The state is ``y = (q, z, u)``: configuration,
auxiliary velocities and the path parameter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.control.controller import PathFollowingController
from pathfollow.robot import G_f
from pathfollow.robot.reduction import (
    reduced_coriolis_product,
    reduced_gravity,
    reduced_input_matrix,
    reduced_mass_matrix,
)
from pathfollow.sim.progress import SinkProgressMeter, report
from pathfollow.small_linalg import cholesky_solve, mv

SOLVERS: dict[str, type] = {
    "kvaerno5": diffrax.Kvaerno5,
    "kvaerno4": diffrax.Kvaerno4,
    "kvaerno3": diffrax.Kvaerno3,
    "tsit5": diffrax.Tsit5,
    "dopri8": diffrax.Dopri8,
}


@dataclass(frozen=True)
class SimulationOptions:
    """How to integrate the closed loop.

    Attributes
    ----------
    t_end : float
        Final time (the run also ends when u reaches the end of the domain).
    output_rate : float
        Samples per second of the saved trajectory.
    rtol, atol : float
        Adaptive solver tolerances (continuous controller).
    solver : str
        One of :data:`SOLVERS`.
    max_steps : int
        Solver step budget.
    sample_time : float
        0 for the continuous controller; > 0 for the digital one (seconds).
    zdot_ref : str
        ``"exact"`` or ``"backward-difference"`` (digital controller only).
    plant_step : float
        Largest RK4 step of the plant between controller samples (digital).
    max_path_error : float
        A run whose ``|d - d_d|`` exceeds this (m) has diverged.
    knot_times : tuple of float
        Times at which the vector field is not smooth (the frame origin crosses an interior
        knot, the approach ends); the solver steps exactly onto them.
    newton_rtol, newton_atol : float
        Tolerances of the implicit solver's chord iteration.
    scan_kind : str or None
        How diffrax loops over Runge-Kutta stages; ``"lax"`` traces the vector field once
        (much faster compilation), None unrolls the stages.
    """

    t_end: float
    output_rate: float = 1000.0
    rtol: float = 1e-8
    atol: float = 1e-10
    solver: str = "kvaerno5"
    max_steps: int = 200_000
    sample_time: float = 0.0
    zdot_ref: str = "exact"
    plant_step: float = 1e-4
    max_path_error: float = 10.0
    knot_times: tuple[float, ...] = field(default_factory=tuple)
    newton_rtol: float = 1e-2
    newton_atol: float = 1e-5
    scan_kind: str | None = "lax"

    def output_times(self) -> np.ndarray:
        """Saved instants, shape (N,): 0, 1/rate, ..., ending exactly at t_end."""
        n = int(np.floor(self.t_end * self.output_rate + 1e-9))
        ts = np.arange(n + 1) / self.output_rate
        if ts[-1] < self.t_end - 1e-12:
            ts = np.append(ts, self.t_end)
        return ts


class RawSolution(NamedTuple):
    """What the compiled loop returns (numpy, after the run).

    Attributes
    ----------
    ts : numpy.ndarray, shape (N,)
    ys : numpy.ndarray, shape (N, n_q + n_z + 1)
        Saved states; rows after a failure are not finite.
    controls : numpy.ndarray or None, shape (N, n_z)
        Digital controller: the held torques. None for the continuous one (recomputed).
    zdot_ref : numpy.ndarray or None, shape (N, n_z)
        Digital controller: the zdot_ref it used.
    status : str
        ``"completed"``, ``"diverged"`` or ``"solver-failed"``.
    t_fail : float or None
        First time the state was not acceptable.
    stats : dict
        Solver statistics (steps, rejected steps).
    """

    ts: np.ndarray
    ys: np.ndarray
    controls: np.ndarray | None
    zdot_ref: np.ndarray | None
    status: str
    t_fail: float | None
    stats: dict


def split_state(controller: PathFollowingController, y: jax.Array):
    """``y -> (q, z, u)``."""
    n_q = controller.model.n_q
    n_z = controller.model.n_z
    return y[:n_q], y[n_q : n_q + n_z], y[n_q + n_z]


def closed_loop_rhs_reference(
    controller: PathFollowingController, t: jax.Array, y: jax.Array
) -> jax.Array:
    """``ydot = (G_f(q) z, Q*^-1 (B* u - C* z - D*), udot)`` with u from the full law (eq. 27).

    The literal route: torques from eq. 26-27 with every matrix formed, then the plant
    (eq. 14). :func:`closed_loop_rhs` computes the same vector field faster; tests hold the
    two equal.
    """
    q, z, u = split_state(controller, y)
    out = controller.control(t, q, z, u)
    Q, C, D, B, _ = out.dyn
    zdot = jnp.linalg.solve(Q, B @ out.u - C @ z - D)
    return jnp.concatenate([G_f(controller.model, q) @ z, zdot, controller.reference.udot(t)[None]])


def closed_loop_rhs(controller: PathFollowingController, t: jax.Array, y: jax.Array) -> jax.Array:
    """The closed-loop vector field of the continuous controller, in its cheapest exact form.

    Substituting the law (eq. 27) into the plant (eq. 14) with the controller's own model
    gives ``Q* zdot = Q* zdot_ref - (C* + C_K* + K_d) e_z`` (eq. 29). ``C_K*`` vanishes
    identically for every model of this package because ``C`` comes from Christoffel
    symbols (``Qdot = C + C^T`` implies ``Qdot* = C* + C*^T``; tests check it), and ``C*``
    is only needed times ``e_z``, so neither ``C*`` nor ``D*``, ``B*`` is formed. The
    torques themselves are evaluated along the saved trajectory afterwards.
    """
    model = controller.model
    q, z, u = split_state(controller, y)
    z_ref, zdot_ref, _ = controller.zdot_ref_exact(q, z, u, t)
    e_z = z - z_ref
    rhs = reduced_coriolis_product(model, q, z, e_z) + controller.gains.Kd * e_z
    Q = reduced_mass_matrix(model, q)
    zdot = zdot_ref - cholesky_solve(Q, rhs)
    return jnp.concatenate([mv(G_f(model, q), z), zdot, controller.reference.udot(t)[None]])


def plant_rhs(
    controller: PathFollowingController, t: jax.Array, y: jax.Array, tau: jax.Array
) -> jax.Array:
    """The robot alone under torques ``tau`` (eq. 12, 14).

    ``ydot = (G_f z, Q*^-1 (B* tau - C* z - D*), udot)``.
    """
    m = controller.model
    q, z, _ = split_state(controller, y)
    force = mv(reduced_input_matrix(m, q), tau) - reduced_coriolis_product(m, q, z, z)
    zdot = cholesky_solve(reduced_mass_matrix(m, q), force - reduced_gravity(m, q))
    return jnp.concatenate([mv(G_f(m, q), z), zdot, controller.reference.udot(t)[None]])


def _acceptable(controller: PathFollowingController, t: jax.Array, y: jax.Array, bound: float):
    q, _, u = split_state(controller, y)
    proj_d = controller.z_ref(q, u, t)[1][0].d
    err = jnp.linalg.norm(proj_d - controller.reference.d_des(t))
    return jnp.all(jnp.isfinite(y)) & (err < bound)


def _continuous_impl(
    controller: PathFollowingController,
    y0: jax.Array,
    ts: jax.Array,
    jump_ts: jax.Array,
    rtol: float,
    atol: float,
    max_path_error: float,
    solver_name: str,
    max_steps: int,
    newton_rtol: float,
    newton_atol: float,
    scan_kind: str | None,
):
    term = diffrax.ODETerm(lambda t, y, args: closed_loop_rhs(args, t, y))
    solver_cls = SOLVERS[solver_name]
    if issubclass(solver_cls, diffrax.AbstractImplicitSolver):
        # The Newton (chord) iteration gets its own, looser tolerance: near the arm's
        # stretched pose L L^T is ill-conditioned and the right-hand side's rounding noise
        # sits above diffrax's default (the step tolerance / 100), so every step would be
        # "divergent" and rejected. The step's accuracy is still set by rtol/atol.
        solver = solver_cls(
            root_finder=diffrax.VeryChord(rtol=newton_rtol, atol=newton_atol),
            scan_kind=scan_kind,
        )
    else:
        solver = solver_cls(scan_kind=scan_kind)
    pid = diffrax.PIDController(rtol=rtol, atol=atol)
    stepsize = diffrax.ClipStepSizeController(pid, jump_ts=jump_ts)

    def diverged(t, y, args, **kwargs):
        return jnp.logical_not(_acceptable(args, t, y, max_path_error))

    sol = diffrax.diffeqsolve(
        term,
        solver,
        t0=ts[0],
        t1=ts[-1],
        dt0=1e-5,
        y0=y0,
        args=controller,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=stepsize,
        event=diffrax.Event(diverged),
        max_steps=max_steps,
        throw=False,
        progress_meter=SinkProgressMeter(minimum_increase=0.01),
    )
    # 0 success, 1 divergence event, 2 solver failure: plain integers survive jax.vmap.
    code = jnp.where(
        sol.result == diffrax.RESULTS.successful,
        0,
        jnp.where(sol.result == diffrax.RESULTS.event_occurred, 1, 2),
    )
    return sol.ys, code, sol.stats


_solve_continuous = eqx.filter_jit(_continuous_impl)


@eqx.filter_jit
def _solve_continuous_batch(controllers: PathFollowingController, y0s: jax.Array, *static):
    return jax.vmap(lambda c, y: _continuous_impl(c, y, *static))(controllers, y0s)


def _continuous_args(options: SimulationOptions) -> tuple:
    ts = options.output_times()
    knots = np.array([k for k in options.knot_times if 0.0 < k < options.t_end], dtype=float)
    return (
        jnp.asarray(ts),
        jnp.asarray(knots) if knots.size else None,
        options.rtol,
        options.atol,
        options.max_path_error,
        options.solver,
        options.max_steps,
        options.newton_rtol,
        options.newton_atol,
        options.scan_kind,
    )


def _continuous_solution(ts: np.ndarray, ys: np.ndarray, code: int, stats: dict) -> RawSolution:
    finite = np.all(np.isfinite(ys), axis=1)
    status = ("completed", "diverged", "solver-failed")[int(code)]
    t_fail = None
    if status != "completed" or not finite.all():
        status = "diverged" if status == "completed" else status
        bad = np.flatnonzero(~finite)
        t_fail = float(ts[bad[0]]) if bad.size else float(ts[-1])
    st = {k: int(np.asarray(v)) for k, v in stats.items() if np.ndim(v) == 0}
    st["result"] = {
        "completed": "",
        "diverged": "divergence event",
        "solver-failed": "step size collapse or step budget exhausted",
    }[status]
    return RawSolution(ts, ys, None, None, status, t_fail, st)


def simulate_continuous(
    controller: PathFollowingController,
    q0: np.ndarray,
    z0: np.ndarray,
    u0: float,
    options: SimulationOptions,
) -> RawSolution:
    """Integrate the closed loop with the continuous controller (exact zdot_ref).

    Parameters
    ----------
    controller
        The controller (its model is also the plant).
    q0 : numpy.ndarray, shape (n_q,)
    z0 : numpy.ndarray, shape (n_z,)
    u0 : float
        Initial path parameter (the domain start).
    options
        Solver settings; ``sample_time`` must be 0.
    """
    y0 = jnp.concatenate([jnp.asarray(q0, float), jnp.asarray(z0, float), jnp.array([u0])])
    args = _continuous_args(options)
    ys, result, stats = _solve_continuous(controller, y0, *args)
    return _continuous_solution(np.asarray(args[0]), np.asarray(ys), result, stats)


def simulate_continuous_batch(
    controllers: list[PathFollowingController],
    q0s: np.ndarray,
    z0s: np.ndarray,
    u0: float,
    options: SimulationOptions,
) -> list[RawSolution]:
    """Many continuous closed loops at once (``jax.vmap`` over the batch).

    The controllers must share their structure (path shape, frame kind, robot model) and
    may differ in every array: gains, references (offset, approach), initial state.
    Each member keeps its own adaptive step size; the batch runs until the last finishes.

    Parameters
    ----------
    controllers
        B controllers.
    q0s : numpy.ndarray, shape (B, n_q)
    z0s : numpy.ndarray, shape (B, n_z)
    u0 : float
    options
        Shared solver settings.
    """
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *controllers)
    y0s = jnp.concatenate(
        [jnp.asarray(q0s, float), jnp.asarray(z0s, float), jnp.full((len(controllers), 1), u0)],
        axis=1,
    )
    args = _continuous_args(options)
    ys, results, stats = _solve_continuous_batch(stacked, y0s, *args)
    ts = np.asarray(args[0])
    ys = np.asarray(ys)
    out = []
    for i in range(len(controllers)):
        st = {k: np.asarray(v)[i] for k, v in stats.items() if np.ndim(v) == 1}
        out.append(_continuous_solution(ts, ys[i], int(np.asarray(results)[i]), st))
    return out


def _rk4(f, y: jax.Array, h: jax.Array) -> jax.Array:
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@eqx.filter_jit
def _solve_digital(
    controller: PathFollowingController,
    y0: jax.Array,
    n_out: int,
    per_out: jax.Array,
    n_sub: jax.Array,
    ts_ctrl: jax.Array,
    backward: bool,
    max_path_error: float,
):
    model = controller.model

    def plant(y: jax.Array, tau: jax.Array, t: jax.Array) -> jax.Array:
        return plant_rhs(controller, t, y, tau)

    def one_sample(k: jax.Array, carry: tuple):
        y, zr_prev, have_prev, ok, t_fail, _tau, _zrd = carry
        t = k * ts_ctrl
        q, z, u = split_state(controller, y)
        if backward:
            zr, _ = controller.z_ref(q, u, t)
            zrd = jnp.where(have_prev, (zr - zr_prev) / ts_ctrl, jnp.zeros_like(zr))
            tau, _, _ = controller.torques(t, q, z, u, zdot_ref=zrd)
        else:
            tau, zr, zrd = controller.torques(t, q, z, u)
        h = ts_ctrl / n_sub

        def sub(i: jax.Array, yy: jax.Array) -> jax.Array:
            return _rk4(lambda v: plant(v, tau, t + i * h), yy, h)

        y_next = jax.lax.fori_loop(0, n_sub, sub, y)
        good = ok & _acceptable(controller, t + ts_ctrl, y_next, max_path_error)
        t_fail = jnp.where(ok & ~good, t + ts_ctrl, t_fail)
        # Once diverged the state is frozen: the loop then only runs out its (cheap) count.
        y_next = jnp.where(good, y_next, y)
        return (y_next, zr, jnp.array(True), good, t_fail, tau, zrd)

    n_z = model.n_z
    init = (
        y0,
        jnp.zeros(n_z),
        jnp.array(False),
        jnp.array(True),
        jnp.array(jnp.inf),
        jnp.zeros(n_z),
        jnp.zeros(n_z),
    )

    def outer_cond(state: tuple) -> jax.Array:
        j, carry, _ = state
        return (j < n_out) & carry[3]

    def outer_body(state: tuple) -> tuple:
        j, carry, bufs = state
        ys, taus, zrds = bufs
        y_start = carry[0]
        carry = jax.lax.fori_loop(j * per_out, (j + 1) * per_out, one_sample, carry)
        # Record the state at the start of the output interval with the torque held there.
        # A host callback every ~1 % of the run drives the progress bar.
        jax.lax.cond(
            j % jnp.maximum(1, n_out // 100) == 0,
            lambda: jax.debug.callback(report, j / n_out),
            lambda: None,
        )
        ys = ys.at[j].set(y_start)
        taus = taus.at[j].set(carry[5])
        zrds = zrds.at[j].set(carry[6])
        return j + 1, carry, (ys, taus, zrds)

    bufs = (
        jnp.full((n_out, y0.size), jnp.nan),
        jnp.full((n_out, n_z), jnp.nan),
        jnp.full((n_out, n_z), jnp.nan),
    )
    _, carry, bufs = jax.lax.while_loop(outer_cond, outer_body, (jnp.array(0), init, bufs))
    return bufs, carry[3], carry[4]


def simulate_digital(
    controller: PathFollowingController,
    q0: np.ndarray,
    z0: np.ndarray,
    u0: float,
    options: SimulationOptions,
) -> RawSolution:
    """Integrate the closed loop with the digital (sampled, zero-order hold) controller.

    The saved sample ``j`` holds the state at ``t_j`` and the torque applied from there on
    (when several controller samples fall in one output interval: the last one).
    """
    ts_ctrl = float(options.sample_time)
    out_dt = 1.0 / options.output_rate
    per_out = max(1, round(out_dt / ts_ctrl))
    out_dt = per_out * ts_ctrl
    n_out = int(np.floor(options.t_end / out_dt + 1e-9)) + 1
    n_sub = max(1, int(np.ceil(ts_ctrl / options.plant_step - 1e-9)))
    y0 = jnp.concatenate([jnp.asarray(q0, float), jnp.asarray(z0, float), jnp.array([u0])])
    # Sample time and loop counts are traced, so studies over Ts share one compilation.
    (ys, taus, zrds), ok, t_fail = _solve_digital(
        controller,
        y0,
        n_out,
        jnp.asarray(per_out),
        jnp.asarray(n_sub),
        jnp.asarray(ts_ctrl),
        options.zdot_ref == "backward-difference",
        options.max_path_error,
    )
    ts = np.arange(n_out) * out_dt
    ok = bool(ok)
    stats = {"samples": round(options.t_end / ts_ctrl), "plant_substeps": n_sub}
    return RawSolution(
        ts,
        np.asarray(ys),
        np.asarray(taus),
        np.asarray(zrds),
        "completed" if ok else "diverged",
        None if ok else float(t_fail),
        stats,
    )
