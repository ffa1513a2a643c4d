"""Robot parameters: frozen, validated dataclasses with units and meanings.

A robot's parameters are numbers in a frozen dataclass that cannot change under a running
simulation. The dataclass is also a JAX pytree whose leaves are the values. As Python
floats (the default) equinox's ``filter_jit`` takes them as compile-time constants, which
XLA folds into the arithmetic (~10 % faster loops); :func:`traced` turns them into float64
scalars that compiled functions take as arguments, so that one compilation serves every
parameter set (the plants of a robustness study, a batch over masses). Each field carries
``metadata = {"unit": ..., "meaning": ..., "rule": ...}``: the rule is checked at
construction, the unit and meaning feed the CLI table.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, Self

import jax
import numpy as np

from pathfollow.errors import InputError

Rule = Literal["positive", "nonnegative", "finite"]

_RULE_TEXT: dict[str, str] = {"positive": "> 0", "nonnegative": ">= 0", "finite": "finite"}


def traced(tree: Any) -> Any:
    """``tree`` (a model, a plant) with every Python float leaf as a float64 scalar.

    Compiled functions then take the parameters as arguments instead of constants: models
    that differ only in their values share one compilation (and one persistent-cache
    entry), at the price of XLA no longer folding them into the arithmetic.
    """
    return jax.tree.map(lambda x: np.float64(x) if type(x) is float else x, tree)


def param(default: float, unit: str, meaning: str, rule: Rule) -> Any:
    """A parameter field: default value plus its unit, meaning and validity rule.

    Parameters
    ----------
    default
        Default value (SI units).
    unit
        Unit string for display, e.g. ``"kg m^2"``.
    meaning
        One-line description, with the symbol used in the documentation (docs/robots.md).
    rule
        ``"positive"`` (> 0), ``"nonnegative"`` (>= 0) or ``"finite"`` (any finite real).
    """
    return dataclasses.field(
        default=float(default), metadata={"unit": unit, "meaning": meaning, "rule": rule}
    )


def _fmt(value: object) -> str:
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return f"{value:g}"
    return f"{value!r:.60}"


@dataclass(frozen=True)
class RobotParams:
    """Base of every robot's parameter set: validation, construction from a mapping.

    Subclasses are frozen dataclasses whose fields are made with :func:`param`. Errors name
    the field as ``robot.params.<name>``.
    """

    FIELD_PREFIX = "robot.params"

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)

        # Unflattening bypasses __init__: inside a compiled function the leaves are tracers,
        # which the validation of __post_init__ could not (and need not) check again.
        def flatten(obj: RobotParams) -> tuple[tuple[Any, ...], None]:
            return tuple(getattr(obj, f.name) for f in dataclasses.fields(obj)), None

        def unflatten(_: None, leaves: tuple[Any, ...]) -> RobotParams:
            obj = object.__new__(cls)
            for f, leaf in zip(dataclasses.fields(cls), leaves, strict=True):
                object.__setattr__(obj, f.name, leaf)
            return obj

        jax.tree_util.register_pytree_node(cls, flatten, unflatten)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            name = f"{self.FIELD_PREFIX}.{f.name}"
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InputError(name, f"must be a number, got {_fmt(value)}")
            value = float(value)
            rule = f.metadata.get("rule", "finite")
            if not math.isfinite(value):
                raise InputError(name, f"must be finite, got {_fmt(value)}")
            if (rule == "positive" and not value > 0) or (rule == "nonnegative" and value < 0):
                raise InputError(name, f"must be {_RULE_TEXT[rule]}, got {_fmt(value)}")
            # ints become floats so that equal parameter sets hash equal (jit cache keys).
            object.__setattr__(self, f.name, value)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The parameter names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None) -> Self:
        """Build from a mapping (e.g. a scenario's ``[robot.params]`` table).

        Missing keys keep their defaults. An unknown key is an :class:`InputError` naming the
        nearest valid key.

        Parameters
        ----------
        mapping
            ``{name: value}``; ``None`` means all defaults.

        Raises
        ------
        InputError
            Unknown key, non-numeric or physically invalid value.
        """
        if mapping is None:
            return cls()
        if not isinstance(mapping, Mapping):
            raise InputError(
                cls.FIELD_PREFIX, f"must be a table of name = value, got {_fmt(mapping)}"
            )
        valid = cls.names()
        for key in mapping:
            if key not in valid:
                nearest = difflib.get_close_matches(str(key), valid, n=1, cutoff=0.0)
                hint = f"; did you mean '{nearest[0]}'?" if nearest else ""
                raise InputError(
                    f"{cls.FIELD_PREFIX}.{key}",
                    f"unknown parameter{hint} (valid: {', '.join(valid)})",
                )
        return cls(**dict(mapping))

    def to_dict(self) -> dict[str, float]:
        """``{name: value}`` in declaration order, as Python floats."""
        return {name: float(getattr(self, name)) for name in self.names()}

    def rows(self) -> list[tuple[str, float, str, str]]:
        """``(name, value, unit, meaning)`` per parameter, for display."""
        return [
            (f.name, float(getattr(self, f.name)), f.metadata["unit"], f.metadata["meaning"])
            for f in dataclasses.fields(self)
        ]
