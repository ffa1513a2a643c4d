"""Closed-loop simulation: the robot under the path-following controller.

Two controllers:

* continuous: the law evaluated at every instant, ``zdot_ref`` exact. Substituting the law
  into the plant leaves ``Q* e_z' = -(C* + K_d) e_z`` for the velocity error (eq. 29), so
  the loop is integrated in error coordinates ``(q, e_z, u)`` by an IMEX method (diffrax
  KenCarp5 by default): explicit in the smooth motion, implicit in the stiff ``e_z`` modes
  (the paper's ``K_d = 500`` makes them decay at ~6000 1/s). The host cuts the run at the
  knot times, where ``z_ref`` or its derivative is not smooth, and carries ``z`` across;
* digital: the law sampled every ``Ts`` with zero-order hold, ``zdot_ref`` exact or by a
  backward difference between samples; the plant integrated between samples by RK4.

Each is one compiled function (the continuous one called once per segment). Saved states
are ``y = (q, z, u)``: configuration, auxiliary velocities and the path parameter.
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
from pathfollow.geometry.bspline import Side
from pathfollow.robot import G_f
from pathfollow.robot.reduction import (
    reduced_coriolis_product,
    reduced_gravity,
    reduced_input_matrix,
    reduced_mass_matrix,
)
from pathfollow.sim.progress import report
from pathfollow.small_linalg import cholesky_solve, mv

SOLVERS: dict[str, type] = {
    "kencarp5": diffrax.KenCarp5,
    "kencarp4": diffrax.KenCarp4,
    "kencarp3": diffrax.KenCarp3,
    "kvaerno5": diffrax.Kvaerno5,
    "kvaerno4": diffrax.Kvaerno4,
    "kvaerno3": diffrax.Kvaerno3,
    "tsit5": diffrax.Tsit5,
    "dopri8": diffrax.Dopri8,
}
#: Methods that take the closed loop as explicit + implicit parts (diffrax MultiTerm).
IMEX_SOLVERS: tuple[str, ...] = ("kencarp5", "kencarp4", "kencarp3")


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
        Solver step budget of each segment (continuous controller).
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
        knot, the approach ends); the continuous run is cut there (see :func:`segment_plan`).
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
    solver: str = "kencarp5"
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


def error_coordinates(
    controller: PathFollowingController, t: jax.Array, y: jax.Array, side: Side = "right"
) -> jax.Array:
    """``(q, z, u) -> (q, e_z, u)`` with ``e_z = z - z_ref(q, u, t)``, shape (n_q + n_z + 1,)."""
    q, z, u = split_state(controller, y)
    return jnp.concatenate([q, z - controller.z_ref(q, u, t, side)[0], u[None]])


def physical_coordinates(
    controller: PathFollowingController, t: jax.Array, x: jax.Array, side: Side = "right"
) -> jax.Array:
    """``(q, e_z, u) -> (q, z, u)``, the inverse of :func:`error_coordinates`."""
    q, e_z, u = split_state(controller, x)
    return jnp.concatenate([q, controller.z_ref(q, u, t, side)[0] + e_z, u[None]])


def error_rhs_explicit(
    controller: PathFollowingController, t: jax.Array, x: jax.Array
) -> jax.Array:
    """Non-stiff part of the closed loop in error coordinates ``x = (q, e_z, u)``.

    With the law substituted (eq. 29, ``C_K* = 0``), ``Q* e_z' = -(C* + K_d) e_z``: the
    velocity error obeys a linear homogeneous equation and ``zdot_ref`` is not needed at all.
    This part is ``(G_f (z_ref + e_z), -Q*^-1 C* e_z, udot)``; the stiff ``-Q*^-1 K_d e_z`` is
    :func:`error_rhs_implicit`. Their sum equals :func:`closed_loop_rhs` mapped through the
    change of coordinates (tests hold them equal).
    """
    model = controller.model
    q, e_z, u = split_state(controller, x)
    z = controller.z_ref(q, u, t)[0] + e_z
    e_dot = -cholesky_solve(
        reduced_mass_matrix(model, q), reduced_coriolis_product(model, q, z, e_z)
    )
    return jnp.concatenate([mv(G_f(model, q), z), e_dot, controller.reference.udot(t)[None]])


def error_rhs_implicit(
    controller: PathFollowingController, t: jax.Array, x: jax.Array
) -> jax.Array:
    """Stiff part ``(0, -Q*^-1 K_d e_z, 0)``: the velocity-error modes, ~K_d / lambda(Q*) 1/s.

    It needs no path evaluation, so the implicit stages of an IMEX method are cheap, and it
    is linear in ``e_z`` (the chord iteration converges at once).
    """
    model = controller.model
    q, e_z, _ = split_state(controller, x)
    e_dot = -cholesky_solve(reduced_mass_matrix(model, q), controller.gains.Kd * e_z)
    return jnp.concatenate([jnp.zeros_like(q), e_dot, jnp.zeros((1,), e_dot.dtype)])


# Jitted so that each is traced once per compilation, however often diffrax calls it
# while tracing its stages, Jacobian and step-size selection (a several-fold cut in the
# time to build the program, which the persistent cache does not save).
_explicit_jit = jax.jit(error_rhs_explicit)
_implicit_jit = jax.jit(error_rhs_implicit)


def _terms_and_solver(
    solver_name: str, newton_rtol: float, newton_atol: float, scan_kind: str | None
):
    def explicit(t, x, c):
        return _explicit_jit(c, t, x)

    def implicit(t, x, c):
        return _implicit_jit(c, t, x)

    def both(t, x, c):
        return explicit(t, x, c) + implicit(t, x, c)

    solver_cls = SOLVERS[solver_name]
    if issubclass(solver_cls, diffrax.AbstractImplicitSolver):
        # The chord iteration gets its own tolerance, decoupled from the step's rtol/atol
        # (diffrax's default, the step tolerance / 100, sits below the rounding noise of
        # the right-hand side near the arm's stretched pose).
        kwargs = dict(
            root_finder=diffrax.VeryChord(rtol=newton_rtol, atol=newton_atol), scan_kind=scan_kind
        )
    else:
        kwargs = dict(scan_kind=scan_kind)
    solver = solver_cls(**kwargs)
    if solver_name in IMEX_SOLVERS:
        terms = diffrax.MultiTerm(diffrax.ODETerm(explicit), diffrax.ODETerm(implicit))
    else:
        terms = diffrax.ODETerm(both)
    return terms, solver


def _snap_to_break(controller: PathFollowingController, u: jax.Array) -> jax.Array:
    """The nearest breakpoint if ``u`` lies within rounding of one, else ``u``."""
    breaks = controller.path.data.breaks
    nearest = breaks[jnp.argmin(jnp.abs(breaks - u))]
    close = jnp.abs(nearest - u) <= 1e-9 * jnp.maximum(1.0, jnp.abs(u))
    return jnp.where(close, nearest, u)


def carry_across(controller: PathFollowingController, t: jax.Array, x: jax.Array) -> jax.Array:
    """The error state just after ``t`` from the one just before (a segment boundary).

    The velocities ``z`` are continuous, ``z_ref`` need not be: at a knot of a C2 path the
    torsion jumps, and under an offset ``d != 0`` so does ``F`` and with it ``z_ref``. So
    ``z`` is rebuilt with the left limit of ``z_ref`` and split again with the right one:
    ``e_z+ = e_z- + z_ref(t-) - z_ref(t+)``. A path parameter within rounding of a knot is
    put exactly on it, so that the two limits are taken there. Away from knots it is the
    identity.

    Parameters
    ----------
    t : jax.Array, shape ()
    x : jax.Array, shape (n_q + n_z + 1,)
        ``(q, e_z, u)`` at ``t`` from the left.
    """
    _, _, u = split_state(controller, x)
    x = x.at[-1].set(_snap_to_break(controller, u))
    y = physical_coordinates(controller, t, x, side="left")
    return error_coordinates(controller, t, y, side="right")


def _segment_impl(
    controller: PathFollowingController,
    x0: jax.Array,
    t0: jax.Array,
    t1: jax.Array,
    ts: jax.Array,
    rtol: float,
    atol: float,
    max_path_error: float,
    solver_name: str,
    max_steps: int,
    newton_rtol: float,
    newton_atol: float,
    scan_kind: str | None,
):
    """One segment ``[t0, t1]`` of the continuous loop in error coordinates.

    Returns the physical states at ``ts`` (inside ``[t0, t1]``), the error state to start
    the next segment from (after the jump map at ``t1``), a status code and the solver
    statistics.
    """
    terms, solver = _terms_and_solver(solver_name, newton_rtol, newton_atol, scan_kind)

    def diverged(t, x, c, **kwargs):
        return jnp.logical_not(_acceptable(c, t, x, max_path_error))

    sol = diffrax.diffeqsolve(
        terms,
        solver,
        t0=t0,
        t1=t1,
        dt0=None,
        y0=x0,
        args=controller,
        saveat=diffrax.SaveAt(ts=ts, t1=True),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=diffrax.Event(diverged),
        max_steps=max_steps,
        throw=False,
    )
    xs, x_end = sol.ys[:-1], sol.ys[-1]
    ys = jax.vmap(lambda t, x: physical_coordinates(controller, t, x))(ts, xs)
    x_next = carry_across(controller, t1, x_end)
    code = jnp.where(
        sol.result == diffrax.RESULTS.successful,
        0,
        jnp.where(sol.result == diffrax.RESULTS.event_occurred, 1, 2),
    )
    return ys, x_next, code, sol.stats


_solve_segment = eqx.filter_jit(_segment_impl)


@eqx.filter_jit
def _solve_segment_batch(controllers: PathFollowingController, x0s: jax.Array, *rest):
    t0, t1, ts, *static = rest
    return jax.vmap(lambda c, x: _segment_impl(c, x, t0, t1, ts, *static))(controllers, x0s)


@eqx.filter_jit
def _to_error(controller: PathFollowingController, y0: jax.Array) -> jax.Array:
    return error_coordinates(controller, jnp.asarray(0.0), y0)


@eqx.filter_jit
def _to_error_batch(controllers: PathFollowingController, y0s: jax.Array) -> jax.Array:
    return jax.vmap(lambda c, y: error_coordinates(c, jnp.asarray(0.0), y))(controllers, y0s)


#: Segments the run is cut into besides the knots: each ends with a progress report.
PROGRESS_SEGMENTS = 20


def segment_plan(options: SimulationOptions) -> tuple[np.ndarray, list[np.ndarray]]:
    """Where the continuous run restarts the solver, and which samples each segment saves.

    Boundaries are the knot times (where ``z_ref`` may jump and the vector field is not
    smooth) and :data:`PROGRESS_SEGMENTS` even cuts; cuts within 1 ms of a knot are dropped.

    Returns
    -------
    bounds : numpy.ndarray, shape (K + 1,)
        ``0 = b_0 < ... < b_K = t_end``.
    index : list of numpy.ndarray
        Indices into :meth:`SimulationOptions.output_times` saved by segment k: those with
        ``b_k <= t < b_{k+1}`` (the last segment also saves ``t_end``).
    """
    ts = options.output_times()
    t_end = float(ts[-1])
    knots = sorted({float(k) for k in options.knot_times if 0.0 < k < t_end})
    cuts = [t_end * i / PROGRESS_SEGMENTS for i in range(1, PROGRESS_SEGMENTS)]
    cuts = [c for c in cuts if all(abs(c - k) > 1e-3 for k in knots)]
    bounds = np.array(sorted({0.0, t_end, *knots, *cuts}))
    seg = np.clip(np.searchsorted(bounds, ts, side="right") - 1, 0, len(bounds) - 2)
    return bounds, [np.flatnonzero(seg == k) for k in range(len(bounds) - 1)]


def _static_args(options: SimulationOptions) -> tuple:
    return (
        options.rtol,
        options.atol,
        options.max_path_error,
        options.solver,
        options.max_steps,
        options.newton_rtol,
        options.newton_atol,
        options.scan_kind,
    )


def _run_segments(solve, x0: jax.Array, options: SimulationOptions, batch: int | None):
    """Drive ``solve`` over :func:`segment_plan` from the host; returns stacked results.

    Shapes carry a leading batch axis when ``batch`` is not None. Members that stop (an
    event, a solver failure) keep their code; later segments start from their last state.
    """
    ts = options.output_times()
    bounds, index = segment_plan(options)
    width = max(1, max(len(i) for i in index))
    lead = () if batch is None else (batch,)
    n_y = x0.shape[-1]
    ys = np.full((*lead, ts.size, n_y), np.nan)
    code = np.zeros(lead, dtype=int)
    totals: dict[str, np.ndarray] = {}
    x = x0
    static = _static_args(options)
    report(0.0)
    for k, idx in enumerate(index):
        t0, t1 = bounds[k], bounds[k + 1]
        # Fixed width (padded with t1) so every segment reuses one compilation.
        seg_ts = np.full(width, t1)
        seg_ts[: idx.size] = ts[idx]
        out, x, c, stats = solve(x, jnp.asarray(t0), jnp.asarray(t1), jnp.asarray(seg_ts), *static)
        out, c = np.asarray(out), np.asarray(c)
        running = code == 0
        ys[..., idx, :] = np.where(running[..., None, None], out[..., : idx.size, :], np.nan)
        code = np.where(running, c, code)
        for key, v in stats.items():
            v = np.asarray(v)
            if v.shape == lead and key.startswith("num_"):
                totals[key] = totals.get(key, 0) + np.where(running, v, 0)
        report(t1 / bounds[-1])
        if not np.any(code == 0):
            break
    return ys, code, totals


def _continuous_solution(ts: np.ndarray, ys: np.ndarray, code: int, stats: dict) -> RawSolution:
    finite = np.all(np.isfinite(ys), axis=1)
    status = ("completed", "diverged", "solver-failed")[int(code)]
    t_fail = None
    if status != "completed" or not finite.all():
        status = "diverged" if status == "completed" else status
        bad = np.flatnonzero(~finite)
        t_fail = float(ts[bad[0]]) if bad.size else float(ts[-1])
    st = {k: int(np.asarray(v)) for k, v in stats.items()}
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

    The loop is integrated in error coordinates ``(q, e_z, u)`` (see
    :func:`error_rhs_explicit`), by default with the IMEX method KenCarp5: explicit in the
    smooth motion, implicit in the stiff velocity-error modes. It restarts at every knot
    time, where ``z`` is carried across and ``e_z`` re-split with the right-hand limit of
    ``z_ref``. Saved states are physical ``(q, z, u)``.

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
    x0 = _to_error(controller, y0)

    def solve(x, *rest):
        return _solve_segment(controller, x, *rest)

    ys, code, stats = _run_segments(solve, x0, options, None)
    return _continuous_solution(options.output_times(), ys, int(code), stats)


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
    Each member keeps its own adaptive step size; each segment runs until its last member
    finishes it.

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
    x0s = _to_error_batch(stacked, y0s)

    def solve(x, *rest):
        return _solve_segment_batch(stacked, x, *rest)

    ys, codes, stats = _run_segments(solve, x0s, options, len(controllers))
    ts = options.output_times()
    return [
        _continuous_solution(ts, ys[i], int(codes[i]), {k: v[i] for k, v in stats.items()})
        for i in range(len(controllers))
    ]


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
