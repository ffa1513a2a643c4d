"""From a scenario to a finished run: set-up, simulation, metrics and result files.

``prepare`` turns a validated :class:`~pathfollow.scenario.Scenario` into immutable
objects (path, frame, robot, controller, options); ``simulate`` runs the compiled loop and
evaluates every output; ``write_results`` writes design.md's result folder atomically,
``summary.json`` last.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow import __version__
from pathfollow.control.controller import Gains, PathFollowingController
from pathfollow.control.references import Reference
from pathfollow.errors import InputError, NumericalError, PathfollowError
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.frames import make_framed_path
from pathfollow.robot import end_effector, make_robot
from pathfollow.robot.reduction import reduced_mass_matrix
from pathfollow.scenario import Scenario
from pathfollow.sim.closed_loop import (
    RawSolution,
    SimulationOptions,
    simulate_continuous,
    simulate_digital,
)
from pathfollow.sim.io import write_json_atomic, write_npz_atomic, write_trajectory_csv
from pathfollow.sim.metrics import run_metrics
from pathfollow.sim.outputs import evaluate_outputs

TRAJECTORY_KEYS = (
    "t", "q", "z", "controls", "z_ref", "zdot_ref", "d", "d_des", "path_param", "p", "r", "S",
    "curvature", "torsion", "lyapunov_vdot", "lyapunov_target", "lyapunov_floor",
)  # fmt: skip


def _vector(value: float | list[float], n: int, field: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.size != n:
        raise InputError(field, f"needs 1 or {n} values, got {arr.size}: {arr.tolist()}")
    return arr


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a run needs, built and validated from a scenario.

    Attributes
    ----------
    scenario : Scenario
    path : BSplinePath
    controller : PathFollowingController
    q0, z0 : numpy.ndarray
    u0 : float
    options : SimulationOptions
    knot_params, knot_times : numpy.ndarray
        Distinct interior knots and the times the frame origin crosses them.
    ts_bound : float
        ``2 lambda_min(Q*(q0)) / max(K_d)``: a digital controller needs ``Ts`` below it.
    """

    scenario: Scenario
    path: BSplinePath
    controller: PathFollowingController
    q0: np.ndarray
    z0: np.ndarray
    u0: float
    options: SimulationOptions
    knot_params: np.ndarray
    knot_times: np.ndarray
    ts_bound: float


#: More output samples than this would not fit in memory (about 50 doubles per sample).
MAX_OUTPUT_SAMPLES = 10_000_000
#: More plant sub-steps per controller sample than this is a mistyped plant_step.
MAX_PLANT_SUBSTEPS = 100_000


def _check_path_domain(scenario: Scenario, path: BSplinePath) -> None:
    ps = scenario.path
    # With knots, the domain follows from them; a domain given as well must agree, or the
    # run would silently use a different parameter range than the file says.
    if ps.knots is not None and "domain" in ps.model_fields_set:
        a, b = path.domain
        if tuple(ps.domain) != (a, b):
            raise InputError(
                "path.domain",
                f"= [{ps.domain[0]:g}, {ps.domain[1]:g}] does not match the knots' domain "
                f"[{a:g}, {b:g}]; give one of them",
            )


def _check_timing(scenario: Scenario, t_end: float) -> None:
    sim, cs = scenario.simulation, scenario.controller
    where = "simulation.t_end" if sim.t_end is not None else "reference.udot"
    if not math.isfinite(t_end) or t_end <= 0:
        raise InputError(where, f"gives a run duration t_end = {t_end:g} s; it must be finite, > 0")
    samples = t_end * sim.output_rate
    if samples < 1:
        raise InputError(
            "simulation.output_rate",
            f"= {sim.output_rate:g} Hz gives fewer than 2 output samples in t_end = {t_end:g} s; "
            f"use output_rate >= {1.0 / t_end:g} Hz or a longer run",
        )
    if samples > MAX_OUTPUT_SAMPLES:
        raise InputError(
            "simulation.output_rate",
            f"= {sim.output_rate:g} Hz over t_end = {t_end:g} s ({where}) makes {samples:.3g} "
            f"output samples, more than {MAX_OUTPUT_SAMPLES:.0e}; lower the rate or shorten "
            "the run",
        )
    if cs.sample_time > 0:
        if cs.sample_time > 1.0 / sim.output_rate + 1e-15:
            raise InputError(
                "controller.sample_time",
                f"= {cs.sample_time:g} s is longer than the output interval "
                f"1/simulation.output_rate = {1.0 / sim.output_rate:g} s; use a shorter sample "
                "time or a lower output_rate",
            )
        substeps = cs.sample_time / sim.plant_step
        if substeps > MAX_PLANT_SUBSTEPS:
            raise InputError(
                "simulation.plant_step",
                f"= {sim.plant_step:g} s makes {substeps:.3g} plant steps per controller sample "
                f"(controller.sample_time = {cs.sample_time:g} s), more than "
                f"{MAX_PLANT_SUBSTEPS}; use plant_step >= "
                f"{cs.sample_time / MAX_PLANT_SUBSTEPS:g} s",
            )


