"""A batch on a worker (:func:`run_batch`, one Dask task): JAX configured once per
worker process, every variant prepared, the set-ups of one compiled structure simulated
vmapped, and one row per variant (a failure is a row, never an exception)."""

from __future__ import annotations

import contextlib
import os
import time
from typing import Any

from pathfollow.sweep.batches import BatchTask
from pathfollow.sweep.results import failed_row, summary_row, trajectory_bytes


def _core_index() -> int | None:
    """This worker's core: its number in a LocalCluster (names 0, 1, ...), else None."""
    try:
        from distributed import get_worker

        name = get_worker().name
    except (ImportError, ValueError):
        return None
    try:
        return int(name)
    except (TypeError, ValueError):
        return None


_CONFIGURED: list[bool] = []


def worker_setup() -> None:
    """Configure JAX in a worker process before its first computation (once).

    Float64 on the CPU, one core per process (the worker's number in a LocalCluster picks
    it, so two workers do not share a core; a worker of an external cluster keeps the
    core it runs on) and the persistent compilation cache, so a worker that starts after
    another compiled the same program loads it instead of compiling it again.
    """
    if _CONFIGURED:
        return
    import pathfollow
    from pathfollow._jax import _backend_started

    index = _core_index()
    if not _backend_started():
        pathfollow.configure(one_core=True if index is None else index, compilation_cache=True)
        _whole_process_affinity()
    else:  # in-process (inline) runs: the host configured JAX already
        pathfollow.configure(compilation_cache=True)
    _CONFIGURED.append(True)


def _whole_process_affinity() -> None:
    """Give every thread of this process the calling thread's cores.

    Linux affinity is per thread: :func:`pathfollow.configure` pins the thread it runs in
    (a Dask worker's task thread, whose XLA threads inherit it), not the worker's event
    loop and communication threads, which would keep running on the other cores.
    """
    if not hasattr(os, "sched_getaffinity"):
        return
    mask = os.sched_getaffinity(0)
    with contextlib.suppress(OSError):
        for tid in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError, ValueError):
                os.sched_setaffinity(int(tid), mask)


def _structure_key(setup: Any) -> Any:
    """What must agree for set-ups to share one vmapped program (after ``prepare``)."""
    import equinox as eqx
    import jax

    from pathfollow.sim.continuous import make_loop

    loop = make_loop(setup.plant.reduced, setup.controller, setup.q0, setup.disturbances.forces)
    dynamic, static = eqx.partition((loop, setup.disturbances), eqx.is_array)
    leaves, treedef = jax.tree.flatten(dynamic)
    key = (treedef, static, tuple((x.shape, str(x.dtype)) for x in leaves), setup.options)
    try:
        hash(key)
    except TypeError:
        return object()  # unhashable static part: a batch of its own, to be safe
    return key


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def _message(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def run_batch(task: BatchTask) -> dict[str, Any]:
    """Run one batch (a Dask task): prepare, simulate vmapped, summarise every variant.

    Never raises for a variant's own failure: a variant whose scenario cannot be prepared,
    or a sub-batch whose simulation raised, gets rows with status ``failed`` and the
    message; a diverged run is a row with its status and failure time.

    Returns
    -------
    dict
        ``batch`` (the id), ``rows`` (one mapping per variant, in the task's order),
        ``trajectories`` (variant id -> ``.npz`` bytes, when asked), ``worker``,
        ``wall_time_s``.
    """
    worker_setup()
    from pathfollow.batch import simulate_setups
    from pathfollow.runner import prepare
    from pathfollow.scenario import scenario_from_mapping

    t0 = time.perf_counter()
    worker = _worker_address()
    results: dict[str, dict[str, Any]] = {}
    trajectories: dict[str, bytes] = {}
    groups: dict[Any, list[tuple[dict[str, Any], Any]]] = {}
    for v in task.variants:
        try:
            setup = prepare(scenario_from_mapping(v["mapping"], f"variant {v['id']}"))
        except Exception as exc:  # a variant the schema accepted but prepare refuses
            results[v["id"]] = failed_row(_message(exc))
            continue
        groups.setdefault(_structure_key(setup), []).append((v, setup))
    for members in groups.values():
        start = time.perf_counter()
        try:
            batch = simulate_setups(
                [s for _, s in members], [v["mapping"]["name"] for v, _ in members]
            )
        except Exception as exc:
            for v, _ in members:
                results[v["id"]] = failed_row(_message(exc))
            continue
        wall = time.perf_counter() - start
        for (v, setup), res in zip(members, batch, strict=True):
            row = summary_row(res.summary, res.raw.t_fail, setup.ts_bound, task.inputs)
            row |= {"batch_wall_time_s": wall, "wall_time_s": wall / len(members)}
            results[v["id"]] = row
            if task.save_trajectories:
                trajectories[v["id"]] = _trajectory(setup, res.raw)
    rows = []
    for v in task.variants:
        row = dict(v["values"]) | results[v["id"]]
        row |= {
            "variant": v["id"],
            "index": v["index"],
            "batch": task.id,
            "batch_size": len(task.variants),
            "worker": worker,
        }
        rows.append(row)
    return {
        "batch": task.id,
        "rows": rows,
        "trajectories": trajectories,
        "worker": worker,
        "wall_time_s": time.perf_counter() - t0,
    }


def _trajectory(setup: Any, raw: Any) -> bytes:
    """The variant's outputs (as ``pathfollow run`` saves them), compressed."""
    from pathfollow.runner.execution import run_outputs

    return trajectory_bytes(run_outputs(setup, raw))


def _failed_batch(task: BatchTask, message: str) -> dict[str, Any]:
    rows = [
        dict(v["values"])
        | failed_row(message)
        | {
            "variant": v["id"],
            "index": v["index"],
            "batch": task.id,
            "batch_size": len(task.variants),
            "worker": None,
        }
        for v in task.variants
    ]
    return {"batch": task.id, "rows": rows, "trajectories": {}, "worker": None}


__all__ = [
    "run_batch",
    "worker_setup",
]
