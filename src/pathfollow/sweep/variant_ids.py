"""Variant ids: 16 hex digits of the SHA-256 of a variant's validated scenario, either by
validating each variant whole or assembled from a template of the first variant's
canonical JSON (:class:`_IdTemplate`), the same digest a whole validation gives."""

from __future__ import annotations

import copy
import hashlib
import json
import math
from typing import Any

import numpy as np

from pathfollow.errors import InputError
from pathfollow.scenario import Scenario, scenario_from_mapping
from pathfollow.sweep.mappings import _canonical, _plain, set_dotted

#: Sweeps of at most this many variants have every variant validated whole at load, and
#: axes of at most this many values have every value validated; beyond, an axis is checked
#: at its first, smallest and largest values (a scenario's bounds are intervals), and a
#: variant the schema still refuses becomes a ``failed`` row when its batch runs.
FULL_CHECK = 1000


def variant_id(scenario: Scenario) -> str:
    """The stable id of a variant: 16 hex digits of SHA-256 of its scenario (name aside)."""
    data = scenario.model_dump(exclude={"name", "description"})
    return hashlib.sha256(_canonical(data).encode()).hexdigest()[:16]


def _validate(data: dict[str, Any], values: dict[str, Any]) -> Scenario:
    """``scenario_from_mapping`` with errors renamed to the axis at fault."""
    try:
        return scenario_from_mapping(data, "sweep variant")
    except InputError as exc:
        for key, value in values.items():
            if exc.field == key or exc.field.startswith((f"{key}.", f"{key}[")):
                raise InputError(
                    f"axes.{key}", f"{exc.field} {exc.message} (value {value!r:.60})"
                ) from None
        raise


def _get_dotted(data: Any, parts: list[str]) -> Any:
    for part in parts:
        if not isinstance(data, dict) or part not in data:
            raise KeyError(".".join(parts))
        data = data[part]
    return data


def _set_path(data: dict[str, Any], parts: list[str], value: Any) -> None:
    for part in parts[:-1]:
        data = data[part]
    data[parts[-1]] = value


class _Coupled(Exception):
    """A swept value changed more of the validated scenario than its own key."""


class _IdTemplate:
    """Variant ids without validating every variant: the canonical JSON of the first
    variant's validated scenario, cut where the swept keys' values go.

    ``variant_id`` hashes ``_canonical(scenario.model_dump())``. When each swept key's
    validated value lands at its own dotted place and nowhere else (checked per value,
    :meth:`check`), a variant's canonical text is the template's pieces joined with the
    canonical text of its values, and so is its SHA-256.
    """

    def __init__(self, dump: dict[str, Any], keys: tuple[str, ...]) -> None:
        self.paths = {key: key.split(".") for key in keys}
        # KeyError: the key is not a place of the validated scenario (the schema moves it).
        self.first = {key: _canonical(_get_dotted(dump, self.paths[key])) for key in keys}
        marked = copy.deepcopy(dump)
        marks = {}
        for j, key in enumerate(keys):
            mark = f"\x00pathfollow-slot-{j}\x00"
            _set_path(marked, self.paths[key], mark)
            marks[json.dumps(mark)] = key
        text = _canonical(marked)
        # The pieces between the slots, and which key fills each slot, in text order.
        found = sorted((text.index(m), m, k) for m, k in marks.items())
        self.order: list[str] = []
        self.pieces: list[str] = []
        start = 0
        for at, mark, key in found:
            self.pieces.append(text[start:at])
            self.order.append(key)
            start = at + len(mark)
        self.pieces.append(text[start:])

    def text(self, texts: dict[str, str]) -> str:
        """A variant's canonical text from its values' canonical texts."""
        parts = [self.pieces[0]]
        for key, piece in zip(self.order, self.pieces[1:], strict=True):
            parts += [texts[key], piece]
        return "".join(parts)

    def check(self, key: str, dump: dict[str, Any]) -> str:
        """The canonical text of ``key``'s validated value in ``dump`` (a variant that
        differs from the template in ``key`` alone), after checking nothing else changed.
        """
        value = _canonical(_get_dotted(dump, self.paths[key]))
        if self.text({**self.first, key: value}) != _canonical(dump):
            raise _Coupled(key)
        return value

    def digest(self, texts: dict[str, str]) -> bytes:
        """The first 8 bytes of the SHA-256 of a variant (its id) from its values' texts."""
        return hashlib.sha256(self.text(texts).encode()).digest()[:8]


