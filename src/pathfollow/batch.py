"""Many variants of one scenario in one compiled, vmapped run.

A variant changes arrays only (gains, the desired offset, the initial state), so every
variant shares the base set-up's structure (path, frame, robot model, solver settings)
and the whole batch is one :func:`jax.vmap` of the continuous closed loop
(:func:`pathfollow.sim.continuous.simulate_continuous_batch`). Each member keeps its own
adaptive step size; the batch runs until its slowest member finishes.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from pathfollow.errors import InputError
from pathfollow.runner.assembly import Setup, start_state
from pathfollow.runner.checks import sample_time_bound
from pathfollow.runner.execution import run_outputs
from pathfollow.runner.summaries import failure_message, run_outcome
from pathfollow.sim.closed_loop import simulate
from pathfollow.sim.continuous import simulate_continuous_batch
from pathfollow.sim.metrics import run_metrics
from pathfollow.sim.options import DigitalOptions, SimulationOptions
from pathfollow.sim.solution import RawSolution

#: What a variant may set; everything else comes from the base set-up.
VARIANT_KEYS: tuple[str, ...] = ("name", "Kk", "Kd", "offset", "q0", "z0")


@dataclass(frozen=True, eq=False)
class BatchResult:
    """One variant of a batch run.

    Attributes
    ----------
    variant : dict
        The variant as given (validated).
    setup : Setup
        The base set-up with the variant applied: ``pathfollow.runner.run_setup(setup)``
        is the same run alone.
    raw : RawSolution
        The saved states and solver statistics.
    summary : dict
        ``name``, ``completed``, ``status``, the metrics of
        :func:`pathfollow.sim.metrics.run_metrics` (``max_path_error_after_approach``,
        ...), ``solver`` statistics and, for a failed run, ``failure``. Empty when the
        batch ran with ``summaries=False``.
    """

    variant: dict[str, Any]
    setup: Setup
    raw: RawSolution
    summary: dict[str, Any]

    @property
    def completed(self) -> bool:
        """True when the variant reached the end of the run."""
        return self.raw.status == "completed"


def _finite_vector(value: Any, n: int, field: str, positive: bool = False) -> np.ndarray:
    if isinstance(value, bool | str | bytes):
        raise InputError(field, f"must be a number or a list of numbers, got {value!r}")
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise InputError(
            field, f"must be a number or a list of numbers, got {value!r:.60}"
        ) from None
    if arr.ndim != 1:
        raise InputError(field, f"must be a flat list of {n} numbers, got shape {arr.shape}")
    if arr.size == 1 and positive:
        # Gains accept one number for every axis, as in a scenario file.
        arr = np.full(n, float(arr[0]))
    if arr.size != n:
        counts = f"1 or {n}" if positive else str(n)
        raise InputError(field, f"needs {counts} values, got {arr.size}: {arr.tolist()}")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, f"must be finite, got {arr.tolist()}")
    if positive and not np.all(arr > 0):
        raise InputError(field, f"gains must be > 0, got {arr.tolist()}")
    return arr


def validate_variant(setup: Setup, variant: Mapping[str, Any], index: int = 0) -> dict[str, Any]:
    """Check one variant against the base set-up; values come back as float arrays.

    Parameters
    ----------
    setup
        The base set-up (fixes the sizes: 3 path axes, ``n_q``, ``n_z``).
    variant
        Any of :data:`VARIANT_KEYS`: ``Kk`` (1 or 3 values > 0), ``Kd`` (1 or ``n_z``
        values > 0), ``offset`` (3), ``q0`` (``n_q``), ``z0`` (``n_z``), ``name`` (str).
    index
        Position in the batch, for the messages (``variants[3].Kd: ...``).

    Raises
    ------
    InputError
        Naming the variant and key: an unknown key (with the nearest valid one), a wrong
        number of values, a non-finite value or a gain <= 0.
    """
    where = f"variants[{index}]"
    if not isinstance(variant, Mapping):
        raise InputError(
            where, f"must be a mapping of {', '.join(VARIANT_KEYS)}, got {type(variant).__name__}"
        )
    model = setup.controller.model
    sizes = {"Kk": 3, "Kd": model.n_z, "offset": 3, "q0": model.n_q, "z0": model.n_z}
    out: dict[str, Any] = {}
    for key, value in variant.items():
        if key not in VARIANT_KEYS:
            # Case-folded, and a low cutoff: the keys are two-letter gain names (Kp ~ Kk).
            lower = {k.lower(): k for k in VARIANT_KEYS}
            near = difflib.get_close_matches(str(key).lower(), lower, n=1, cutoff=0.5)
            hint = f"did you mean {lower[near[0]]!r}? " if near else ""
            raise InputError(
                f"{where}.{key}", f"unknown key; {hint}valid keys: {', '.join(VARIANT_KEYS)}"
            )
        if key == "name":
            if not isinstance(value, str):
                raise InputError(f"{where}.name", f"must be a string, got {value!r}")
            out[key] = value
            continue
        out[key] = _finite_vector(value, sizes[key], f"{where}.{key}", key in ("Kk", "Kd"))
    return out


def variant_setup(setup: Setup, variant: Mapping[str, Any], index: int = 0) -> Setup:
    """The base set-up with one variant applied (validated, see :func:`validate_variant`).

    A new ``q0`` also moves the reference's start ``d_d(0) = d(0)``, and a new ``q0`` or
    ``Kd`` the digital sample-time bound ``2 lambda_min(Q*(q0)) / max(K_d)``, as
    :func:`pathfollow.runner.prepare` would.
    """
    v = validate_variant(setup, variant, index)
    ctrl = setup.controller
    q0 = np.asarray(v.get("q0", setup.q0), float)
    z0 = np.asarray(v.get("z0", setup.z0), float)
    if "Kk" in v:
        ctrl = eqx.tree_at(lambda c: c.gains.Kk, ctrl, jnp.asarray(v["Kk"]))
    if "Kd" in v:
        ctrl = eqx.tree_at(lambda c: c.gains.Kd, ctrl, jnp.asarray(v["Kd"]))
    if "offset" in v:
        ctrl = eqx.tree_at(lambda c: c.reference.offset, ctrl, jnp.asarray(v["offset"]))
    # The bound scales with 1 / max(K_d) at a fixed q0; only a new q0 needs lambda_min again.
    kd_max = float(np.max(np.asarray(ctrl.gains.Kd)))
    ts_bound = setup.ts_bound * float(np.max(np.asarray(setup.controller.gains.Kd))) / kd_max
    if "q0" in v:
        d0, _, lam = start_state(ctrl.path, ctrl.model, setup.u0, q0)
        if not np.all(np.isfinite(np.asarray(d0))):
            raise InputError(f"variants[{index}].q0", "gives a non-finite end-effector position")
        if not float(lam) > 0:
            raise InputError(
                f"variants[{index}].q0",
                f"the reduced inertia matrix Q*(q0) is not positive definite (smallest "
                f"eigenvalue {float(lam):.3g})",
            )
        ctrl = eqx.tree_at(lambda c: c.reference.d0, ctrl, jnp.asarray(d0))
        ts_bound = sample_time_bound(lam, ctrl.gains.Kd)
    return dataclasses.replace(setup, controller=ctrl, q0=q0, z0=z0, ts_bound=ts_bound)


def _summary(setup: Setup, raw: RawSolution, name: str) -> dict[str, Any]:
    # The runner's outputs and outcome; the metrics at the nominal knot crossings.
    full = run_outputs(setup, raw)
    metrics = run_metrics(full, setup.knot_times, setup.controller.reference.approach_time())
    summary: dict[str, Any] = {
        "name": name,
        **run_outcome(raw, full),
        **metrics,
        "solver": dict(raw.stats),
    }
    if raw.status != "completed":
        summary["failure"] = failure_message(setup, raw, full)
    return summary


def simulate_batch(
    setup: Setup,
    variants: Sequence[Mapping[str, Any]],
    options: SimulationOptions | None = None,
    summaries: bool = True,
) -> list[BatchResult]:
    """Run every variant of ``setup``: one vmapped compiled solve for the continuous controller.

    Parameters
    ----------
    setup
        The base set-up (:func:`pathfollow.runner.prepare`).
    variants
        One mapping per run, see :func:`validate_variant`; ``{}`` is the base run itself.
    options
        Solver settings for the whole batch; default ``setup.options``. Changing
        ``t_end`` or ``output_rate`` changes the saved grid and so recompiles.
    summaries
        Evaluate every output along each trajectory and compute its metrics (as
        :func:`pathfollow.runner.run_setup` does). This costs one pass over the saved
        samples per variant; turn it off to time or keep the raw solve alone.

    Returns
    -------
    list of BatchResult
        In the order of ``variants``. A failed variant does not stop the others; its
        summary says ``completed = False`` and why.

    Raises
    ------
    InputError
        An invalid variant (the message names it, e.g. ``variants[2].offset``), or an
        empty batch.

    Notes
    -----
    The digital controller (``sample_time > 0``) is run variant by variant (one
    compilation, shared); only the continuous loop is vmapped.
    """
    if len(variants) == 0:
        raise InputError("variants", "needs at least one variant ({} is the base run)")
    opts = setup.options if options is None else options
    setups = [
        dataclasses.replace(variant_setup(setup, v, i), options=opts)
        for i, v in enumerate(variants)
    ]
    names = [str(v.get("name", f"variant-{i}")) for i, v in enumerate(variants)]
    return simulate_setups(setups, names, summaries, [dict(v) for v in variants])


def simulate_setups(
    setups: Sequence[Setup],
    names: Sequence[str] | None = None,
    summaries: bool = True,
    variants: Sequence[dict[str, Any]] | None = None,
) -> list[BatchResult]:
    """Run prepared set-ups that share one structure: one vmapped solve (continuous).

    What :func:`simulate_batch` does once its variants are applied, for set-ups prepared
    one by one (:func:`pathfollow.runner.prepare` of each variant's scenario, e.g. a
    sweep's variants that differ in the plant's masses, which :data:`VARIANT_KEYS` cannot
    express).

    Parameters
    ----------
    setups
        At least one; all with equal ``options`` and ``u0``, and plants and controllers of
        one structure (see :func:`pathfollow.sim.continuous.simulate_continuous_batch`).
    names
        One per set-up, for the summaries; default ``variant-<i>``.
    summaries
        As in :func:`simulate_batch`.
    variants
        Stored as each result's ``variant``; default ``{"name": name}``.

    Returns
    -------
    list of BatchResult
        In the order of ``setups``.

    Raises
    ------
    ValueError
        No set-up, or set-ups whose options differ (they would need separate programs).
    """
    if len(setups) == 0:
        raise ValueError("simulate_setups needs at least one set-up")
    opts = setups[0].options
    if any(s.options != opts for s in setups):
        raise ValueError("set-ups of one batch must share their simulation options")
    names = [f"variant-{i}" for i in range(len(setups))] if names is None else list(names)
    if variants is None:
        variants = [{"name": name} for name in names]
    # On each plant's reduced model, also for a host-loop (MuJoCo) plant: a batch is one
    # compiled program.
    if isinstance(opts, DigitalOptions):
        raws = [
            simulate(s.plant.reduced, s.controller, s.start, opts, s.disturbances) for s in setups
        ]
    else:
        raws = simulate_continuous_batch(
            [s.plant.reduced for s in setups],
            [s.controller for s in setups],
            np.stack([s.q0 for s in setups]),
            np.stack([s.z0 for s in setups]),
            setups[0].u0,
            opts,
            [s.disturbances.forces for s in setups],
        )
    results = []
    for i, (s, raw) in enumerate(zip(setups, raws, strict=True)):
        summary = _summary(s, raw, names[i]) if summaries else {}
        results.append(BatchResult(dict(variants[i]), s, raw, summary))
    return results
