"""The scenario file's schema: one pydantic model per TOML table, and its value types.

:class:`Scenario` and the tables nested in it (``[path]``, ``[robot]``, ``[reference]``,
``[controller]``, ``[simulation]``, ``[plant]``, ``[disturbances]``) check each field on
its own: types (numbers are strict: no quoted numbers, no booleans), ranges, list lengths
and controller gains. Checks across fields and the loading of files are in
:mod:`pathfollow.scenario`; turning pydantic's errors into one field's message in
:mod:`pathfollow.scenario_errors`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    ValidationInfo,
    field_validator,
)
from pydantic_core import PydanticCustomError

#: pydantic error type of the messages written here: shown as they are, without "got ...".
OWN_ERROR = "pathfollow"

FiniteFloat = Annotated[float, Strict(), Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
StrictInt = Annotated[int, Strict()]
#: An actuator's effort limit (N m or N): positive, ``inf`` for an unlimited input.
EffortLimit = Annotated[float, Strict(), Field(gt=0)]


def show_value(value: Any, limit: int = 60) -> str:
    """``repr`` of a value, shortened to ``limit`` characters for a one-line message."""
    shown = repr(value)
    return shown if len(shown) <= limit else shown[: limit - 3] + "..."


def _own_error(message: str) -> PydanticCustomError:
    # The message travels in ctx: braces in it must not be read as a template.
    return PydanticCustomError(OWN_ERROR, "{message}", {"message": message})


def _length(n: int, what: str) -> BeforeValidator:
    """Check a list's length before pydantic's tuple validation (whose message is obscure)."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != n:
            raise _own_error(f"needs {n} values {what}, got {len(value)}: {show_value(value)}")
        return value

    return BeforeValidator(check)


Domain = Annotated[tuple[FiniteFloat, FiniteFloat], _length(2, "[a, b] with a < b")]
Vector3 = Annotated[tuple[FiniteFloat, FiniteFloat, FiniteFloat], _length(3, "[x, y, z]")]


def _number_problem(value: Any, positive: bool) -> str | None:
    """What is wrong with ``value`` as a (positive) finite number, or None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"must be a number, got {show_value(value)}"
    try:
        x = float(value)
    except OverflowError:
        return f"is too large for a float, got {show_value(value)}"
    if not math.isfinite(x):
        return f"must be finite, got {show_value(value)}"
    if positive and not x > 0:
        return f"must be > 0, got {show_value(value)}"
    return None


def _gain(lengths: tuple[int, ...] | None, what: str) -> Callable[[Any], Any]:
    """A validator for "one number > 0, or one per axis" (controller gains)."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple):
            if lengths is not None and len(value) not in lengths:
                counts = " or ".join(str(n) for n in (1, *lengths))
                raise _own_error(
                    f"needs {counts} values ({what}), got {len(value)}: {show_value(value)}"
                )
            if not value:
                raise _own_error(f"needs at least one value ({what}), got []")
            for i, v in enumerate(value):
                problem = _number_problem(v, positive=True)
                if problem:
                    raise _own_error(f"value [{i}] {problem}")
            return [float(v) for v in value]
        problem = _number_problem(value, positive=True)
        if problem:
            many = f"{lengths[0]} of them" if lengths else "several"
            raise _own_error(f"{problem}; give one number > 0 or a list of {many} ({what})")
        return float(value)

    return check


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class PathSpec(_Strict):
    """``[path]``: the B-spline and its frame."""

    # None only while waypoints stand in for them: scenario_from_mapping fits those.
    control_points: list[list[FiniteFloat]] | None = None
    degree: StrictInt = Field(3, ge=1, le=15)
    domain: Domain = (0.0, 1.0)
    knots: list[FiniteFloat] | None = None
    weights: list[PositiveFloat] | None = Field(
        None,
        description=(
            "Rational B-spline (NURBS): one weight > 0 per control point, the path being "
            "sum N_i w_i P_i / sum N_i w_i. It draws exact circles and arcs: a quarter circle "
            "is degree 2 with weights [1, 1/sqrt(2), 1] on the corner's three points. Scaling "
            "all weights alike changes nothing; equal weights give the plain B-spline, bit "
            "for bit. Not set: the plain B-spline."
        ),
    )
    frame: Literal["frenet", "bishop", "planar"] = "frenet"
    height: FiniteFloat = 0.0
    bishop_normal: Vector3 | None = None
    # Paths from data (docs/paths-from-data.md): fitted into control_points and knots when
    # the scenario is loaded, then cleared, so a dumped scenario validates again as is.
    waypoints: list[list[FiniteFloat]] | None = None
    waypoints_file: str | None = None
    topic: str | None = None
    fit: Literal["interpolate", "smooth"] | None = None
    smoothing: PositiveFloat | None = None
    control_points_count: StrictInt | None = None
    parametrization: Literal["centripetal", "chord", "uniform"] | None = None
    corner_radius: PositiveFloat | None = None

    @field_validator("weights")
    @classmethod
    def _one_weight_per_point(cls, value: list[float] | None, info: Any) -> list[float] | None:
        points = info.data.get("control_points")
        if value is not None and points is not None and len(value) != len(points):
            raise _own_error(
                f"needs one weight per control point ({len(points)} values), got {len(value)}"
            )
        return value


