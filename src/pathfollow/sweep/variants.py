"""A loaded sweep (:class:`Sweep`) and its variants: :class:`Variant`, one run, and
:class:`Variants`, all of them built on demand from their position in the expansion."""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pathfollow.scenario import Scenario
from pathfollow.sweep.mappings import _plain, set_dotted
from pathfollow.sweep.spec import SweepSpec


@dataclass(frozen=True)
class Variant:
    """One run of a sweep.

    Attributes
    ----------
    id : str
        A stable hash of the variant's validated scenario (name aside): the same values
        give the same id in every process and session (``--resume`` keys on it).
    index : int
        Position in the expansion (grid order, then the random rows).
    values : dict
        The swept values, by dotted key, as given to the scenario.
    mapping : dict
        The whole scenario as a mapping (``scenario_from_mapping`` accepts it).
    """

    id: str
    index: int
    values: dict[str, Any]
    mapping: dict[str, Any]


class Variants(Sequence[Variant]):
    """The unique variants of a sweep, built on demand from their position.

    Holds the axes' values and two arrays (each variant's position in the expansion and
    its id as a 64-bit integer); a :class:`Variant` and its scenario mapping are made when
    asked for, so a large sweep costs 16 bytes a variant until it runs.
    """

    def __init__(
        self,
        keys: tuple[str, ...],
        grid: dict[str, list[Any]],
        random: dict[str, list[Any]],
        rows: int,
        base_data: dict[str, Any],
        name: str,
        positions: np.ndarray,
        ids: np.ndarray,
    ) -> None:
        self._keys = keys
        self._grid = grid
        self._random = random
        self._rows = rows
        self._base = base_data
        self._name = name
        self._positions = positions
        self._ids = ids
        # Mixed-radix strides of the grid (the last axis varies fastest, as product()).
        lengths = [len(v) for v in grid.values()]
        self._strides = [math.prod(lengths[i + 1 :]) for i in range(len(lengths))]

    def __len__(self) -> int:
        return len(self._positions)

    def __iter__(self) -> Iterator[Variant]:
        return (self[i] for i in range(len(self)))

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        i = range(len(self))[i]  # negative indices; IndexError past the end
        values = self.values_at(i)
        vid = self.id_at(i)
        return Variant(vid, int(self._positions[i]), values, self.mapping_of(values, vid))

    @property
    def ids(self) -> np.ndarray:
        """Each variant's id as an unsigned 64-bit integer (``f"{x:016x}"`` is the id)."""
        return self._ids

    def id_at(self, i: int) -> str:
        """The id of variant ``i``."""
        return f"{int(self._ids[i]):016x}"

    def values_at(self, i: int) -> dict[str, Any]:
        """The swept values of variant ``i``, by dotted key in file order."""
        position = int(self._positions[i])
        point, row = divmod(position, self._rows)
        values: dict[str, Any] = {}
        for (key, axis), stride in zip(self._grid.items(), self._strides, strict=True):
            values[key] = axis[(point // stride) % len(axis)]
        values |= {key: samples[row] for key, samples in self._random.items()}
        return {key: copy.deepcopy(values[key]) for key in self._keys}

    def mapping_of(self, values: dict[str, Any], vid: str) -> dict[str, Any]:
        """The whole scenario mapping of a variant with these values and id."""
        mapping = copy.deepcopy(self._base)
        for key, value in values.items():
            set_dotted(mapping, key, value, f"axes.{key}")
        mapping["name"] = f"{self._name}-{vid}"
        return mapping

    def axis_values(self, key: str) -> list[Any]:
        """Every value of one axis (its column's values, duplicates of variants aside)."""
        return self._grid[key] if key in self._grid else self._random[key]


@dataclass(frozen=True)
class Sweep:
    """A loaded sweep: its definition, its base scenario and its variants.

    Attributes
    ----------
    spec : SweepSpec
    source : str
        The file or built-in name it came from.
    base : Scenario
        The base scenario with the overrides applied.
    variants : Variants
        Unique variants (a duplicate of an earlier one is dropped: same id), built on
        demand.
    duplicates : int
        How many expanded rows were dropped as duplicates.
    """

    spec: SweepSpec
    source: str
    base: Scenario
    variants: Variants
    duplicates: int = 0

    @property
    def axes(self) -> tuple[str, ...]:
        """The swept keys, in file order."""
        return tuple(self.spec.axes)

    def definition(self) -> dict[str, Any]:
        """The sweep as a plain mapping (for ``sweep.json``)."""
        return {"source": self.source, **self.spec.model_dump(exclude_none=True)}

    def fingerprint(self) -> dict[str, Any]:
        """What fixes the variants: the validated base (overrides applied, name aside) and
        the axes; ``--resume`` compares it with the folder's (``sweep.json``)."""
        base = _plain(self.base.model_dump(exclude={"name", "description"}))
        axes = {k: a.model_dump(exclude_none=True) for k, a in self.spec.axes.items()}
        return {"base": base, "axes": _plain(axes)}
