"""A validated scenario written back as a scenario file (TOML), every default filled in.

:func:`dump_scenario` is the inverse of :func:`pathfollow.scenario.load_scenario` for a
:class:`~pathfollow.scenario_spec.Scenario`: loading its text gives an equal scenario. A run
folder keeps its run's scenario this way (:mod:`pathfollow.run_folder`), as a file a user
can read, diff and run again. TOML has no null: absent optional fields (``None``) are left
out, which is what they default to.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pathfollow.scenario import Scenario

__all__ = ["dump_scenario"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _string(text: str) -> str:
    # A TOML basic string. Only quotes, backslashes and control characters are escaped:
    # JSON's escapes would write non-BMP characters as surrogate pairs, which TOML rejects.
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(key: Any) -> str:
    text = str(key)
    return text if _BARE_KEY.match(text) else _string(text)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        # repr is the shortest text that reads back as the same double; TOML spells the
        # infinities as repr does ("inf", "-inf").
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        inner = ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items() if v is not None)
        return "{" + inner + "}" if inner else "{}"
    raise TypeError(f"no TOML form for {value!r}")


def _table(data: Mapping[str, Any], path: tuple[str, ...], lines: list[str]) -> None:
    """``key = value`` lines of ``data``, then each sub-table under its own header."""
    subtables = []
    for key, value in data.items():
        if value is None:
            continue
        if isinstance(value, Mapping) and value:
            subtables.append((key, value))
        else:
            lines.append(f"{_key(key)} = {_value(value)}")
    for key, value in subtables:
        sub = (*path, _key(key))
        lines += ["", "[" + ".".join(sub) + "]"]
        _table(value, sub, lines)


def dump_scenario(scenario: Scenario, header: str = "") -> str:
    """The text of a scenario file holding ``scenario``, with every field given.

    Parameters
    ----------
    scenario
        A validated scenario.
    header
        Comment lines put first (each line gets its ``# ``).

    Returns
    -------
    str
        TOML; :func:`~pathfollow.scenario.load_scenario` of it (written to a file) gives a
        scenario equal to ``scenario``, except that a relative ``robot.urdf`` is then
        read relative to that file.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    _table(scenario.model_dump(exclude_none=True), (), lines)
    return "\n".join(lines) + "\n"