class RobotSpec(_Strict):
    """``[robot]``: the model, its parameters and the initial state."""

    model: str = "unicycle-rpr"
    params: dict[str, FiniteFloat] = Field(default_factory=dict)
    base: dict[str, Annotated[float, Strict()]] = Field(default_factory=dict)
    urdf: str | None = None
    end_effector: str | None = None
    actuated: list[str] | None = None
    locked: dict[str, FiniteFloat] = Field(default_factory=dict)
    wheels: Annotated[list[str], _length(2, "two joint names, right then left")] | None = None
    # Actuator effort limits: one per input (inf for none), or "urdf" for the URDF's own.
    effort_limits: list[EffortLimit] | Literal["urdf"] | None = None
    # URDF robots: {joint: N^2 I_rotor} (kg m^2; kg if prismatic), checked by urdf_robot.
    armature: dict[str, Annotated[float, Strict()]] = Field(default_factory=dict)

    def parameters(self) -> dict[str, float]:
        """The table of the model's parameters: ``base`` for URDF robots, else ``params``."""
        from pathfollow.robot.registry import robot_entry

        return dict(self.base if robot_entry(self.model).params_key == "base" else self.params)

    def urdf_source(self) -> Any:
        """The :class:`~pathfollow.robot.registry.UrdfSource` of ``model = "urdf"``, else None."""
        from pathfollow.robot.registry import UrdfSource

        if self.model != "urdf":
            return None
        return UrdfSource(
            urdf=str(self.urdf),
            end_effector=str(self.end_effector),
            actuated=tuple(self.actuated) if self.actuated is not None else None,
            locked=dict(self.locked),
            wheels=(self.wheels[0], self.wheels[1]) if self.wheels else None,
        )

    q0: list[FiniteFloat] = Field(
        default_factory=lambda: [0.0, 0.0, math.pi / 2, math.pi / 4, 1.0, math.pi / 2]
    )
    z0: list[FiniteFloat] | None = None


class ApproachSpec(_Strict):
    """``reference.approach``: how d_d goes from d(0) to the offset."""

    kind: Literal["quintic", "exponential"] = "quintic"
    duration: PositiveFloat = 5.0


#: ``reference.udot`` (1/s) when neither it nor ``reference.speed`` is given.
DEFAULT_UDOT = 0.5


class ReferenceSpec(_Strict):
    """``[reference]``: path-parameter rate or speed, and desired position relative to the path."""

    # At most one of the two (neither: udot = DEFAULT_UDOT). None rather than a default
    # value, so that a dumped scenario with a speed validates again.
    udot: PositiveFloat | None = None
    speed: PositiveFloat | None = None
    # New scenarios start softly; the paper's (and their variants) set 0: the paper's step.
    udot_ramp: NonNegativeFloat = 2.0
    approach: ApproachSpec = Field(default_factory=ApproachSpec)
    offset: Vector3 = (0.0, 0.0, 0.0)

    @field_validator("speed")
    @classmethod
    def _one_of_udot_and_speed(cls, value: float | None, info: ValidationInfo) -> float | None:
        if value is not None and info.data.get("udot") is not None:
            raise _own_error(
                "and reference.udot are both given: give one, the speed in m/s along the "
                "path or udot, the path parameter's rate in 1/s"
            )
        return value

    @property
    def rate(self) -> float:
        """``udot`` (1/s), given or the default; for a reference by rate (``speed`` None)."""
        return DEFAULT_UDOT if self.udot is None else float(self.udot)

    def traverse_time(self, du: float, length: float) -> float:
        """Time for the frame origin to cross a domain of width ``du`` and arc length
        ``length`` (m), soft start included: ``du / udot`` or ``length / speed``, plus
        ``udot_ramp / 2`` (the ramp's lag)."""
        travel = du / self.rate if self.speed is None else length / self.speed
        return travel + 0.5 * self.udot_ramp