def _approach_jumps(rs) -> tuple[float, ...]:
    # The quintic blend is C2 where it ends, so zdot_ref (which holds dd_d/dt^2) jumps there.
    return (float(rs.approach.duration),) if rs.approach.kind == "quintic" else ()


@eqx.filter_jit
def _start_terms(framed, model, u0, q0):
    u = jnp.asarray(u0, dtype=float)
    return (
        framed.position(u),
        framed.frame(u).S,
        end_effector(model, q0),
        reduced_mass_matrix(model, q0),
    )


def start_state(framed, model, u0: float, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``d(0) = S(u0)^T (p(q0) - r(u0))``, ``p(q0)`` and ``lambda_min(Q*(q0))``.

    Shared by :func:`prepare` and the batch variants, so both start from the same numbers.
    The terms are compiled (and kept in the persistent cache): evaluated op by op, the
    Hessian of the kinetic energy behind ``Q*`` takes seconds.

    Returns
    -------
    d0 : numpy.ndarray, shape (3,)
    p0 : numpy.ndarray, shape (3,)
    lam : float
        NaN when ``Q*(q0)`` is not finite.
    """
    r0, s0, p0, q_star = (
        np.asarray(v) for v in _start_terms(framed, model, u0, jnp.asarray(q0, dtype=float))
    )
    lam = float(np.linalg.eigvalsh(q_star)[0]) if np.all(np.isfinite(q_star)) else float("nan")
    return s0.T @ (p0 - r0), p0, lam


def prepare(scenario: Scenario) -> Setup:
    """Build path, frame, robot, references and controller; validate their consistency.

    Raises
    ------
    InputError
        With the scenario field at fault (e.g. ``robot.q0`` of the wrong length).
    GeometryError
        A path on which the chosen frame is undefined (``check_frame``): r' = 0 anywhere,
        or zero curvature under the Frenet frame (the message advises ``frame = "bishop"``).
    """
    ps = scenario.path
    path = BSplinePath.from_control_points(
        ps.control_points, ps.degree, ps.domain, ps.knots, ps.height
    )
    _check_path_domain(scenario, path)
    from pathfollow.geometry.defects import check_frame

    check_frame(path, ps.frame)
    framed = make_framed_path(path, ps.frame, ps.bishop_normal)
    model = make_robot(scenario.robot.model, scenario.robot.params)
    q0 = np.asarray(scenario.robot.q0, dtype=float)
    if q0.size != model.n_q:
        raise InputError(
            "robot.q0",
            f"needs {model.n_q} values (generalized coordinates of {scenario.robot.model}), "
            f"got {q0.size}",
        )
    z0 = np.zeros(model.n_z) if scenario.robot.z0 is None else np.asarray(scenario.robot.z0, float)
    if z0.size != model.n_z:
        raise InputError(
            "robot.z0",
            f"needs {model.n_z} values (velocities z of {scenario.robot.model}), got {z0.size}",
        )
    cs = scenario.controller
    gains = Gains(
        jnp.asarray(_vector(cs.Kk, 3, "controller.Kk")),
        jnp.asarray(_vector(cs.Kd, model.n_z, "controller.Kd")),
        jnp.asarray(cs.damping),
    )
    t_end = scenario.run_duration()
    _check_timing(scenario, t_end)
    a = path.domain[0]
    u0 = a
    rs = scenario.reference
    d0, p0, lam = start_state(framed, model, u0, q0)
    if not np.all(np.isfinite(d0)):
        # Finite but huge q0 entries overflow the forward kinematics.
        raise InputError(
            "robot.q0", f"gives a non-finite end-effector position {p0.tolist()}; check q0"
        )
    reference = Reference(
        jnp.asarray(d0),
        jnp.asarray(rs.offset, dtype=float),
        jnp.asarray(rs.approach.duration),
        rs.approach.kind,
        None,
        jnp.asarray(rs.udot),
    )
    controller = PathFollowingController(model, framed, reference, gains)
    knot_params, _ = path.interior_knots
    knot_times = (knot_params - a) / rs.udot
    sim = scenario.simulation
    options = SimulationOptions(
        t_end=t_end,
        output_rate=sim.output_rate,
        rtol=sim.rtol,
        atol=sim.atol,
        solver=sim.solver,
        max_steps=sim.max_steps,
        sample_time=cs.sample_time,
        zdot_ref=cs.zdot_ref,
        plant_step=sim.plant_step,
        max_path_error=sim.max_path_error,
        knot_times=tuple(sorted({*(float(t) for t in knot_times), *_approach_jumps(rs)})),
    )
    if not lam > 0:
        # A singular reduced inertia (e.g. zero masses and inertias together) makes the
        # dynamic law divide by zero; say so now rather than diverge at t = 0.
        raise InputError(
            "robot.params",
            f"the reduced inertia matrix Q*(q0) is not positive definite (smallest "
            f"eigenvalue {lam:.3g}); check the masses and inertias",
        )
    ts_bound = 2.0 * lam / float(np.max(np.asarray(gains.Kd)))
    return Setup(scenario, path, controller, q0, z0, u0, options, knot_params, knot_times, ts_bound)


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished (or failed) run.

    Attributes
    ----------
    setup : Setup
    trajectory : dict of numpy.ndarray
        design.md's ``trajectory.npz`` arrays (the finite part of the run).
    summary : dict
        design.md's ``summary.json``.
    raw : RawSolution
    """

    setup: Setup
    trajectory: dict[str, np.ndarray]
    summary: dict[str, Any]
    raw: RawSolution

    @property
    def completed(self) -> bool:
        """True when the run reached the end of the path."""
        return bool(self.summary["completed"])


def simulate(setup: Setup) -> RunResult:
    """Run the closed loop of ``setup`` and evaluate every output and metric.

    A failed run (divergence, solver failure) still returns its partial trajectory with
    ``summary["completed"] = False`` and a ``failure`` message; nothing is raised here.
    """
    opts = setup.options
    t0 = time.perf_counter()
    run = simulate_digital if opts.sample_time > 0 else simulate_continuous
    raw = run(setup.controller, setup.q0, setup.z0, setup.u0, opts)
    wall = time.perf_counter() - t0
    full = evaluate_outputs(setup.controller, raw)
    metrics = run_metrics(full, setup.knot_times, setup.controller.reference.approach_time())
    traj = {k: full[k] for k in TRAJECTORY_KEYS}
    sc = setup.scenario
    summary: dict[str, Any] = {
        "scenario": sc.name,
        "version": __version__,
        "completed": raw.status == "completed",
        "status": raw.status,
        "t_end": float(traj["t"][-1]) if len(traj["t"]) else 0.0,
        "t_end_planned": opts.t_end,
        "path": {
            "degree": setup.path.degree,
            "dimension": setup.path.dim,
            "domain": list(setup.path.domain),
            "knots": setup.knot_params.tolist(),
            "continuity_at_knots": (setup.path.degree - setup.path.interior_knots[1]).tolist(),
        },
        "frame": sc.path.frame,
        "controller": {
            "Kk": np.asarray(setup.controller.gains.Kk).tolist(),
            "Kd": np.asarray(setup.controller.gains.Kd).tolist(),
            "zdot_ref": opts.zdot_ref if opts.sample_time > 0 else "exact",
            "sample_time": opts.sample_time,
            "sample_time_bound": setup.ts_bound,
            "damping": float(setup.controller.gains.damping),
        },
        **metrics,
        "wall_time_s": wall,
        "solver": {
            "name": opts.solver if opts.sample_time == 0 else "digital-zoh-rk4",
            "rtol": opts.rtol,
            "atol": opts.atol,
            **raw.stats,
        },
    }
    if raw.status != "completed":
        summary["failure"] = failure_message(setup, raw, traj)
    return RunResult(setup, traj, summary, raw)


def failure_message(setup: Setup, raw: RawSolution, traj: dict[str, np.ndarray]) -> str:
    """One sentence saying what failed, when, where on the path, and what to try."""
    t_fail = raw.t_fail if raw.t_fail is not None else float(traj["t"][-1])
    u_fail = float(traj["path_param"][-1]) if len(traj["path_param"]) else setup.u0
    opts = setup.options
    if opts.sample_time > 0:
        hint = (
            f"the digital controller needs Ts below about 2 lambda_min(Q*)/k_d = "
            f"{setup.ts_bound * 1e3:.3g} ms here (Ts = {opts.sample_time * 1e3:.3g} ms): "
            "reduce controller.sample_time or controller.Kd"
        )
        what = "the digital closed loop diverged"
    elif raw.status == "solver-failed":
        what = f"the solver failed ({raw.stats.get('result', '')})"
        hint = "try simulation.max_steps larger, looser rtol/atol, or smaller gains"
    else:
        what = (
            "the closed loop diverged "
            "(state not finite or path error above simulation.max_path_error)"
        )
        hint = "check the gains, the initial state and the path's frame"
    return str(NumericalError(f"{what}; {hint}", t=t_fail, u=u_fail))


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_results(
    result: RunResult,
    out_dir: str | os.PathLike[str],
    figures: bool = True,
    animation: bool = True,
) -> list[Path]:
    """Write design.md's result folder; ``summary.json`` last, every file atomically.

    Each file is written to a temporary name beside it and renamed into place, so an
    interrupted run (exception, Ctrl-C, SIGKILL) leaves every file either as it was or
    complete in its new version, never half-written. ``summary.json`` comes last and lists
    the files of this run with their SHA-256 (``files``), so a reader can tell whether
    the folder mixes two runs. A failed run writes ``trajectory.partial.npz`` and a summary
    with ``completed = false`` and leaves an earlier complete ``trajectory.npz`` untouched.

    Raises
    ------
    PathfollowError
        The folder cannot be written (disk full, permissions changed during the run).
    """
    out = Path(out_dir)
    written: list[Path] = []
    traj = result.trajectory
    try:
        out.mkdir(parents=True, exist_ok=True)
        if result.completed:
            written.append(write_npz_atomic(out / "trajectory.npz", traj))
            written.append(write_trajectory_csv(out / "trajectory.csv", traj))
            if figures:
                written += _figures(result, out / "figures")
            if animation:
                written += _animation(result, out / "animation.gif")
        else:
            written.append(write_npz_atomic(out / "trajectory.partial.npz", traj))
            if figures and len(traj["t"]) > 10:
                written += _figures(result, out / "figures-partial")
        files = {
            Path(os.path.relpath(p, out)).as_posix(): {
                "bytes": p.stat().st_size,
                "sha256": _sha256(p),
            }
            for p in map(Path, written)
        }
        written.append(write_json_atomic(out / "summary.json", {**result.summary, "files": files}))
    except OSError as exc:
        # One line naming the file, not a traceback: e.g. the disk filled up mid-run.
        where = exc.filename or out
        raise PathfollowError(
            f"cannot write the results to '{out}' ({where}: {exc.strerror or exc}); "
            "files already there are complete, earlier or new versions"
        ) from exc
    return written


def _figure_context(result: RunResult) -> dict[str, Any]:
    setup = result.setup
    a, b = setup.path.domain
    u = np.linspace(a, b, 2000)
    return {
        "knot_times": setup.knot_times.tolist(),
        "knot_params": setup.knot_params.tolist(),
        "approach_duration": setup.controller.reference.approach_time(),
        "scenario_name": setup.scenario.name,
        "frame": setup.scenario.path.frame,
        "path_xyz": setup.path.evaluate(u, embed=True),
        "path_u": u,
        "params": setup.controller.model.params,
    }


def _figures(result: RunResult, folder: Path) -> list[Path]:
    from pathfollow.viz.run_figures import write_run_figures

    return list(write_run_figures(result.trajectory, folder, **_figure_context(result)))


def _animation(result: RunResult, target: Path) -> list[Path]:
    from pathfollow.viz.animation import write_animation

    ctx = _figure_context(result)
    write_animation(
        result.trajectory,
        target,
        params=ctx["params"],
        path_xyz=ctx["path_xyz"],
        scenario_name=ctx["scenario_name"],
    )
    return [target]


def device_info() -> str:
    """A short description of the JAX backend (for summaries and benchmarks)."""
    return f"jax {jax.__version__} on {jax.default_backend()}"
