"""Sweep files (TOML): a base scenario, overrides, and the axes that vary.

A sweep names a base scenario (a built-in name or a scenario file beside the sweep file),
optional ``[overrides]`` applied to every variant, and ``[axes]``: any scenario key by its
dotted name, each either a grid (``values`` or ``linspace``/``logspace``) or random
samples (``distribution``). The variants are the full product of the grid axes, times the
rows of the random axes (sampled jointly: every random axis has the same ``n``, row ``i``
takes sample ``i`` of each). Every variant is a whole scenario mapping; a bad value is an
:class:`~pathfollow.errors.InputError` naming ``axes.<key>``.

Expansion is arithmetic, not a loop over scenarios: the count is the product of the axes'
lengths (checked against :data:`MAX_VARIANTS` before anything is built), each axis value
is validated once in the context of the others' first values
(:func:`pathfollow.scenario.scenario_from_mapping`), and a variant's id is the SHA-256 of
the validated scenario's canonical JSON assembled from pieces
(:mod:`pathfollow.sweep.variant_ids`), the same digest a whole validation would give.
Variants are built on demand (:class:`~pathfollow.sweep.variants.Variants`); a sweep of
10^6 variants keeps two integer arrays, not 10^6 mappings.

This module loads a sweep (:func:`load_sweep`, :func:`sweep_from_mapping`); the file's
schema is :mod:`pathfollow.sweep.spec`, the axes' values :mod:`pathfollow.sweep.axes`.
"""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from pathfollow.errors import InputError, not_found_error
from pathfollow.scenario import builtin_names, load_scenario, scenario_from_mapping
from pathfollow.sweep.axes import _count, axis_values
from pathfollow.sweep.mappings import _plain, set_dotted
from pathfollow.sweep.spec import FIXED_KEYS, SweepSpec, _describe
from pathfollow.sweep.variant_ids import _ids
from pathfollow.sweep.variants import Sweep, Variants


def builtin_sweeps() -> list[str]:
    """Names of the sweeps shipped with pathfollow (``pathfollow/sweeps/*.toml``)."""
    folder = resources.files("pathfollow") / "sweeps"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _read_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("sweep", f"'{source}' is not valid TOML: {exc}") from None


def _base_mapping(spec: SweepSpec, folder: Path | None) -> tuple[dict[str, Any], str]:
    """The base scenario as a mapping, and its name as written in ``sweep.json``."""
    name = spec.base
    if name not in builtin_names():
        path = Path(name).expanduser()
        if not path.is_absolute() and folder is not None:
            path = folder / path
        if not path.exists():
            raise not_found_error(
                "base", "scenario", name, builtin_names(), relative_to="the sweep file's folder"
            )
        name = str(path)
    try:
        base = load_scenario(name)
    except InputError as exc:
        raise InputError(f"base ({exc.field})", exc.message) from None
    # The full dump (defaults included): every variant is then a complete scenario.
    return _plain(base.model_dump()), name


def _apply_overrides(data: dict[str, Any], overrides: dict[str, Any], prefix: str) -> None:
    """Merge ``[overrides]``: nested tables merge key by key, dotted keys set one value."""
    for key, value in overrides.items():
        field = f"{prefix}.{key}"
        if isinstance(value, dict) and isinstance(data.get(key), dict | None) and "." not in key:
            if data.get(key) is None:
                data[key] = {}
            _apply_overrides(data[key], value, field)
        else:
            set_dotted(data, key, value, field)


def load_sweep(name_or_path: str | Path) -> Sweep:
    """A built-in sweep by name or a sweep file, expanded and validated.

    Raises
    ------
    InputError
        Unknown name or missing file, invalid TOML, an unknown or malformed key (named),
        too many variants, or a variant the scenario schema refuses (``axes.<key>``).
    """
    text_name = str(name_or_path)
    folder: Path | None = None
    if text_name in builtin_sweeps():
        text = (resources.files("pathfollow") / "sweeps" / f"{text_name}.toml").read_text("utf-8")
    else:
        path = Path(text_name)
        if not path.is_file():
            raise not_found_error("sweep", "sweep", text_name, builtin_sweeps())
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError("sweep", f"cannot read '{text_name}': {exc}") from None
        folder = path.parent
    data = _read_toml(text, text_name)
    if folder is not None:
        data.setdefault("name", Path(text_name).stem)
    return sweep_from_mapping(data, text_name, folder)


def sweep_from_mapping(
    data: dict[str, Any], source: str = "sweep", folder: Path | None = None
) -> Sweep:
    """Validate a sweep mapping (a parsed sweep file) and expand its variants.

    The count is checked (:data:`~pathfollow.sweep.spec.MAX_VARIANTS`) before any value
    is built; each axis value is validated once, and every variant whole when there are at
    most :data:`~pathfollow.sweep.variant_ids.FULL_CHECK`; variants are built on demand
    (:class:`~pathfollow.sweep.variants.Variants`).

    Parameters
    ----------
    data
        The sweep file's contents.
    source
        Shown in messages and ``sweep.json``.
    folder
        Where a relative ``base`` file is looked up (the sweep file's folder).

    Raises
    ------
    InputError
        As :func:`load_sweep`.
    """
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise _describe(exc) from None
    if not spec.axes:
        raise InputError("axes", "needs at least one axis (a dotted scenario key)")
    for key in spec.axes:
        if key.split(".")[0] in FIXED_KEYS:
            raise InputError(f"axes.{key}", "the variant's name is the sweep's; it cannot vary")
    total, rows = _count(spec)
    base_data, _ = _base_mapping(spec, folder)
    _apply_overrides(base_data, spec.overrides, "overrides")
    base_data["name"] = spec.name
    try:
        base = scenario_from_mapping(copy.deepcopy(base_data), "sweep base")
    except InputError as exc:
        raise InputError(f"overrides ({exc.field})", exc.message) from None
    grid: dict[str, list[Any]] = {}
    random: dict[str, list[Any]] = {}
    for key, axis in spec.axes.items():
        (random if axis.random else grid)[key] = axis_values(key, axis)
    keys = tuple(spec.axes)
    ids = _ids(keys, grid, random, rows, base_data)
    # The first of each id, in expansion order: a duplicate of an earlier variant is dropped.
    _, first = np.unique(ids, return_index=True)
    positions = np.sort(first)
    variants = Variants(
        keys, grid, random, rows, base_data, spec.name, positions, ids[positions].astype(np.uint64)
    )
    return Sweep(spec, source, base, variants, total - len(positions))
