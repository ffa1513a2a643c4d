"""Plain mappings of a sweep: values as TOML could have given them, their canonical JSON
(what variant ids hash), and setting a value by its dotted scenario key."""

from __future__ import annotations

import copy
import json
from typing import Any

import numpy as np

from pathfollow.errors import InputError


def _plain(value: Any) -> Any:
    """Tuples as lists, numpy scalars as Python numbers: a mapping TOML could have given."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def _canonical(value: Any) -> str:
    # repr-exact floats and sorted keys: the same values hash alike in every process.
    return json.dumps(_plain(value), sort_keys=True, separators=(",", ":"), allow_nan=True)


def set_dotted(data: dict[str, Any], key: str, value: Any, field: str) -> None:
    """Set ``data[a][b][c] = value`` for ``key = "a.b.c"``, creating missing tables.

    A table that is absent or ``None`` in the mapping (``plant`` when the base has no
    ``[plant]``) is created, so ``plant.payload.mass`` works on any base.

    Raises
    ------
    InputError
        ``field``: an empty part, or a part of the key that is a value, not a table.
    """
    parts = key.split(".")
    if any(not p for p in parts):
        raise InputError(field, f"{key!r} is not a dotted scenario key (like controller.Kd)")
    current = data
    for i, part in enumerate(parts[:-1]):
        nxt = current.get(part)
        if nxt is None:
            nxt = current[part] = {}
        if not isinstance(nxt, dict):
            where = ".".join(parts[: i + 1])
            raise InputError(field, f"{where} is a value, not a table: {key!r} cannot be set")
        current = nxt
    current[parts[-1]] = copy.deepcopy(value)
