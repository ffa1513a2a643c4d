"""Scenario validation errors in the project's wording: one field name and one message.

pydantic reports an error at a location (``("path", "control_points", 0, 2)``, with
branch tags inside unions) and in its own words; :func:`describe_error` gives the field
as the user wrote it (:func:`field_name`: ``path.control_points[0][2]``) and a message
that says the value and what would be valid, the nearest key for an unknown one.
"""

from __future__ import annotations

import difflib
import json
import re
from typing import Any

from pydantic import BaseModel

from pathfollow.scenario_spec import OWN_ERROR, Scenario, show_value

#: What a missing required table or key should hold.
_HINTS: dict[str, str] = {
    "path": "a [path] table with control_points = [[x, y, z], ...] or waypoints",
    "path.control_points": "a list of points, each [x, y] or [x, y, z]",
}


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


def _real_loc(data: Any, loc: tuple[Any, ...], missing: bool) -> list[str | int]:
    """The parts of pydantic's ``loc`` that exist in the input (drops union branch tags).

    pydantic puts names such as ``"constrained-float"`` or ``"list[float]"`` into the
    location of errors inside unions; walking the input tells them apart from real keys,
    whatever characters a user's key contains.
    """
    parts: list[str | int] = []
    current = data
    for i, part in enumerate(loc):
        in_dict = isinstance(current, dict) and part in current
        in_list = (
            isinstance(current, list | tuple)
            and isinstance(part, int)
            and -len(current) <= part < len(current)
        )
        if in_dict or in_list:
            current = current[part]
        elif not (missing and i == len(loc) - 1):  # the missing key itself is kept
            continue
        parts.append(part)
    return parts


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def field_name(parts: list[str | int] | tuple[str | int, ...]) -> str:
    """Dotted field name with list positions in brackets: ``path.control_points[0][2]``.

    Keys that are not bare TOML keys (empty, spaces, dots, other characters) are quoted as
    TOML would: ``robot.params."wheel radius"``.
    """
    text = ""
    for part in parts:
        if isinstance(part, int):
            text += f"[{part}]"
            continue
        key = part if _BARE_KEY.match(part) else json.dumps(part, ensure_ascii=False)
        text += f".{key}" if text else key
    return text


def _expected_choices(err: dict[str, Any]) -> list[str]:
    return re.findall(r"'([^']*)'", str(err.get("ctx", {}).get("expected", "")))


def describe_error(err: dict[str, Any], data: Any) -> tuple[str, str]:
    """``(field, message)`` for one pydantic error, in the project's wording."""
    kind = err["type"]
    parts = _real_loc(data, tuple(err["loc"]), missing=kind == "missing")
    field = field_name(parts)
    value = err.get("input")
    got = f", got {show_value(value)}"
    ctx = err.get("ctx", {}) or {}
    if kind == OWN_ERROR:
        return field, str(ctx.get("message", err["msg"]))
    if kind == "extra_forbidden":
        parent = _model_at(Scenario, tuple(p for p in parts[:-1] if isinstance(p, str)))
        valid = list(parent.model_fields) if parent is not None else []
        near = difflib.get_close_matches(str(parts[-1]), valid, n=1)
        hint = f"; did you mean '{near[0]}'?" if near else f"; valid keys: {', '.join(valid)}"
        return field, f"unknown key{hint}"
    if kind == "missing":
        hint = _HINTS.get(field)
        return field, "is required" + (f": {hint}" if hint else "")
    if kind == "literal_error":
        choices = _expected_choices(err)
        near = difflib.get_close_matches(str(value), choices, n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        return field, f"must be one of {', '.join(map(repr, choices))}{got}{hint}"
    simple = {
        "finite_number": "must be a finite number (no nan or inf)",
        "float_type": "must be a number",
        "float_parsing": "must be a number",
        "int_type": "must be an integer (like 3, without a decimal point)",
        "int_parsing": "must be an integer",
        "int_from_float": "must be an integer (like 3, without a decimal point)",
        "string_type": "must be a string (in quotes)",
        "list_type": "must be a list [ ... ]",
        "tuple_type": "must be a list [ ... ]",
        "dict_type": "must be a table",
        "model_type": "must be a table",
        "model_attributes_type": "must be a table",
    }
    if kind in simple:
        return field, simple[kind] + got
    bounds = {
        "greater_than": (">", "gt"),
        "greater_than_equal": (">=", "ge"),
        "less_than": ("<", "lt"),
        "less_than_equal": ("<=", "le"),
    }
    if kind in bounds:
        op, key = bounds[kind]
        limit = ctx.get(key)
        shown_limit = f"{limit:g}" if isinstance(limit, int | float) else str(limit)
        return field, f"must be {op} {shown_limit}{got}"
    msg = str(err["msg"])
    msg = msg.removeprefix("Value error, ")
    return field, f"{msg[:1].lower() + msg[1:]}{got}"
