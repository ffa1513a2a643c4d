"""What turns a run into ``summary.json`` content (docs/results.md).

:func:`run_summary` assembles the summary of one run from its set-up, raw solution and
outputs; the other functions each give one of its entries (``robot``, ``solver``,
``plant``, ``speed_profile``, ``failure``, ``warnings``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pathfollow import __version__
from pathfollow.errors import NumericalError
from pathfollow.robot import MobileManipulator
from pathfollow.runner.assembly import GOVERNED_HORIZON, Setup, check_sample_time
from pathfollow.runner.checks import path_length
from pathfollow.sim.metrics import actuator_metrics, governor_metrics, run_metrics
from pathfollow.sim.options import DigitalOptions, SimulationOptions
from pathfollow.sim.solution import RawSolution
from pathfollow.sim.trajectory_analysis import knot_crossings


def run_summary(
    setup: Setup,
    raw: RawSolution,
    full: dict[str, np.ndarray],
    traj: dict[str, np.ndarray],
    wall: float,
) -> dict[str, Any]:
    """``summary.json`` of one run (docs/results.md), without its ``files``.

    Parameters
    ----------
    setup : Setup
    raw : RawSolution
    full : dict of numpy.ndarray
        Every output along the run (:func:`pathfollow.runner.execution.run_outputs`).
    traj : dict of numpy.ndarray
        The part of ``full`` saved as ``trajectory.npz``.
    wall : float
        Wall time of the simulation (s).
    """
    opts = setup.options
    knot_times = setup.knot_times
    governor = setup.controller.governor
    if governor is not None:
        knot_times = knot_crossings(full["t"], full["path_param"], setup.knot_params)
    metrics = run_metrics(full, knot_times, setup.controller.reference.approach_time())
    sc = setup.scenario
    summary: dict[str, Any] = {
        "scenario": sc.name,
        "version": __version__,
        **run_outcome(raw, traj),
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
            "zdot_ref": opts.zdot_ref if setup.digital else "exact",
            "sample_time": opts.sample_time if setup.digital else 0.0,
            "sample_time_bound": setup.ts_bound,
            "damping": float(setup.controller.gains.damping),
        },
        "plant": plant_summary(setup),
        **metrics,
        "wall_time_s": wall,
        "solver": solver_summary(opts, raw),
        "robot": robot_summary(sc.robot.model, setup.controller.model, metrics),
    }
    limits = setup.plant.reduced.limits
    if limits is not None:
        summary["actuators"] = actuator_metrics(full, np.asarray(limits))
    if governor is not None:
        summary["governor"] = {
            "margin": float(governor.margin),
            "recover": float(governor.recover),
            "brake": float(governor.brake),
            **governor_metrics(
                full, sc.traverse_duration(path_length(sc, setup.path)), setup.path.domain[1]
            ),
        }
    if setup.profile is not None:
        summary["speed_profile"] = profile_summary(setup)
    if raw.status != "completed":
        summary["failure"] = failure_message(setup, raw, traj)
    summary["warnings"] = implausible(traj)
    if sc.controller.allow_unstable_sample_time:
        beyond = check_sample_time(setup)
        if beyond is not None:
            summary["warnings"].append(beyond)
    if governor is not None and not summary["governor"]["arrived"] and summary["completed"]:
        nominal = summary["governor"]["nominal_arrival_time"]
        why = (
            f"even unslowed the path ends at {nominal:.4g} s"
            if nominal > opts.t_end
            else "the governor slowed the path more than that"
        )
        summary["warnings"].append(
            f"the end of the path was not reached within t_end = {opts.t_end:g} s: {why}; "
            "set simulation.t_end longer (or leave it out: a governed run then lasts until "
            f"the path ends, at most {GOVERNED_HORIZON:g} times the unslowed time)"
        )
    return summary


def run_outcome(raw: RawSolution, traj: dict[str, np.ndarray]) -> dict[str, Any]:
    """``completed``, ``status`` and ``t_end`` (the last saved time, s) of a run."""
    return {
        "completed": raw.status == "completed",
        "status": raw.status,
        "t_end": float(traj["t"][-1]) if len(traj["t"]) else 0.0,
    }


def robot_summary(name: str, model: MobileManipulator, metrics: dict[str, Any]) -> dict[str, Any]:
    """``summary.json``'s ``robot``: the inputs' names and units, and for a model with
    effort limits (a URDF robot) the limits and the inputs whose peak exceeds them.

    Limits are reported, not enforced: the peak after 1 s over the limit, per input.
    """
    labels = model.labels
    out: dict[str, Any] = {
        "model": name,
        "n_q": int(model.n_q),
        "n_z": int(model.n_z),
        "inputs": list(labels.u),
        "input_units": list(labels.u_units),
    }
    limits = model.effort_limits
    if limits is not None:
        out["effort_limits"] = [float(v) if np.isfinite(v) else None for v in limits]
        peak = metrics.get("max_abs_control_after_1s") or []
        out["over_effort_limit_after_1s"] = {
            name: round(float(p) / float(lim), 3)
            for name, p, lim in zip(labels.u, peak, limits, strict=False)
            if np.isfinite(lim) and p > lim
        }
    return out


#: Controls (N m or N) and velocities (rad/s or m/s) beyond anything a robot of this
#: kind can produce or reach: a run past them completed, but says so.
IMPLAUSIBLE_CONTROL = 1e6
IMPLAUSIBLE_VELOCITY = 1e4


def implausible(traj: dict[str, np.ndarray]) -> list[str]:
    """One-line warnings for a run whose torques or velocities are far beyond physical."""
    out = []
    for key, bound, what, unit in (
        ("controls", IMPLAUSIBLE_CONTROL, "a control", "N m or N"),
        ("z", IMPLAUSIBLE_VELOCITY, "a velocity in z", "rad/s or m/s"),
    ):
        values = traj.get(key)
        if values is None or not len(values):
            continue
        peak = np.abs(values)
        if np.nanmax(peak) > bound:
            i, j = np.unravel_index(int(np.nanargmax(peak)), peak.shape)
            out.append(
                f"implausible result: {what} reaches {values[i, j]:.3g} {unit} "
                f"({key}[{j}] at t = {traj['t'][i]:.6g} s), beyond {bound:.0e}; check the "
                "gains and the robot's parameters"
            )
    return out


def solver_summary(options: SimulationOptions, raw: RawSolution) -> dict[str, Any]:
    """``summary.json``'s ``solver``: the method, its tolerances and its statistics."""
    if isinstance(options, DigitalOptions):
        return {"name": "digital-zoh-rk4", **raw.stats}
    st = options.solver
    return {"name": st.solver, "rtol": st.rtol, "atol": st.atol, **raw.stats}


