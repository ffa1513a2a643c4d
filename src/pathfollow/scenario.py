"""Scenario files (TOML): schema, validation with clear messages, built-in scenarios.

Every field has a default except the path's control points; unknown keys are errors with
the nearest valid key suggested. Any invalid value raises :class:`InputError` naming the
field (dotted, e.g. ``controller.Kd``), the value and what would be valid.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from pathfollow.errors import InputError

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class PathSpec(_Strict):
    """``[path]``: the B-spline and its frame."""

    control_points: list[list[FiniteFloat]]
    degree: int = Field(3, ge=1, le=15)
    domain: tuple[FiniteFloat, FiniteFloat] = (0.0, 1.0)
    knots: list[FiniteFloat] | None = None
    frame: Literal["frenet", "bishop", "planar"] = "frenet"
    height: FiniteFloat = 0.0
    bishop_normal: tuple[FiniteFloat, FiniteFloat, FiniteFloat] | None = None


class RobotSpec(_Strict):
    """``[robot]``: the model, its parameters and the initial state."""

    model: str = "unicycle-rpr"
    params: dict[str, FiniteFloat] = Field(default_factory=dict)
    q0: list[FiniteFloat] = Field(
        default_factory=lambda: [0.0, 0.0, math.pi / 2, math.pi / 4, 1.0, math.pi / 2]
    )
    z0: list[FiniteFloat] | None = None


class ApproachSpec(_Strict):
    """``reference.approach``: how d_d goes from d(0) to the offset."""

    kind: Literal["quintic", "exponential"] = "quintic"
    duration: PositiveFloat = 5.0


class ReferenceSpec(_Strict):
    """``[reference]``: path-parameter rate and desired position relative to the path."""

    udot: PositiveFloat = 0.5
    approach: ApproachSpec = Field(default_factory=ApproachSpec)
    offset: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (0.0, 0.0, 0.0)


class ControllerSpec(_Strict):
    """``[controller]``: gains and the way zdot_ref is obtained."""

    Kk: PositiveFloat | list[PositiveFloat] = 50.0
    Kd: PositiveFloat | list[PositiveFloat] = 500.0
    zdot_ref: Literal["exact", "backward-difference"] = "exact"
    sample_time: NonNegativeFloat = 0.0
    damping: NonNegativeFloat = 0.0

    @field_validator("Kk")
    @classmethod
    def _kk_len(cls, v: float | list[float]) -> float | list[float]:
        if isinstance(v, list) and len(v) != 3:
            raise ValueError(f"needs 1 or 3 values (one per path axis), got {len(v)}")
        return v


class SimulationSpec(_Strict):
    """``[simulation]``: integration and output settings."""

    output_rate: PositiveFloat = 1000.0
    rtol: PositiveFloat = 1e-8
    atol: PositiveFloat = 1e-10
    solver: Literal["kvaerno5", "kvaerno4", "kvaerno3", "tsit5", "dopri8"] = "kvaerno5"
    max_steps: int = Field(200_000, gt=0)
    t_end: PositiveFloat | None = None
    plant_step: PositiveFloat = 1e-4
    max_path_error: PositiveFloat = 10.0


class Scenario(_Strict):
    """A whole scenario file (design.md, "Scenario file")."""

    name: str = "scenario"
    description: str = ""
    path: PathSpec
    robot: RobotSpec = Field(default_factory=RobotSpec)
    reference: ReferenceSpec = Field(default_factory=ReferenceSpec)
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    simulation: SimulationSpec = Field(default_factory=SimulationSpec)

    def run_duration(self) -> float:
        """``t_end``: given, or the time the frame origin needs to cross the domain."""
        if self.simulation.t_end is not None:
            return float(self.simulation.t_end)
        a, b = self.path.domain if self.path.knots is None else (0.0, 0.0)
        if self.path.knots is not None:
            a, b = _knot_domain(self.path.knots, self.path.degree, len(self.path.control_points))
        return (b - a) / self.reference.udot


def _knot_domain(knots: list[float], degree: int, n_points: int) -> tuple[float, float]:
    if len(knots) != n_points + degree + 1:
        return float(knots[0]), float(knots[-1])
    return float(knots[degree]), float(knots[n_points])


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The pydantic model that owns the field at ``loc`` (for key suggestions)."""
    current: Any = model
    for part in loc:
        fields = getattr(current, "model_fields", None)
        if fields is None or part not in fields:
            return current if fields is not None else None
        ann = fields[part].annotation
        current = next(
            (
                a
                for a in getattr(ann, "__args__", (ann,))
                if isinstance(a, type) and issubclass(a, BaseModel)
            ),
            ann,
        )
    return current


def _describe(err: dict[str, Any]) -> tuple[str, str]:
    loc = tuple(p for p in err["loc"] if not isinstance(p, str) or not p.startswith("function-"))
    # Drop pydantic's union branch names ("float", "list[...]") from the location.
    loc = tuple(p for p in loc if not (isinstance(p, str) and ("[" in p or p in {"float", "int"})))
    field = ".".join(str(p) for p in loc)
    kind = err["type"]
    value = err.get("input")
    if kind == "extra_forbidden":
        parent = _model_at(Scenario, loc[:-1])
        valid = list(parent.model_fields) if parent is not None else []
        near = difflib.get_close_matches(str(loc[-1]), valid, n=1)
        hint = f"; did you mean '{near[0]}'?" if near else f"; valid keys: {', '.join(valid)}"
        return field, f"unknown key{hint}"
    if kind == "missing":
        return field, "is required"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return field, f"{msg[0].lower() + msg[1:]}, got {shown}"


def scenario_from_mapping(data: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a mapping (a parsed TOML file) into a :class:`Scenario`.

    Raises
    ------
    InputError
        Naming the first offending field, its value and what would be valid.
    """
    if not isinstance(data, dict):
        raise InputError(source, "must be a TOML table")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        field, message = _describe(exc.errors()[0])
        raise InputError(field, message) from None


def builtin_names() -> list[str]:
    """Names of the scenarios shipped with pathfollow."""
    folder = resources.files("pathfollow") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _read_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, f"is not valid TOML: {exc}") from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file.

    Raises
    ------
    InputError
        Unknown name, missing/unreadable file, invalid TOML, invalid contents.
    """
    text_name = str(name_or_path)
    if text_name in builtin_names():
        text = (resources.files("pathfollow") / "scenarios" / f"{text_name}.toml").read_text()
        return scenario_from_mapping(_read_toml(text, text_name), text_name)
    path = Path(text_name)
    if not path.exists():
        near = difflib.get_close_matches(text_name, builtin_names(), n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise InputError(
            "scenario",
            f"'{text_name}' is neither a built-in scenario ({', '.join(builtin_names())}) "
            f"nor an existing file{hint}",
        )
    if path.is_dir():
        raise InputError("scenario", f"'{text_name}' is a folder, not a TOML file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("scenario", f"cannot read '{text_name}': {exc}") from None
    data = _read_toml(text, str(path))
    data.setdefault("name", path.stem)
    return scenario_from_mapping(data, str(path))
