"""A sweep's batches, planned by the client: variants grouped by a cheap signature of
their compiled structure (:func:`structure_signature`), cut into chunks, and each chunk
made into one Dask task (:class:`BatchTask`) when it is submitted."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pathfollow.errors import InputError
from pathfollow.sweep.mappings import _canonical
from pathfollow.sweep.variants import Variant

#: Scenario keys whose values are arrays of the prepared set-up (traced, not static):
#: variants differing only there can share one compiled, vmapped program. Any other
#: difference (sample time, t_end, path, solver settings) starts another batch.
VALUE_KEYS: tuple[str, ...] = (
    "controller.Kk",
    "controller.Kd",
    "reference.offset",
    "robot.q0",
    "robot.z0",
    "plant.payload.mass",
)
#: Prefixes of value keys (every plant parameter is traced: see runner.assembly._plant).
VALUE_PREFIXES: tuple[str, ...] = ("plant.params.",)


def _is_value_key(key: str) -> bool:
    return key in VALUE_KEYS or key.startswith(VALUE_PREFIXES)


def _shape_of(value: Any) -> Any:
    """What of a value fixes the program: a scalar or a list and its length."""
    if isinstance(value, list | tuple):
        return ["list", len(value)]
    return "scalar" if isinstance(value, int | float) and not isinstance(value, bool) else value


def structure_signature(variant: Variant) -> str:
    """The client's guess of a variant's compiled structure: its swept values that are
    arrays of the set-up replaced by their shape, every other swept value kept."""
    return _signature(variant.values)


def _signature(values: dict[str, Any]) -> str:
    parts = {k: _shape_of(v) if _is_value_key(k) else v for k, v in values.items()}
    return hashlib.sha256(_canonical(parts).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class BatchTask:
    """One Dask task: variants of one (expected) structure.

    Attributes
    ----------
    id : str
        Hash of its variants' ids (names its row file).
    variants : tuple of dict
        ``id``, ``index``, ``values``, ``mapping`` of each variant.
    inputs : tuple of str
        The robot's input names (the peak-control columns).
    save_trajectories : bool
        Also return each variant's trajectory as compressed ``.npz`` bytes.
    """

    id: str
    variants: tuple[dict[str, Any], ...]
    inputs: tuple[str, ...]
    save_trajectories: bool = False


def plan_groups(variants: Sequence[Variant], chunk: int) -> list[tuple[str, list[int]]]:
    """Group variants by :func:`structure_signature`, then cut each group into chunks.

    Groups keep the expansion's order; chunks hold ``chunk`` variants except each group's
    last one. Nothing but ids and positions is built (a batch's scenarios are made by
    :func:`make_task` when it is submitted).

    Returns
    -------
    list of (str, list of int)
        Each batch's id (hash of its variants' ids: names its row file) and the
        positions of its variants in ``variants``.
    """
    if chunk < 1:
        raise InputError("--chunk", f"must be >= 1, got {chunk}")
    groups: dict[str, list[int]] = {}
    values_at = getattr(variants, "values_at", None)
    id_at = getattr(variants, "id_at", None)
    for i in range(len(variants)):
        values = values_at(i) if values_at else variants[i].values
        groups.setdefault(_signature(values), []).append(i)
    plan = []
    for members in groups.values():
        for start in range(0, len(members), chunk):
            part = members[start : start + chunk]
            ids = "".join(id_at(i) if id_at else variants[i].id for i in part)
            plan.append((hashlib.sha256(ids.encode()).hexdigest()[:16], part))
    return plan


def make_task(
    ident: str,
    variants: Sequence[Variant],
    positions: Sequence[int],
    inputs: Sequence[str],
    save: bool = False,
) -> BatchTask:
    """The Dask task of one planned batch (:func:`plan_groups`): its variants built whole."""
    payload = tuple(
        {"id": v.id, "index": v.index, "values": v.values, "mapping": v.mapping}
        for v in (variants[i] for i in positions)
    )
    return BatchTask(ident, payload, tuple(inputs), save)


def plan_batches(
    variants: Sequence[Variant], chunk: int, inputs: Sequence[str], save: bool = False
) -> list[BatchTask]:
    """Every batch of :func:`plan_groups` as a task (small sweeps and tests; a run makes
    each task when it submits it)."""
    return [
        make_task(ident, variants, part, inputs, save)
        for ident, part in plan_groups(variants, chunk)
    ]


class _Subset(Sequence[Variant]):
    """The variants still to run: positions into a sweep's
    :class:`~pathfollow.sweep.variants.Variants` (all when ``positions`` is None), built on
    demand like them."""

    def __init__(self, variants: Any, positions: np.ndarray | None) -> None:
        self._all = variants
        self._at = positions

    def __len__(self) -> int:
        return len(self._all) if self._at is None else len(self._at)

    def _i(self, i: int) -> int:
        return i if self._at is None else int(self._at[i])

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return self._all[self._i(i)]

    def values_at(self, i: int) -> dict[str, Any]:
        return self._all.values_at(self._i(i))

    def id_at(self, i: int) -> str:
        return self._all.id_at(self._i(i))


__all__ = [
    "VALUE_KEYS",
    "VALUE_PREFIXES",
    "BatchTask",
    "make_task",
    "plan_batches",
    "plan_groups",
    "structure_signature",
]