class NullspaceSpec(_Strict):
    """``controller.nullspace``: a secondary objective descended in the law's null space."""

    gain: NonNegativeFloat = 1.0
    posture: list[FiniteFloat] | None = None
    posture_weights: list[NonNegativeFloat] | None = None
    joint_limits: NonNegativeFloat = 0.0
    manipulability: NonNegativeFloat = 0.0


class GovernorSpec(_Strict):
    """``controller.governor``: the torque-aware path speed (needs ``robot.effort_limits``)."""

    margin: Annotated[float, Strict(), Field(gt=0, le=1, allow_inf_nan=False)] = 0.9
    recover: PositiveFloat = 1.0
    brake: PositiveFloat = 20.0


class SpeedProfileSpec(_Strict):
    """``controller.speed_profile``: a path speed planned before the run (TOPP-RA; needs
    ``controller.governor`` and the ``profile`` extra)."""

    margin: Annotated[float, Strict(), Field(gt=0, le=1, allow_inf_nan=False)] = 0.8
    points: Annotated[int, Strict(), Field(ge=10, le=100_000)] = 2000


class ControllerSpec(_Strict):
    """``[controller]``: gains and the way zdot_ref is obtained."""

    Kk: float | list[float] = 50.0
    Kd: float | list[float] = 500.0
    zdot_ref: Literal["exact", "backward-difference"] = "exact"
    sample_time: NonNegativeFloat = 0.0
    # Run a digital loop whose Ts is above 2 lambda_min(Q*)/k_d (refused otherwise).
    allow_unstable_sample_time: Annotated[bool, Strict()] = False
    damping: NonNegativeFloat = 0.0
    weights: list[PositiveFloat] | None = None
    nullspace: NullspaceSpec | None = None
    governor: GovernorSpec | None = None
    speed_profile: SpeedProfileSpec | None = None

    # Validated by hand before pydantic sees the union: its per-branch errors would report
    # "not a valid number" for a list with one bad entry.
    _kk = field_validator("Kk", mode="before")(_gain((3,), "one per path axis"))
    # Kd's length depends on the robot model: checked in runner.prepare.
    _kd = field_validator("Kd", mode="before")(_gain(None, "one per velocity in z"))


class PayloadSpec(_Strict):
    """``plant.payload``: a point mass the controller does not know about."""

    mass: NonNegativeFloat
    at: Literal["end_effector"] = "end_effector"


#: ``[plant]`` keys of the MuJoCo plant (``kind = "mujoco"``), with its settings' names.
MUJOCO_KEYS = (
    "timestep", "integrator", "friction", "solref", "solimp", "cone", "noslip_iterations",
    "wheel_contact", "wheel_width", "wheel_inertia", "wheel_mass", "caster_radius", "caster_x",
    "caster_y",
)  # fmt: skip


class PlantSpec(_Strict):
    """``[plant]``: the simulated robot, when it is not the controller's model.

    Absent: the plant is the controller's model (``[robot]``). Present: the plant is
    ``model`` (default ``robot.model``) with ``[robot.params]`` and then ``params`` applied,
    plus the payload; the controller keeps ``[robot]``. ``kind = "mujoco"`` simulates that
    robot in MuJoCo (wheels on a floor through contact), with the keys of
    :data:`MUJOCO_KEYS`.
    """

    kind: Literal["model", "mujoco"] = "model"
    model: str | None = None
    params: dict[str, FiniteFloat] = Field(default_factory=dict)
    payload: PayloadSpec | None = None
    timestep: PositiveFloat | None = None
    integrator: Literal["implicitfast", "RK4", "Euler", "implicit"] | None = None
    friction: (
        Annotated[list[NonNegativeFloat], _length(3, "[sliding, torsional, rolling]")] | None
    ) = None
    solref: Annotated[list[FiniteFloat], _length(2, "[time constant, damping ratio]")] | None = None
    solimp: Annotated[list[FiniteFloat], _length(5, "MuJoCo's 5 impedance numbers")] | None = None
    cone: Literal["pyramidal", "elliptic"] | None = None
    noslip_iterations: Annotated[int, Strict(), Field(ge=0, le=1000)] | None = None
    wheel_contact: Literal["point", "cylinder"] | None = None
    wheel_width: PositiveFloat | None = None
    wheel_inertia: PositiveFloat | None = None
    wheel_mass: PositiveFloat | None = None
    caster_radius: PositiveFloat | None = None
    caster_x: list[FiniteFloat] | None = None
    caster_y: list[FiniteFloat] | None = None

    def mujoco_settings(self) -> dict[str, Any]:
        """The MuJoCo keys given, as ``MujocoSettings`` arguments (tuples for lists)."""
        out = {}
        for key in MUJOCO_KEYS:
            value = getattr(self, key)
            if value is not None:
                out[key] = tuple(value) if isinstance(value, list) else value
        return out