def plant_summary(setup: Setup) -> dict[str, Any]:
    """``summary.json``'s ``plant``: what was simulated, against the controller's model."""
    sc = setup.scenario
    spec = sc.plant
    ds = sc.disturbances
    out: dict[str, Any] = {"matches_model": spec is None}
    if spec is not None:
        out["model"] = spec.model or sc.robot.model
        out["params"] = dict(spec.params)
        out["payload_kg"] = spec.payload.mass if spec.payload is not None else 0.0
    if ds.force:
        out["forces"] = [f.model_dump() for f in ds.force]
    if setup.disturbances.noise is not None:
        out["noise"] = {"seed": ds.seed, "sigma_q": ds.noise_q, "sigma_z": ds.noise_z}
    if ds.delay_samples:
        out["delay_samples"] = ds.delay_samples
    if setup.hosted:
        plant = setup.plant
        out["kind"] = spec.kind if spec is not None else "model"
        out.update(plant.describe())
        records = plant.records()
        if records:
            out["contacts"] = contact_summary(records, plant.unstable_at)
    return out


def contact_summary(records: dict[str, np.ndarray], unstable_at: float | None) -> dict[str, Any]:
    """What the non-holonomic model ignores, from a MuJoCo run's contact records: peak slip
    of the wheel contacts (m/s), the smallest wheel load (N; 0 is a lift-off), the base's
    largest roll and pitch (rad), and when MuJoCo found the simulation unstable."""
    if not len(records["t"]):
        return {"unstable_at": unstable_at}
    normal = records["normal_force"]
    return {
        "peak_slip_lateral_m_s": float(np.max(np.abs(records["slip_lateral"]))),
        "peak_slip_longitudinal_m_s": float(np.max(np.abs(records["slip_longitudinal"]))),
        "min_wheel_load_N": float(np.min(normal)),
        "lift_off_s": float(np.sum(np.any(normal <= 0.0, axis=1)) * _record_step(records)),
        "peak_roll_rad": float(np.max(np.abs(records["roll"]))),
        "peak_pitch_rad": float(np.max(np.abs(records["pitch"]))),
        "unstable_at": unstable_at,
    }


def _record_step(records: dict[str, np.ndarray]) -> float:
    t = records["t"]
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def failure_message(setup: Setup, raw: RawSolution, traj: dict[str, np.ndarray]) -> str:
    """One sentence saying what failed, when, where on the path, and what to try."""
    t_fail = raw.t_fail if raw.t_fail is not None else float(traj["t"][-1])
    u_fail = float(traj["path_param"][-1]) if len(traj["path_param"]) else setup.u0
    opts = setup.options
    plant = setup.plant
    if plant.unstable_at is not None:
        # MuJoCo's own instability, not the controller's: the sample time is not the cause.
        said = f" (MuJoCo: {plant.warnings[0].rstrip('.')})" if plant.warnings else ""
        what = f"MuJoCo found the simulation unstable at t = {plant.unstable_at:.6g} s{said}"
        hint = (
            "its settings cannot carry this run: try a smaller plant.timestep, "
            'plant.integrator = "implicitfast", softer plant.solref, or check plant.friction '
            "and the robot's masses"
        )
    elif isinstance(opts, DigitalOptions):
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


def profile_summary(setup: Setup) -> dict[str, Any]:
    """``summary.json``'s ``speed_profile``: the plan, its arrival and what it cost."""
    res, spec = setup.profile, setup.scenario.controller.speed_profile
    m = res.motion
    x = res.udot**2
    ud = np.gradient(x, m.u) / 2.0
    tau = m.a * ud[:, None] + m.b * x[:, None] + m.c
    return {
        "margin": spec.margin,
        "points": spec.points,
        "planned_duration_s": res.duration + 0.5 * setup.scenario.reference.udot_ramp,
        "min_planned_rate": float(np.min(res.udot)),
        "planned_max_demand_ratio": float(np.max(np.abs(tau) / setup.plant.reduced.limits)),
        "computation_s": res.seconds,
    }
