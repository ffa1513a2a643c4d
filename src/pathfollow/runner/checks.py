"""Cross-checks between a scenario's fields, and the objects they configure.

What no single field's validation (:mod:`pathfollow.scenario`) can see: a run duration
against the output rate and sample time, a path domain against its knots, the
redundancy, governor and disturbance settings against the robot and the controller,
and the digital sample-time bound. Each raises :class:`~pathfollow.errors.InputError`
naming the field to change.
"""

from __future__ import annotations

import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from pathfollow.control.governor import SpeedGovernor
from pathfollow.control.redundancy import Redundancy
from pathfollow.errors import InputError
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.robot import MobileManipulator
from pathfollow.scenario import Scenario
from pathfollow.sim.disturbances import Disturbances, ForceSchedule, SensorNoise


def _vector(value: float | list[float], n: int, field: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.size != n:
        raise InputError(field, f"needs 1 or {n} values, got {arr.size}: {arr.tolist()}")
    return arr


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


def _rate_key(scenario: Scenario) -> str:
    """The key that sets how fast the frame origin moves: ``reference.udot`` or ``.speed``."""
    return "reference.udot" if scenario.reference.speed is None else "reference.speed"


def path_length(scenario: Scenario, path: BSplinePath) -> float | None:
    """The path's arc length (m) when the scenario gives a speed (``reference.speed``), else
    None: a run by speed lasts ``length / speed`` and crosses the knots by arc length."""
    if scenario.reference.speed is None:
        return None
    from pathfollow.geometry.arclength import ArcLength

    return ArcLength(path).length


def _check_timing(scenario: Scenario, t_end: float) -> None:
    sim, cs = scenario.simulation, scenario.controller
    where = "simulation.t_end" if sim.t_end is not None else _rate_key(scenario)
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
        n_samples = t_end / cs.sample_time
        if n_samples > sim.max_samples:
            raise InputError(
                "controller.sample_time",
                f"= {cs.sample_time:g} s over t_end = {t_end:g} s makes {n_samples:.3g} "
                f"controller samples, more than simulation.max_samples = "
                f"{sim.max_samples:.3g} (days of work at ~50 us a sample); use a longer "
                "sample time, a shorter run, or raise simulation.max_samples deliberately",
            )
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


def sample_time_bound(lam_min: float, kd: Any) -> float:
    """``2 lambda_min(Q*) / max(K_d)`` (s): the sample time below which the digital
    controller's velocity loop is stable (docs/method.md), as :attr:`Setup.ts_bound`.

    Parameters
    ----------
    lam_min : float
        Smallest eigenvalue of ``Q*`` at the state of interest (kg m^2).
    kd : float or array_like, shape (n_z,)
        The velocity gains ``K_d``.
    """
    return 2.0 * float(lam_min) / float(np.max(np.asarray(kd)))


def _redundancy(scenario: Scenario, model: MobileManipulator) -> Redundancy | None:
    """``controller.weights`` and ``controller.nullspace`` as a :class:`Redundancy`, or None
    (neither given: the paper's minimum-norm law)."""
    cs = scenario.controller
    ns = cs.nullspace
    if cs.weights is None and ns is None:
        return None
    n_m = int(model.n_m)
    weights = np.ones(model.n_z) if cs.weights is None else np.asarray(cs.weights, float)
    if weights.size != model.n_z:
        raise InputError(
            "controller.weights",
            f"needs {model.n_z} values (one per velocity in z: {', '.join(model.labels.z)}), "
            f"got {weights.size}",
        )
    posture, posture_w = np.zeros(n_m), np.zeros(n_m)
    limits = 0.0
    manip = 0.0
    gain = 0.0
    if ns is not None:
        gain, limits, manip = ns.gain, ns.joint_limits, ns.manipulability
        if ns.posture is not None:
            posture = np.asarray(ns.posture, float)
            if posture.size != n_m:
                arm = ", ".join(model.labels.q[model.n_p :])
                raise InputError(
                    "controller.nullspace.posture",
                    f"needs {n_m} values (one per arm joint: {arm}), got {posture.size}",
                )
            posture_w = np.ones(n_m)
        if ns.posture_weights is not None:
            posture_w = np.asarray(ns.posture_weights, float)
            if posture_w.size != n_m:
                raise InputError(
                    "controller.nullspace.posture_weights",
                    f"needs {n_m} values (one per arm joint), got {posture_w.size}",
                )
            if ns.posture is None:
                raise InputError(
                    "controller.nullspace.posture_weights", "needs controller.nullspace.posture"
                )
    bounds = model.position_limits or [(-np.inf, np.inf)] * n_m
    lower = np.array([lo for lo, _ in bounds], float)
    upper = np.array([hi for _, hi in bounds], float)
    limited = (np.isfinite(lower) & np.isfinite(upper)).astype(float)
    if limits > 0 and not limited.any():
        raise InputError(
            "controller.nullspace.joint_limits",
            f"model {scenario.robot.model!r} has no joint position limits (a URDF robot's come "
            "from its URDF)",
        )
    return Redundancy(
        weights=jnp.asarray(weights),
        gain=jnp.asarray(float(gain)),
        posture=jnp.asarray(posture),
        posture_weights=jnp.asarray(posture_w),
        joint_limits=jnp.asarray(float(limits)),
        lower=jnp.asarray(np.where(limited > 0, lower, 0.0)),
        upper=jnp.asarray(np.where(limited > 0, upper, 1.0)),
        limited=jnp.asarray(limited),
        manipulability=jnp.asarray(float(manip)),
    )


def _governor(scenario: Scenario, path: BSplinePath, limits) -> SpeedGovernor | None:
    spec, cs = scenario.controller.governor, scenario.controller
    if spec is None:
        return None
    if cs.sample_time > 0 and cs.zdot_ref != "exact":
        raise InputError(
            "controller.governor",
            "predicts the torque it is about to demand from the exact zdot_ref: set "
            'controller.zdot_ref = "exact" (the digital controller then carries the speed '
            "factor from sample to sample)",
        )
    # The governor moves the knot crossings in time, so the continuous loop cannot be cut
    # there: the frame's rates (hence z_ref) must be continuous across every knot. The
    # digital loop samples across them as it does ungoverned.
    need = 3 if scenario.path.frame == "frenet" else 2
    params, mult = path.interior_knots
    continuity = path.degree - np.asarray(mult)
    if cs.sample_time == 0 and continuity.size and continuity.min() < need:
        u = float(np.asarray(params)[int(np.argmin(continuity))])
        raise InputError(
            "controller.governor",
            f"needs a path whose frame rates are continuous at the knots (C{need} for the "
            f"{scenario.path.frame} frame); this one is C{int(continuity.min())} at u = {u:g}. "
            "Use a higher degree or simple knots"
            + (', or frame = "bishop"' if scenario.path.frame == "frenet" else ""),
        )
    return SpeedGovernor(
        jnp.asarray(limits), jnp.asarray(spec.margin), jnp.asarray(spec.recover),
        jnp.asarray(spec.brake),
    )  # fmt: skip


def _disturbances(scenario: Scenario, model, t_end: float) -> Disturbances:
    ds, digital = scenario.disturbances, scenario.controller.sample_time > 0
    for i, f in enumerate(ds.force):
        if len(f.value) != model.n_q:
            raise InputError(
                f"disturbances.force[{i}].value",
                f"needs {model.n_q} values (a generalized force per coordinate of q: N for "
                f"x, y and prismatic joints, N m for angles), got {len(f.value)}",
            )
    schedule = ForceSchedule(
        np.array([f.value for f in ds.force], dtype=float).reshape(-1, model.n_q),
        np.array([f.start for f in ds.force], dtype=float),
        np.array([t_end if f.duration is None else f.start + f.duration for f in ds.force]),
    )
    sigma_q = _vector(ds.noise_q, model.n_q, "disturbances.noise_q")
    sigma_z = _vector(ds.noise_z, model.n_z, "disturbances.noise_z")
    noisy = bool(np.any(sigma_q > 0) or np.any(sigma_z > 0))
    if noisy and not digital:
        field = "disturbances.noise_q" if np.any(sigma_q > 0) else "disturbances.noise_z"
        raise InputError(
            field,
            "measurement noise is drawn per controller sample: it needs a digital controller "
            "(controller.sample_time > 0)",
        )
    if ds.delay_samples and not digital:
        raise InputError(
            "disturbances.delay_samples",
            "a computation delay counts controller samples: it needs a digital controller "
            "(controller.sample_time > 0)",
        )
    noise = SensorNoise.make(sigma_q, sigma_z, ds.seed) if noisy else None
    return Disturbances(schedule, noise)