class ForceSpec(_Strict):
    """``[[disturbances.force]]``: a generalized force on the plant over a time window."""

    value: list[FiniteFloat]
    start: NonNegativeFloat = 0.0
    duration: PositiveFloat | None = None


NonNegativeGain = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]


class DisturbancesSpec(_Strict):
    """``[disturbances]``: measurement noise, computation delay and external forces."""

    seed: StrictInt = Field(0, ge=0)
    noise_q: NonNegativeGain | list[NonNegativeGain] = 0.0
    noise_z: NonNegativeGain | list[NonNegativeGain] = 0.0
    delay_samples: StrictInt = Field(0, ge=0, le=100)
    force: list[ForceSpec] = Field(default_factory=list)


class SimulationSpec(_Strict):
    """``[simulation]``: integration and output settings."""

    output_rate: PositiveFloat = 1000.0
    rtol: Annotated[float, Strict(), Field(gt=0, lt=1, allow_inf_nan=False)] = 1e-8
    atol: PositiveFloat = 1e-10
    solver: Literal[
        "kencarp5-linear",
        "kencarp5",
        "kencarp4",
        "kencarp3",
        "kvaerno5",
        "kvaerno4",
        "kvaerno3",
        "tsit5",
        "dopri8",
    ] = "kencarp5-linear"
    # ~400 us a step: 10^7 steps per segment is already over an hour.
    max_steps: StrictInt = Field(200_000, gt=0, le=10_000_000)
    max_samples: StrictInt = Field(100_000_000, gt=0)
    velocity_error_weight: Annotated[float, Strict(), Field(gt=0, le=1, allow_inf_nan=False)] = 1e-3
    t_end: PositiveFloat | None = None
    plant_step: PositiveFloat = 1e-4
    max_path_error: PositiveFloat = 10.0


class Scenario(_Strict):
    """A whole scenario file (docs/scenarios.md)."""

    name: str = "scenario"
    description: str = ""
    path: PathSpec
    robot: RobotSpec = Field(default_factory=RobotSpec)
    reference: ReferenceSpec = Field(default_factory=ReferenceSpec)
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    simulation: SimulationSpec = Field(default_factory=SimulationSpec)
    plant: PlantSpec | None = None
    disturbances: DisturbancesSpec = Field(default_factory=DisturbancesSpec)

    def run_duration(self, length: float | None = None) -> float:
        """``t_end``: given, or the time the frame origin needs to cross the domain.

        ``length`` is the path's arc length (m), needed with ``reference.speed``
        (:func:`pathfollow.runner.prepare` measures it).
        """
        if self.simulation.t_end is not None:
            return float(self.simulation.t_end)
        return self.traverse_duration(length)

    def traverse_duration(self, length: float | None = None) -> float:
        """The time the frame origin needs to cross the domain at the reference's nominal
        rate (s), whatever ``simulation.t_end`` says: when an ungoverned run arrives.

        ``length`` is the path's arc length (m), needed with ``reference.speed``.
        """
        a, b = self.path.domain
        if self.path.knots is not None:
            a, b = _knot_domain(self.path.knots, self.path.degree, len(self.path.control_points))
        if self.reference.speed is not None and length is None:
            raise ValueError("the duration needs the path's arc length with reference.speed")
        return self.reference.traverse_time(b - a, math.nan if length is None else length)


def _knot_domain(knots: list[float], degree: int, n_points: int) -> tuple[float, float]:
    if len(knots) != n_points + degree + 1:
        return float(knots[0]), float(knots[-1])
    return float(knots[degree]), float(knots[n_points])
