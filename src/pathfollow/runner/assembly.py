"""From a validated scenario to a :class:`Setup`: path, frame, robot, plant, controller.

:func:`prepare` builds the immutable objects of a run and checks them against each
other (:mod:`pathfollow.runner.checks`); :func:`start_state` and
:func:`check_sample_time` are the parts that the batch variants
(:mod:`pathfollow.batch`) and the CLI use as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from pathfollow.control.controller import Gains, PathFollowingController
from pathfollow.control.references import Reference
from pathfollow.control.speed_profile import (
    InfeasibleProfile,
    ProfileResult,
    plan_speed_profile,
)
from pathfollow.errors import InputError
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.frames import make_framed_path
from pathfollow.persistent_jit import persistent_jit
from pathfollow.robot import MobileManipulator, end_effector
from pathfollow.robot.params import traced
from pathfollow.robot.payload import with_payload
from pathfollow.robot.reduction import reduced_mass_matrix
from pathfollow.robot.registry import build_robot, robot_entry
from pathfollow.runner.checks import (
    _check_path_domain,
    _check_timing,
    _disturbances,
    _governor,
    _redundancy,
    _vector,
    path_length,
    sample_time_bound,
)
from pathfollow.scenario import Scenario, plant_params, robot_model
from pathfollow.sim.closed_loop import Start
from pathfollow.sim.disturbances import Disturbances
from pathfollow.sim.options import (
    ContinuousOptions,
    DigitalOptions,
    SimulationOptions,
    SolverSettings,
)
from pathfollow.sim.plants import ModelPlant, Plant

#: A governed run lasts until the end of the path, for at most this many times the
#: nominal duration (unless simulation.t_end is given).
GOVERNED_HORIZON = 2.0


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a run needs, built and validated from a scenario.

    Attributes
    ----------
    scenario : Scenario
    path : BSplinePath
    controller : PathFollowingController
        With its own model of the robot (``[robot]``).
    q0, z0 : numpy.ndarray
    u0 : float
    options : ContinuousOptions or DigitalOptions
    knot_params, knot_times : numpy.ndarray
        Distinct interior knots and the times the frame origin crosses them.
    ts_bound : float
        ``2 lambda_min(Q*(q0)) / max(K_d)``: a digital controller needs ``Ts`` below it.
    plant : Plant
        The simulated robot: a :class:`~pathfollow.sim.plants.ModelPlant` of the
        controller's model unless ``[plant]`` says otherwise; with ``kind = "mujoco"`` the
        MuJoCo simulation of that robot
        (:class:`~pathfollow.sim.mujoco_plant.MujocoPlant`), whose ``plant.reduced`` is
        the reduced model against which outputs are taken.
    disturbances : Disturbances
        External forces and measurement noise (``[disturbances]``).
    profile : ProfileResult or None
        The planned speed profile (``controller.speed_profile``).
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
    plant: Plant
    disturbances: Disturbances
    profile: ProfileResult | None = None

    @property
    def start(self) -> Start:
        """``(q0, z0, u0)``."""
        return Start(self.q0, self.z0, self.u0)

    @property
    def digital(self) -> bool:
        """True for the sampled (digital) controller."""
        return isinstance(self.options, DigitalOptions)

    @property
    def hosted(self) -> bool:
        """True when the plant is stepped from the host (an engine such as MuJoCo) rather
        than integrated with the controller: it is not its own reduced model."""
        return self.plant.reduced is not self.plant


def _arc_lengths(path: BSplinePath, u: np.ndarray) -> np.ndarray:
    from pathfollow.geometry.arclength import ArcLength

    return np.atleast_1d(ArcLength(path)(np.asarray(u, dtype=float)))


def _approach_jumps(rs) -> tuple[float, ...]:
    # The quintic blend is C2 where it ends, so zdot_ref (which holds dd_d/dt^2) jumps there.
    return (float(rs.approach.duration),) if rs.approach.kind == "quintic" else ()


@persistent_jit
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


def check_sample_time(setup: Setup) -> str | None:
    """Refuse a digital run whose ``Ts`` exceeds :attr:`Setup.ts_bound` before it compiles.

    Returns
    -------
    str or None
        With ``controller.allow_unstable_sample_time``: the warning for such a run (it goes
        ahead); None when the sample time is within the bound or the loop is continuous.

    Raises
    ------
    InputError
        ``controller.sample_time`` above the bound (the message gives the bound and the
        fixes).
    """
    cs = setup.scenario.controller
    ts, bound = cs.sample_time, setup.ts_bound
    if not (ts > 0 and ts > bound):
        return None
    said = (
        f"= {ts * 1e3:.4g} ms is above the stable bound 2 lambda_min(Q*(q0))/max(K_d) = "
        f"{bound * 1e3:.3g} ms of this robot and gains, so the digital loop diverges"
    )
    if cs.allow_unstable_sample_time:
        return f"controller.sample_time {said} (allowed: controller.allow_unstable_sample_time)"
    raise InputError(
        "controller.sample_time",
        f"{said}; use Ts below {bound * 1e3:.3g} ms, a smaller controller.Kd, or rotor inertia "
        "(robot.armature) on the light joints; controller.allow_unstable_sample_time = true "
        "runs it anyway",
    )


def effort_limits(scenario: Scenario, model: MobileManipulator) -> np.ndarray | None:
    """``robot.effort_limits`` as one limit per input (``inf`` for none), or None."""
    spec = scenario.robot.effort_limits
    if spec is None:
        return None
    if spec == "urdf":
        own = model.effort_limits
        if own is None:
            raise InputError(
                "robot.effort_limits",
                f'= "urdf" takes a URDF robot\'s own limits; {scenario.robot.model!r} has none: '
                f"give a list of {model.n_z} ({', '.join(model.labels.u)})",
            )
        limits = np.asarray(own, float)
    else:
        limits = np.asarray(spec, float)
    if limits.size != model.n_z:
        raise InputError(
            "robot.effort_limits",
            f"needs {model.n_z} values (one per input: {', '.join(model.labels.u)}; inf for an "
            f"unlimited one), got {limits.size}",
        )
    return limits


def _speed_profile(scenario: Scenario, controller, q0, path: BSplinePath, limits):
    """``controller.speed_profile``: TOPP-RA's planned rate on the controller, or None."""
    spec = scenario.controller.speed_profile
    if spec is None:
        return None
    try:
        import toppra  # noqa: F401
    except ImportError:
        raise InputError(
            "controller.speed_profile", "needs toppra: pip install 'pathfollow[profile]'"
        ) from None
    try:
        return plan_speed_profile(controller, q0, path.domain, limits, spec.margin, spec.points)
    except InfeasibleProfile as exc:
        raise InputError("controller.speed_profile", f"cannot be planned: {exc}") from None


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
        ps.control_points, ps.degree, ps.domain, ps.knots, ps.height, weights=ps.weights
    )
    _check_path_domain(scenario, path)
    from pathfollow.geometry.defects import check_frame

    check_frame(path, ps.frame)
    framed = make_framed_path(path, ps.frame, ps.bishop_normal)
    model = robot_model(scenario)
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
    limits = effort_limits(scenario, model)
    # The plant's robot is built before anything compiles (start_state does).
    plant = _plant(scenario, model, limits)
    governor = _governor(scenario, path, limits)
    length = path_length(scenario, path)
    t_end = scenario.run_duration(length)
    if governor is not None and scenario.simulation.t_end is None:
        t_end *= GOVERNED_HORIZON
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
        jnp.asarray(rs.rate),
        jnp.asarray(rs.udot_ramp),
        # A speed is a leaf only when given: runs by rate keep their programs.
        None if rs.speed is None else jnp.asarray(rs.speed),
    )
    controller = PathFollowingController(
        model, framed, reference, gains, _redundancy(scenario, model), governor
    )
    planned = _speed_profile(scenario, controller, q0, path, limits)
    if planned is not None:
        controller = eqx.tree_at(
            lambda c: c.speed_profile, controller, planned.profile, is_leaf=lambda x: x is None
        )
        if scenario.simulation.t_end is None:
            # The profile may be slower than nominal: the horizon is the plan's arrival.
            t_end = max(t_end, GOVERNED_HORIZON * (planned.duration + 0.5 * rs.udot_ramp))
            _check_timing(scenario, t_end)
    knot_params, _ = path.interior_knots
    # Nominal knot crossings; a governed run's come from its trajectory. By speed the
    # frame origin advances in arc length.
    advance = knot_params - a if length is None else _arc_lengths(path, knot_params)
    knot_times = np.array([reference.time_to_advance(float(du)) for du in advance])
    disturbances = _disturbances(scenario, model, t_end)
    options = _options(scenario, t_end, () if governor is not None else knot_times)
    plant = _host_plant(scenario, plant, limits)
    if not lam > 0:
        # A singular reduced inertia (e.g. zero masses and inertias together) makes the
        # dynamic law divide by zero; say so now rather than diverge at t = 0.
        raise InputError(
            "robot.params",
            f"the reduced inertia matrix Q*(q0) is not positive definite (smallest "
            f"eigenvalue {lam:.3g}); check the masses and inertias",
        )
    ts_bound = sample_time_bound(lam, gains.Kd)
    return Setup(
        scenario,
        path,
        controller,
        q0,
        z0,
        u0,
        options,
        knot_params,
        knot_times,
        ts_bound,
        plant,
        disturbances,
        planned,
    )


