"""The schema of a sweep file (pydantic): :class:`SweepSpec` and its :class:`Axis`
entries, their bounds, and a validation error as one :class:`~pathfollow.errors.InputError`
naming the key at fault."""

from __future__ import annotations

import difflib
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, model_validator

from pathfollow.errors import InputError

#: More variants than this is a mistyped ``n`` or grid, not a sweep this tool can run
#: (docs/sweeps.md: expanding 10^6 takes seconds and tens of MB; running them, days).
MAX_VARIANTS = 1_000_000
#: Keys a sweep cannot vary: the name is the variant's (``<sweep>-<variant id>``).
FIXED_KEYS = ("name", "description")

Number = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Value = Number | list[Number] | str | bool
Count = Annotated[int, Strict(), Field(ge=1, le=MAX_VARIANTS)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Axis(_Strict):
    """One entry of ``[axes]``: a grid or random samples of one scenario key.

    Exactly one of ``values``, ``linspace``, ``logspace`` or ``distribution``. A grid's
    ``linspace``/``logspace`` is ``[a, b, n]`` (``a`` and ``b`` may be equal-length lists
    for a vector key such as ``reference.offset``; ``logspace`` spaces ``n`` values
    geometrically between ``a > 0`` and ``b > 0``). Random samples: ``"uniform"`` and
    ``"loguniform"`` between ``low`` and ``high`` (both > 0 for loguniform), ``"normal"``
    with ``mean`` and ``std``; ``n`` samples, from ``seed``.
    """

    values: list[Value] | None = None
    linspace: list[Number | list[Number]] | None = None
    logspace: list[Number | list[Number]] | None = None
    distribution: Literal["uniform", "normal", "loguniform"] | None = None
    low: Number | list[Number] | None = None
    high: Number | list[Number] | None = None
    mean: Number | list[Number] | None = None
    std: Number | list[Number] | None = None
    n: Count | None = None
    seed: Annotated[int, Strict(), Field(ge=0)] = 0

    @model_validator(mode="after")
    def _one_kind(self) -> Axis:
        kinds = [k for k in ("values", "linspace", "logspace", "distribution") if getattr(self, k)]
        if len(kinds) != 1:
            raise ValueError(
                "give exactly one of values, linspace = [a, b, n], logspace = [a, b, n] or "
                f"distribution; got {', '.join(kinds) or 'none'}"
            )
        return self

    @property
    def random(self) -> bool:
        """True for random samples (sampled jointly with the other random axes)."""
        return self.distribution is not None


class SweepSpec(_Strict):
    """A whole sweep file (docs: ``pathfollow sweep``)."""

    name: str = "sweep"
    description: str = ""
    base: str
    overrides: dict[str, Any] = Field(default_factory=dict)
    axes: dict[str, Axis]
    chunk: Annotated[int, Strict(), Field(ge=1, le=4096)] = 16


def _describe(exc: ValidationError) -> InputError:
    errors = exc.errors()
    # A misspelt key also makes its table "missing": name the misspelling, which says more.
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = [str(p) for p in err["loc"] if not str(p).startswith(("function-", "constrained"))]
    # pydantic tags union branches in the location (e.g. "list[...]"): keep real keys only.
    loc = [p for p in loc if "[" not in p]
    field = ".".join(loc) or "sweep"
    if err["type"] == "extra_forbidden":
        model = Axis if len(loc) > 2 and loc[0] == "axes" else SweepSpec
        near = difflib.get_close_matches(loc[-1], list(model.model_fields), n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        return InputError(field, f"unknown key{hint}")
    if err["type"] == "missing":
        return InputError(field, "is required")
    msg = str(err["msg"]).removeprefix("Value error, ")
    return InputError(field, f"{msg}, got {err.get('input')!r:.80}")