def _checked_rows(values: list[Any]) -> list[int]:
    """Which values of an axis to validate: all of at most :data:`FULL_CHECK`, else the
    first and those holding a component's smallest or largest value."""
    if len(values) <= FULL_CHECK:
        return list(range(len(values)))
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return list(range(len(values)))
    arr = arr.reshape(len(values), -1)
    picked = {0, *arr.argmin(axis=0).tolist(), *arr.argmax(axis=0).tolist()}
    return sorted(int(i) for i in picked)


def _validated_texts(
    key: str,
    values: list[Any],
    first: dict[str, Any],
    base_data: dict[str, Any],
    template: _IdTemplate,
) -> list[str]:
    """The canonical text of each value of ``key`` as the validated scenario holds it.

    Raises
    ------
    InputError
        ``axes.<key>``: a value the scenario schema refuses (with the others at their
        first values).
    _Coupled
        A value changed more than its own key.
    """
    texts = [_canonical(v) for v in values]
    checked = _checked_rows(values)
    for i in checked:
        dump = _validated_dump(base_data, {**first, key: values[i]})
        texts[i] = template.check(key, dump)
    if len(checked) < len(values) and any(texts[i] != _canonical(values[i]) for i in checked):
        # The schema rewrites this axis's values (not a number passed through): then
        # every value needs its own validation to hash as a whole validation would.
        for i, value in enumerate(values):
            dump = _validated_dump(base_data, {**first, key: value})
            texts[i] = template.check(key, dump)
    return texts


def _validated_dump(base_data: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """The validated scenario (as ``variant_id`` hashes it) of the base with ``values``."""
    mapping = copy.deepcopy(base_data)
    for key, value in values.items():
        set_dotted(mapping, key, value, f"axes.{key}")
    return _plain(_validate(mapping, values).model_dump(exclude={"name", "description"}))


def _ids(
    keys: tuple[str, ...],
    grid: dict[str, list[Any]],
    random: dict[str, list[Any]],
    rows: int,
    base_data: dict[str, Any],
) -> np.ndarray:
    """Every expanded variant's id (64-bit integers, expansion order).

    Every variant is validated whole when there are at most :data:`FULL_CHECK` (or when
    swept keys change more than their own place); else the ids are assembled from
    :class:`_IdTemplate`.
    """
    all_values = {**grid, **random}
    first = {key: all_values[key][0] for key in keys}
    lengths = [len(v) for v in grid.values()]
    total = math.prod(lengths) * rows
    exact = total <= FULL_CHECK
    out = bytearray()
    if not exact:
        try:
            template = _IdTemplate(_validated_dump(base_data, first), keys)
            texts = {
                key: _validated_texts(key, all_values[key], first, base_data, template)
                for key in keys
            }
        except (KeyError, _Coupled):
            exact = True
    if exact:
        return np.frombuffer(bytes(_exact_ids(keys, grid, random, rows, base_data)), ">u8")
    grid_texts = [texts[key] for key in grid]
    random_texts = {key: texts[key] for key in random}
    strides = [math.prod(lengths[i + 1 :]) for i in range(len(lengths))]
    for position in range(total):
        point, row = divmod(position, rows)
        parts = {
            key: axis[(point // stride) % len(axis)]
            for key, axis, stride in zip(grid, grid_texts, strides, strict=True)
        }
        parts |= {key: t[row] for key, t in random_texts.items()}
        out += template.digest(parts)
    return np.frombuffer(bytes(out), ">u8")


def _exact_ids(
    keys: tuple[str, ...],
    grid: dict[str, list[Any]],
    random: dict[str, list[Any]],
    rows: int,
    base_data: dict[str, Any],
) -> bytearray:
    """Ids by validating each variant whole (:func:`variant_id`)."""
    out = bytearray()
    lengths = [len(v) for v in grid.values()]
    strides = [math.prod(lengths[i + 1 :]) for i in range(len(lengths))]
    for position in range(math.prod(lengths) * rows):
        point, row = divmod(position, rows)
        values = {
            key: axis[(point // stride) % len(axis)]
            for (key, axis), stride in zip(grid.items(), strides, strict=True)
        }
        values |= {key: samples[row] for key, samples in random.items()}
        values = {key: values[key] for key in keys}
        out += hashlib.sha256(_canonical(_validated_dump(base_data, values)).encode()).digest()[:8]
    return out
