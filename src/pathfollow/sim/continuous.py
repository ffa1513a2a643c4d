"""The continuous controller's closed loop: an IMEX solve in error coordinates, by segments.

The loop state ``x = (q, e_z, u)`` is integrated by diffrax, explicit in the smooth motion,
implicit in the stiff velocity-error modes (:mod:`pathfollow.sim.fields`); by default with
KenCarp5's tableau and each implicit stage one direct linear solve
(:mod:`pathfollow.sim.linear_stiff_imex`), ``"kencarp5"`` being diffrax's own (chord
iterations on a Jacobian). The host cuts the run at the knot times (where ``z_ref``
or its derivative is not smooth), at the edges of external forces and at even progress
cuts; each segment is one call of a compiled solve. Saved states are physical
``(q, z, u)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow._jax import require_x64
from pathfollow.control.controller import PathFollowingController
from pathfollow.errors import Interrupted
from pathfollow.persistent_jit import persistent_jit
from pathfollow.sim.disturbances import ForceSchedule
from pathfollow.sim.fields import (
    ClosedLoop,
    acceptable,
    carry_across,
    error_coordinates,
    explicit_part,
    implicit_part,
    implicit_resolvent,
    physical_coordinates,
)
from pathfollow.sim.linear_stiff_imex import LinearStiffKenCarp5, LinearStiffTerm
from pathfollow.sim.options import ContinuousOptions, SolverSettings
from pathfollow.sim.plants import ModelPlant, same_kinematics, same_model
from pathfollow.sim.segments import continuous_solution, run_segments
from pathfollow.sim.solution import RawSolution

SOLVERS: dict[str, type] = {
    "kencarp5-linear": LinearStiffKenCarp5,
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
IMEX_SOLVERS: tuple[str, ...] = ("kencarp5-linear", "kencarp5", "kencarp4", "kencarp3")


def make_loop(
    plant: ModelPlant,
    controller: PathFollowingController,
    q0: np.ndarray,
    forces: ForceSchedule | None = None,
) -> ClosedLoop:
    """Pair a plant with a controller, deciding which vector field applies.

    The plant is *matched* when it is the controller's own model (same type, structure and
    parameters): then the exact cancellation of eq. 29 applies and the loop is integrated
    as before plants existed, bit for bit.
    """
    matched = same_model(plant.model, controller.model)
    same_kin = matched or same_kinematics(plant.model, controller.model, q0)
    forced = forces is not None and forces.count > 0
    limited = plant.limits is not None
    governed = controller.governor is not None
    return ClosedLoop(plant, controller, matched, same_kin, forced, limited, governed)


# Jitted so that each is traced once per compilation, however often diffrax calls it
# while tracing its stages, Jacobian and step-size selection (a several-fold cut in the
# time to build the program, which the persistent cache does not save).
_explicit_jit = jax.jit(explicit_part)
_implicit_jit = jax.jit(implicit_part)
_resolvent_jit = jax.jit(implicit_resolvent)


@dataclass(frozen=True)
class _SolverStructure:
    """What of :class:`SolverSettings` shapes the compiled solve (its static part).

    The tolerances are inputs of the program instead (:func:`_tolerances`): runs that
    differ only in them (a tight cross-check, a looser sweep) share one compilation.
    """

    solver: str
    max_steps: int
    scan_kind: str | None
    weighted: bool


def _split_settings(settings: SolverSettings) -> tuple[_SolverStructure, jax.Array]:
    """``settings`` as its static structure and its tolerances, shape (6,)."""
    structure = _SolverStructure(
        settings.solver,
        int(settings.max_steps),
        settings.scan_kind,
        settings.velocity_error_weight != 1.0,
    )
    return structure, _tolerances(settings)


def _tolerances(settings: SolverSettings) -> jax.Array:
    """``rtol, atol, newton_rtol, newton_atol, max_path_error, velocity_error_weight``."""
    values = [
        settings.rtol,
        settings.atol,
        settings.newton_rtol,
        settings.newton_atol,
        settings.max_path_error,
        settings.velocity_error_weight,
    ]
    return jnp.asarray(np.array(values, dtype=np.float64))


def _terms_and_solver(structure: _SolverStructure, tol: jax.Array):
    def explicit(t, x, args):
        return _explicit_jit(args[0], t, x, args[1])

    def implicit(t, x, args):
        return _implicit_jit(args[0], t, x)

    def both(t, x, args):
        return explicit(t, x, args) + implicit(t, x, args)

    if structure.solver == "kencarp5-linear":

        def resolvent(t, r, c, args):
            return _resolvent_jit(args[0], t, r, c)

        terms = diffrax.MultiTerm(diffrax.ODETerm(explicit), LinearStiffTerm(implicit, resolvent))
        return terms, LinearStiffKenCarp5()
    solver_cls = SOLVERS[structure.solver]
    kwargs: dict = {"scan_kind": structure.scan_kind}
    if issubclass(solver_cls, diffrax.AbstractImplicitSolver):
        # The chord iteration gets its own tolerance, decoupled from the step's rtol/atol
        # (diffrax's default, the step tolerance / 100, sits below the rounding noise of
        # the right-hand side near the arm's stretched pose).
        kwargs["root_finder"] = diffrax.VeryChord(rtol=tol[2], atol=tol[3])
    solver = solver_cls(**kwargs)
    if structure.solver in IMEX_SOLVERS:
        terms = diffrax.MultiTerm(diffrax.ODETerm(explicit), diffrax.ODETerm(implicit))
    else:
        terms = diffrax.ODETerm(both)
    return terms, solver


def _segment_impl(
    loop: ClosedLoop,
    x0: jax.Array,
    t0: jax.Array,
    t1: jax.Array,
    ts: jax.Array,
    force: jax.Array,
    structure: _SolverStructure,
    tol: jax.Array,
):
    """One segment ``[t0, t1]`` in error coordinates.

    ``structure`` and ``tol`` (shape (6,), :func:`_tolerances`) are the solver settings.
    Returns the physical states at ``ts`` (inside ``[t0, t1]``), the error state to start
    the next segment from (after the jump map at ``t1``), a status code (0 ok, 1 event,
    2 solver failure) and the solver statistics.
    """
    controller = loop.controller
    terms, solver = _terms_and_solver(structure, tol)

    def diverged(t, x, args, **kwargs):
        return jnp.logical_not(acceptable(args[0].controller, t, x, tol[4]))

    controller_kwargs: dict = {}
    if not loop.matched and structure.weighted:
        n_q, n_z = controller.model.n_q, controller.model.n_z
        weight = jnp.concatenate([jnp.ones(n_q), jnp.full(n_z, tol[5]), jnp.ones(1)])

        def norm(err: jax.Array) -> jax.Array:
            return jnp.sqrt(jnp.mean((weight * err) ** 2))

        controller_kwargs["norm"] = norm
    sol = diffrax.diffeqsolve(
        terms,
        solver,
        t0=t0,
        t1=t1,
        dt0=None,
        y0=x0,
        args=(loop, force),
        saveat=diffrax.SaveAt(ts=ts, t1=True),
        stepsize_controller=diffrax.PIDController(rtol=tol[0], atol=tol[1], **controller_kwargs),
        event=diffrax.Event(diverged),
        max_steps=structure.max_steps,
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


_solve_segment = persistent_jit(_segment_impl)


@persistent_jit
def _solve_segment_batch(loops: ClosedLoop, x0s, t0, t1, ts, forces, structure, tol):
    return jax.vmap(lambda lp, x, f: _segment_impl(lp, x, t0, t1, ts, f, structure, tol))(
        loops, x0s, forces
    )


@persistent_jit
def _to_error(controller: PathFollowingController, y0: jax.Array) -> jax.Array:
    return error_coordinates(controller, jnp.asarray(0.0), y0)


@persistent_jit
def _to_error_batch(controllers: PathFollowingController, y0s: jax.Array) -> jax.Array:
    return jax.vmap(lambda c, y: error_coordinates(c, jnp.asarray(0.0), y))(controllers, y0s)


def _state(q0, z0, u0, governed: bool = False) -> jax.Array:
    # A governed run starts at the nominal speed (s = 1).
    tail = [u0, 1.0] if governed else [u0]
    return jnp.concatenate([jnp.asarray(q0, float), jnp.asarray(z0, float), jnp.array(tail)])


def simulate_continuous(
    plant: ModelPlant,
    controller: PathFollowingController,
    q0: np.ndarray,
    z0: np.ndarray,
    u0: float,
    options: ContinuousOptions,
    forces: ForceSchedule | None = None,
) -> RawSolution:
    """Integrate a plant under the continuous controller (exact ``zdot_ref``).

    Parameters
    ----------
    plant
        The simulated robot (``ModelPlant(controller.model)``: the controller's own model).
    controller
        The controller, with its own model of the robot.
    q0 : numpy.ndarray, shape (n_q,)
    z0 : numpy.ndarray, shape (n_z,)
    u0 : float
        Initial path parameter (the domain start).
    options
        Output grid, knot times and solver settings.
    forces
        External generalized forces on the plant (default none).
    """
    require_x64()
    forces = forces if forces is not None else ForceSchedule.none(controller.model.n_q)
    loop = make_loop(plant, controller, q0, forces)
    x0 = _to_error(controller, _state(q0, z0, u0, loop.governed))
    structure, tol = _split_settings(options.solver)

    def solve(x, t0, t1, ts, f):
        return _solve_segment(loop, x, t0, t1, ts, f, structure, tol)

    arrived = _arrival_test(controller) if loop.governed else None
    ts = options.output_times()
    try:
        ys, code, stats = run_segments(solve, x0, options, [forces], None, arrived)
    except Interrupted as exc:
        ys, _, stats = exc.partial
        raw = continuous_solution(*_until_arrival(controller, ts, ys), 0, stats)
        exc.partial = raw._replace(status="interrupted", t_fail=exc.t)
        raise
    if loop.governed:
        ts, ys = _until_arrival(controller, ts, ys)
    return continuous_solution(ts, ys, int(code), stats)


def _path_end(controller: PathFollowingController) -> float:
    return float(np.asarray(controller.path.data.breaks)[-1])


def _arrival_test(controller: PathFollowingController):
    i, end = controller.model.n_q + controller.model.n_z, _path_end(controller)
    return lambda x: bool(np.all(x[..., i] >= end))


def _until_arrival(
    controller: PathFollowingController, ts: np.ndarray, ys: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The samples up to the first one at or past the end of the path (a governed run's
    end: it has no fixed time); all of them if it was not reached."""
    if controller.governor is None:
        return ts, ys
    u = ys[:, controller.model.n_q + controller.model.n_z]
    past = np.flatnonzero(np.isfinite(u) & (u >= _path_end(controller)))
    if not past.size:
        return ts, ys
    return ts[: past[0] + 1], ys[: past[0] + 1]


def simulate_continuous_batch(
    plants: Sequence[ModelPlant],
    controllers: Sequence[PathFollowingController],
    q0s: np.ndarray,
    z0s: np.ndarray,
    u0: float,
    options: ContinuousOptions,
    forces: Sequence[ForceSchedule] | None = None,
) -> list[RawSolution]:
    """Many continuous closed loops at once (``jax.vmap`` over the batch).

    Plants and controllers must share their structure (path shape, frame kind, robot
    model types, whether plant and model match, force windows count) and may differ in
    every array: gains, references, initial state, the plant's masses. Each member keeps
    its own adaptive step size; each segment runs until its last member finishes it.

    Parameters
    ----------
    plants, controllers
        B of each.
    q0s : numpy.ndarray, shape (B, n_q)
    z0s : numpy.ndarray, shape (B, n_z)
    u0 : float
    options
        Shared output grid and solver settings.
    forces
        B force schedules (default none).
    """
    require_x64()
    n = len(controllers)
    if forces is None:
        forces = [ForceSchedule.none(controllers[0].model.n_q)] * n
    loops = [
        make_loop(p, c, q, f) for p, c, q, f in zip(plants, controllers, q0s, forces, strict=True)
    ]
    flags = {(lp.matched, lp.same_kinematics, lp.forced) for lp in loops}
    if len({(lp.limited, lp.governed) for lp in loops}) > 1:
        raise ValueError("a batch must be all limited or all not, all governed or all not")
    limited, governed = loops[0].limited, loops[0].governed
    if len(flags) > 1:
        # One program serves the batch: every member must take the same vector field.
        same_kin = all(f[1] for f in flags)
        forced = any(f[2] for f in flags)
        loops = [
            ClosedLoop(lp.plant, lp.controller, False, same_kin, forced, limited, governed)
            for lp in loops
        ]
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *loops)
    y0s = jnp.stack([_state(q, z, u0, governed) for q, z in zip(q0s, z0s, strict=True)])
    x0s = _to_error_batch(stacked.controller, y0s)
    structure, tol = _split_settings(options.solver)

    def solve(x, t0, t1, ts, f):
        return _solve_segment_batch(stacked, x, t0, t1, ts, f, structure, tol)

    arrived = _arrival_test(controllers[0]) if governed else None
    ys, codes, stats = run_segments(solve, x0s, options, list(forces), n, arrived)
    ts = options.output_times()
    return [
        continuous_solution(
            *_until_arrival(controllers[i], ts, ys[i]),
            int(codes[i]),
            {k: v[i] for k, v in stats.items()},
        )
        for i in range(n)
    ]