def _host_plant(scenario: Scenario, plant: ModelPlant, limits: np.ndarray | None) -> Plant:
    """``[plant] kind = "mujoco"``: the MuJoCo simulation of the plant's robot, with
    ``plant`` as its reduced model; else ``plant`` itself."""
    spec = scenario.plant
    if spec is None or spec.kind != "mujoco":
        return plant
    ts = scenario.controller.sample_time
    if ts <= 0:
        raise InputError(
            "plant.kind",
            '"mujoco" is stepped once per controller sample: it needs a digital controller '
            "(controller.sample_time > 0; e.g. 1e-3 s with controller.Kd = 50)",
        )
    try:
        from pathfollow.sim.mujoco_plant import MujocoPlant
        from pathfollow.sim.mujoco_settings import MujocoSettings
    except ImportError:
        raise InputError(
            "plant.kind", "\"mujoco\" needs MuJoCo: pip install 'pathfollow[mujoco]'"
        ) from None
    settings = MujocoSettings(**spec.mujoco_settings())
    ratio = ts / settings.timestep
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise InputError(
            "plant.timestep",
            f"= {settings.timestep:g} s must divide controller.sample_time = {ts:g} s "
            "(MuJoCo takes whole steps per controller sample)",
        )
    # No robot.effort_limits: ideal actuators, as for the model plant (a URDF's own
    # efforts are reported, not enforced).
    limits = np.full(plant.model.n_z, np.inf) if limits is None else limits
    return MujocoPlant(plant.model, settings, limits=limits, reduced=plant)


