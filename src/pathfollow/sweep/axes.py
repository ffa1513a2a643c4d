"""The values of a sweep's axes: a grid's points (``values``, ``linspace``,
``logspace``) or a random axis's samples, each checked and named ``axes.<key>`` when
malformed; and the number of variants, counted from the definitions alone."""

from __future__ import annotations

import hashlib
import math
from typing import Any

import numpy as np

from pathfollow.errors import InputError
from pathfollow.sweep.mappings import _plain
from pathfollow.sweep.spec import MAX_VARIANTS, Axis, SweepSpec


def _vector(value: Any, field: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise InputError(field, f"must be a number or a flat list of numbers, got {value!r}")
    return arr


def _grid_count(spec: list[Any], field: str) -> int:
    """``n`` of a ``[a, b, n]`` linspace or logspace, checked (``a`` and ``b`` are not)."""
    if len(spec) != 3:
        raise InputError(field, f"needs [a, b, n], got {len(spec)} values: {spec!r}")
    n = spec[2]
    if isinstance(n, bool) or not isinstance(n, int | float) or n != int(n) or n < 1:
        raise InputError(field, f"n (the third value) must be an integer >= 1, got {n!r}")
    return int(n)


def _checked_form(key: str, axis: Axis) -> str:
    """``axes.<key>``, once the axis's form is sound: no unused parameter, ``n`` for a
    random axis, at least one value for a list.

    Raises
    ------
    InputError
        Naming the parameter at fault.
    """
    field = f"axes.{key}"
    unused = _unused_keys(axis)
    if unused:
        kind = f"distribution = {axis.distribution!r}" if axis.random else "a grid"
        raise InputError(f"{field}.{unused[0]}", f"is not used by {kind}; remove it")
    if axis.random and axis.n is None:
        raise InputError(f"{field}.n", "random samples need n (how many)")
    if not axis.random and axis.values is not None and not axis.values:
        raise InputError(f"{field}.values", "needs at least one value")
    return field


def _spaced(spec: list[Any], field: str, geometric: bool) -> list[Any]:
    n = _grid_count(spec, field)
    a, b = spec[0], spec[1]
    if n > MAX_VARIANTS:
        raise InputError(field, f"n = {n} values is more than {MAX_VARIANTS}")
    lo, hi = _vector(a, field), _vector(b, field)
    if lo.shape != hi.shape:
        raise InputError(field, f"a and b must have the same length, got {a!r} and {b!r}")
    if geometric and not (np.all(lo > 0) and np.all(hi > 0)):
        raise InputError(field, f"logspace needs a > 0 and b > 0, got {a!r} and {b!r}")
    grid = np.geomspace(lo, hi, n) if geometric else np.linspace(lo, hi, n)
    return [_plain(row) for row in grid]


def _samples(axis: Axis, key: str, field: str) -> list[Any]:
    """The ``n`` random values of a random axis (its own stream: seed and key)."""
    assert axis.n is not None
    # The key enters the stream, so two axes with one seed are not the same sequence.
    key_word = int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")
    rng = np.random.default_rng([axis.seed, key_word])
    if axis.distribution in ("uniform", "loguniform"):
        if axis.low is None or axis.high is None:
            raise InputError(field, f"distribution = {axis.distribution!r} needs low and high")
        lo, hi = _vector(axis.low, f"{field}.low"), _vector(axis.high, f"{field}.high")
        if lo.shape != hi.shape:
            raise InputError(field, "low and high must have the same length")
        if not np.all(hi > lo):
            raise InputError(f"{field}.high", f"must be > low, got {axis.high!r} <= {axis.low!r}")
        size = (axis.n, *lo.shape)
        if axis.distribution == "uniform":
            drawn = rng.uniform(lo, hi, size)
        else:
            if not np.all(lo > 0):
                raise InputError(f"{field}.low", f"loguniform needs low > 0, got {axis.low!r}")
            drawn = np.exp(rng.uniform(np.log(lo), np.log(hi), size))
    else:
        if axis.mean is None or axis.std is None:
            raise InputError(field, 'distribution = "normal" needs mean and std')
        mean, std = _vector(axis.mean, f"{field}.mean"), _vector(axis.std, f"{field}.std")
        if not np.all(std >= 0):
            raise InputError(f"{field}.std", f"must be >= 0, got {axis.std!r}")
        drawn = rng.normal(mean, std, (axis.n, *np.broadcast_shapes(mean.shape, std.shape)))
    return [_plain(row) for row in drawn]


def _unused_keys(axis: Axis) -> list[str]:
    """Parameters given that the axis's kind does not use (a likely mistake)."""
    used = {
        None: {"values", "linspace", "logspace"},
        "uniform": {"low", "high", "n", "seed"},
        "loguniform": {"low", "high", "n", "seed"},
        "normal": {"mean", "std", "n", "seed"},
    }[axis.distribution]
    given = axis.model_fields_set - {"distribution"}
    if axis.distribution is None:
        return sorted(given - {next(k for k in used if getattr(axis, k) is not None)})
    return sorted(given - used)


def axis_values(key: str, axis: Axis) -> list[Any]:
    """The values of one axis (a grid's points or a random axis's samples).

    Raises
    ------
    InputError
        ``axes.<key>``: a malformed grid or distribution, or an unused parameter.
    """
    field = _checked_form(key, axis)
    if axis.random:
        return _samples(axis, key, field)
    if axis.values is not None:
        return [_plain(v) for v in axis.values]
    spec = axis.linspace if axis.linspace is not None else axis.logspace
    assert spec is not None
    return _spaced(list(spec), field, geometric=axis.logspace is not None)


def _axis_length(key: str, axis: Axis) -> int:
    """How many values an axis has, from its definition alone (nothing is built).

    Raises
    ------
    InputError
        ``axes.<key>``: an unused parameter, a random axis without ``n``, a grid without
        values or with a malformed ``[a, b, n]``.
    """
    field = _checked_form(key, axis)
    if axis.random:
        assert axis.n is not None
        return axis.n
    if axis.values is not None:
        return len(axis.values)
    return _grid_count(
        list(axis.linspace if axis.linspace is not None else axis.logspace or []), field
    )


def _count(spec: SweepSpec) -> tuple[int, int]:
    """The number of variants (grid product times random rows) and of random rows.

    Raises
    ------
    InputError
        As :func:`_axis_length`; random axes of different ``n``; more than
        :data:`MAX_VARIANTS` variants (the message gives the count and the bound).
    """
    lengths = {key: _axis_length(key, axis) for key, axis in spec.axes.items()}
    random = {key: lengths[key] for key, axis in spec.axes.items() if axis.random}
    if len(set(random.values())) > 1:
        first = next(iter(random))
        other = next(k for k in random if random[k] != random[first])
        raise InputError(
            f"axes.{other}.n",
            f"random axes are sampled jointly and need one n: {first} has "
            f"{random[first]}, {other} {random[other]}",
        )
    rows = next(iter(random.values()), 1)
    total = math.prod(n for key, n in lengths.items() if key not in random) * rows
    if total > MAX_VARIANTS:
        sizes = " x ".join(f"{n} ({key})" for key, n in lengths.items() if key not in random)
        if random:
            sizes = f"{sizes} x {rows} random rows" if sizes else f"{rows} random rows"
        raise InputError(
            "axes",
            f"{sizes} make {total} variants, more than the bound {MAX_VARIANTS}: use fewer "
            "or coarser axes, or split the sweep",
        )
    return total, rows