def _plant(scenario: Scenario, model, limits: np.ndarray | None = None) -> ModelPlant:
    """The simulated robot: ``[plant]``, or the controller's own model; its inputs saturate
    at ``limits`` (``robot.effort_limits``) when given."""
    spec = scenario.plant
    sat = None if limits is None else jnp.asarray(limits)
    if spec is None:
        return ModelPlant(model, sat)
    name, params = plant_params(scenario.robot, spec)
    # Validated already: build from the parameters as they are.
    try:
        # The rotors belong to the robot: the same robot's plant has them too.
        rotors = scenario.robot.armature if name == scenario.robot.model else None
        true_model = build_robot(name, params, scenario.robot.urdf_source(), rotors)
    except InputError as exc:
        # The builder names its own table ([robot.base] of a URDF robot); the values that
        # failed here came from [plant.params] (those of [robot] built the controller's).
        prefix = f"robot.{robot_entry(name).params_key}."
        if not exc.field.startswith(prefix):
            raise
        raise InputError(
            "plant.params." + exc.field.removeprefix(prefix),
            exc.message + " (in [plant.params]: remove the key, or use plant.payload)",
        ) from None
    if true_model.n_q != model.n_q or true_model.n_z != model.n_z:
        raise InputError(
            "plant.model",
            f"{name!r} has {true_model.n_q} coordinates and {true_model.n_z} velocities, the "
            f"controller's model {scenario.robot.model!r} {model.n_q} and {model.n_z}",
        )
    if spec.payload is not None:
        true_model = with_payload(true_model, spec.payload.mass)
    # Plants that differ only in their values (a robustness study's) share one program.
    return ModelPlant(traced(true_model), sat)


def _options(scenario: Scenario, t_end: float, knot_times: np.ndarray) -> SimulationOptions:
    sim, cs, rs = scenario.simulation, scenario.controller, scenario.reference
    if cs.sample_time > 0:
        return DigitalOptions(
            t_end=t_end,
            sample_time=cs.sample_time,
            output_rate=sim.output_rate,
            zdot_ref=cs.zdot_ref,
            plant_step=sim.plant_step,
            delay_samples=scenario.disturbances.delay_samples,
            max_path_error=sim.max_path_error,
        )
    breaks = {*(float(t) for t in knot_times), *_approach_jumps(rs)}
    return ContinuousOptions(
        t_end=t_end,
        output_rate=sim.output_rate,
        knot_times=tuple(sorted(breaks)),
        solver=SolverSettings(
            rtol=sim.rtol,
            atol=sim.atol,
            solver=sim.solver,
            max_steps=sim.max_steps,
            max_path_error=sim.max_path_error,
            velocity_error_weight=sim.velocity_error_weight,
        ),
    )
