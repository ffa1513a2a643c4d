"""Running a sweep: variants grouped into vmapped batches, each batch one Dask task.

Variants that share a compiled structure (they differ only in arrays: gains, masses,
payload, offset, initial state) go into one batch of at most ``chunk`` variants, run by
:func:`pathfollow.batch.simulate_setups` (one vmapped solve for the continuous
controller); variants that differ in structure (continuous against digital, another
``t_end`` or sample time) go to different batches. The client groups by a cheap
signature of the scenario mappings (:func:`structure_signature`); the worker prepares
each variant and splits a batch again if the prepared set-ups still differ, so a wrong
guess costs a second compilation, never a wrong result.

The client writes each batch's rows as they arrive (:mod:`pathfollow.sweep.results`).
Without a scheduler address a :class:`distributed.LocalCluster` is started with one
single-threaded worker process per core; each worker process calls
:func:`pathfollow.configure` (float64, one core of its own, the persistent compilation
cache) before its first JAX computation (:func:`worker_setup`).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pathfollow._jax import widen_affinity
from pathfollow.errors import InputError, PathfollowError
from pathfollow.sweep.definition import Sweep, Variant, _canonical
from pathfollow.sweep.results import (
    STATUSES,
    done_variants,
    failed_row,
    read_rows,
    row_schema,
    summary_row,
    trajectory_bytes,
    write_rows,
    write_sweep_json,
    write_trajectory,
)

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
#: Prefixes of value keys (every plant parameter is traced: see runner._plant).
VALUE_PREFIXES: tuple[str, ...] = ("plant.params.",)
#: Times Dask re-runs a batch whose worker died (the scheduler's ``allowed-failures``)
#: or that raised outside the per-variant handling (the task's ``retries``).
RETRIES = 3
#: Seconds between progress updates while waiting for batches.
POLL_S = 0.25

#: ``on_event(kind, data)``: ``"start"`` (``total``, ``skipped``, ``batches``),
#: ``"dashboard"`` (``address``), ``"progress"`` (``done``, ``running``, ``failed``,
#: ``total``), ``"batch"`` (``batch``, ``rows``).
EventSink = Callable[[str, dict[str, Any]], None]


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
    parts = {
        key: _shape_of(value) if _is_value_key(key) else value
        for key, value in variant.values.items()
    }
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


def plan_batches(
    variants: Sequence[Variant], chunk: int, inputs: Sequence[str], save: bool = False
) -> list[BatchTask]:
    """Group variants by :func:`structure_signature`, then cut each group into chunks.

    Groups keep the expansion's order; chunks hold ``chunk`` variants except each group's
    last one.
    """
    if chunk < 1:
        raise InputError("--chunk", f"must be >= 1, got {chunk}")
    groups: dict[str, list[Variant]] = {}
    for v in variants:
        groups.setdefault(structure_signature(v), []).append(v)
    tasks = []
    for members in groups.values():
        for start in range(0, len(members), chunk):
            part = members[start : start + chunk]
            ident = hashlib.sha256("".join(v.id for v in part).encode()).hexdigest()[:16]
            payload = tuple(
                {"id": v.id, "index": v.index, "values": v.values, "mapping": v.mapping}
                for v in part
            )
            tasks.append(BatchTask(ident, payload, tuple(inputs), save))
    return tasks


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

    loop = make_loop(setup.plant, setup.controller, setup.q0, setup.disturbances.forces)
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
    from pathfollow.sim.continuous import make_loop
    from pathfollow.sim.outputs import evaluate_outputs

    forces = setup.disturbances.forces
    full = evaluate_outputs(make_loop(setup.plant, setup.controller, setup.q0, forces), raw, forces)
    return trajectory_bytes(full)


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : pathlib.Path
    total : int
        Variants of the sweep (unique).
    skipped : int
        Variants whose rows existed (``resume``).
    computed : list of str
        Ids of the variants run now.
    batches : int
        Batches run now.
    counts : dict
        Rows of the whole dataset by status.
    wall_time_s : float
    interrupted : bool
        Stopped before every batch finished (``stop_after``).
    summary : dict
        ``sweep.json``'s ``summary``.
    dashboard : str or None
    """

    out: Path
    total: int
    skipped: int
    computed: list[str] = field(default_factory=list)
    batches: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    wall_time_s: float = 0.0
    interrupted: bool = False
    summary: dict[str, Any] = field(default_factory=dict)
    dashboard: str | None = None


def default_workers() -> int:
    """The number of cores this process may use (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - platforms without affinity
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[tuple[Any, str | None]]:
    """A Dask client: of ``scheduler`` (an address or a scheduler file), or of a new
    :class:`distributed.LocalCluster` of ``workers`` single-threaded processes.

    Yields
    ------
    (client, dashboard)
        ``dashboard`` is the dashboard's address, or None when there is none.
    """
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise PathfollowError(
            "sweeps need dask and pyarrow: pip install 'pathfollow[sweep]'"
        ) from exc
    config = {
        "distributed.scheduler.allowed-failures": RETRIES,
        # One task per single-threaded worker at a time: a batch is minutes of work, and
        # a task queued on a worker that dies would be lost with it.
        "distributed.scheduler.worker-saturation": 1.0,
    }
    cluster = None
    with dask.config.set(config):
        if scheduler is None:
            n = default_workers() if workers is None else workers
            if n < 1:
                raise InputError("--workers", f"must be >= 1, got {n}")
            widen_affinity()
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            )
            client = Client(cluster)
        else:
            try:
                if scheduler.endswith(".json") and Path(scheduler).is_file():
                    client = Client(scheduler_file=scheduler, timeout="20s")
                else:
                    client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise InputError(
                    "--scheduler", f"cannot reach the Dask scheduler {scheduler!r}: {exc}"
                ) from None
    try:
        yield client, _dashboard(client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _dashboard(client: Any) -> str | None:
    try:
        import bokeh  # noqa: F401  (the dashboard's pages need it)
    except ImportError:
        return None
    with contextlib.suppress(Exception):
        return str(client.dashboard_link)
    return None


def _counts(out: Path) -> dict[str, int]:
    table = read_rows(out)
    counts = dict.fromkeys(STATUSES, 0)
    if table.num_rows:
        for status in table.column("status").to_pylist():
            counts[status] = counts.get(status, 0) + 1
    return counts


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def check_out(out: Path, resume: bool) -> None:
    """Refuse to mix two sweeps in one folder unless resuming.

    Raises
    ------
    InputError
        ``--out`` holds rows of an earlier sweep and ``resume`` is off.
    """
    if not resume and done_variants(out):
        raise InputError(
            "--out",
            f"'{out}' holds rows of a sweep already; add --resume to finish it, or choose "
            "another --out",
        )


def run_sweep(
    sweep: Sweep,
    out: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int | None = None,
    resume: bool = False,
    save_trajectories: bool = False,
    on_event: EventSink | None = None,
    stop_after: int | None = None,
) -> SweepOutcome:
    """Run every variant of ``sweep`` not yet in ``out`` and write its rows.

    Parameters
    ----------
    sweep
        From :func:`pathfollow.sweep.definition.load_sweep`.
    out
        Result folder: ``rows/`` (the Parquet dataset), ``sweep.json``, and
        ``trajectories/`` when saved.
    scheduler
        A Dask scheduler's address (or scheduler file); None: a LocalCluster of
        ``workers`` processes; ``"inline"``: no Dask, the batches run one after another
        in this process (debugging, tests).
    workers
        LocalCluster size; default one per core.
    chunk
        Most variants in one batch; default the sweep file's ``chunk``.
    resume
        Skip variants whose rows exist in ``out``; without it, ``out`` must hold none.
    save_trajectories
        Write ``trajectories/<variant>.npz`` (compressed) per variant.
    on_event
        Progress reports (:data:`EventSink`).
    stop_after
        Stop once this many batches are written (the rest are cancelled): how the tests
        interrupt a sweep; the outcome then says ``interrupted``.

    Returns
    -------
    SweepOutcome

    Raises
    ------
    InputError
        ``out`` holds rows and ``resume`` is off; a bad ``chunk`` or ``workers``; the base
        scenario cannot be prepared.
    """
    from pathfollow.runner import prepare
    from pathfollow.sweep.analysis import sweep_summary

    t0 = time.perf_counter()
    sink = on_event or (lambda kind, data: None)
    folder = Path(out)
    check_out(folder, resume)
    done = done_variants(folder) if resume else set()
    todo = [v for v in sweep.variants if v.id not in done]
    # The base's robot names the peak-control columns; a sweep never changes the robot.
    base_setup = prepare(sweep.base)
    inputs = tuple(base_setup.controller.model.labels.u)
    schema = row_schema({k: [v.values[k] for v in sweep.variants] for k in sweep.axes}, inputs)
    tasks = plan_batches(todo, chunk or sweep.spec.chunk, inputs, save_trajectories)
    outcome = SweepOutcome(folder, len(sweep.variants), len(sweep.variants) - len(todo))
    record: dict[str, Any] = {
        "sweep": sweep.definition(),
        "name": sweep.spec.name,
        "axes": list(sweep.axes),
        "variants": len(sweep.variants),
        "duplicates_dropped": sweep.duplicates,
        "skipped_existing": outcome.skipped,
        "batches": len(tasks),
        "chunk": chunk or sweep.spec.chunk,
        "scheduler": scheduler or "local",
        "workers": workers,
        "started": _now(),
        "status": "running",
        "base_ts_bound": base_setup.ts_bound,
    }
    folder.mkdir(parents=True, exist_ok=True)
    write_sweep_json(folder, record)
    sink("start", {"total": len(todo), "skipped": outcome.skipped, "batches": len(tasks)})
    state = {"done": 0, "failed": 0}

    def finish(result: dict[str, Any]) -> None:
        for vid, data in result.get("trajectories", {}).items():
            write_trajectory(folder, vid, data)
        write_rows(folder, result["batch"], result["rows"], schema)
        outcome.batches += 1
        outcome.computed += [r["variant"] for r in result["rows"]]
        state["done"] += len(result["rows"])
        state["failed"] += sum(r.get("status") != "completed" for r in result["rows"])
        sink("batch", {"batch": result["batch"], "rows": result["rows"]})

    def progress(running: int) -> None:
        sink("progress", {**state, "running": running, "total": len(todo)})

    try:
        if scheduler == "inline":
            for task in tasks:
                progress(len(task.variants))
                finish(run_batch(task))
                progress(0)
                if stop_after is not None and outcome.batches >= stop_after:
                    outcome.interrupted = outcome.batches < len(tasks)
                    break
        elif tasks:
            with dask_client(scheduler, workers) as (client, dashboard):
                outcome.dashboard = dashboard
                record["dashboard"] = dashboard
                record["workers"] = len(client.scheduler_info().get("workers", {}))
                sink("dashboard", {"address": dashboard})
                _run_on_dask(client, tasks, finish, progress, stop_after, outcome)
    except BaseException:
        record |= {"status": "interrupted", "finished": _now()}
        record["wall_time_s"] = time.perf_counter() - t0
        record["counts"] = _counts(folder)
        write_sweep_json(folder, record)
        raise
    outcome.wall_time_s = time.perf_counter() - t0
    outcome.counts = _counts(folder)
    outcome.summary = sweep_summary(sweep, folder)
    record |= {
        "status": "interrupted" if outcome.interrupted else "completed",
        "finished": _now(),
        "wall_time_s": outcome.wall_time_s,
        "counts": outcome.counts,
        "computed_now": len(outcome.computed),
        "summary": outcome.summary,
    }
    write_sweep_json(folder, record)
    return outcome


def _run_on_dask(
    client: Any,
    tasks: Sequence[BatchTask],
    finish: Callable[[dict[str, Any]], None],
    progress: Callable[[int], None],
    stop_after: int | None,
    outcome: SweepOutcome,
) -> None:
    """Submit every batch, write each as it completes, report progress meanwhile."""
    from distributed import as_completed

    futures = {
        client.submit(
            run_batch, task, key=f"pathfollow-sweep-{task.id}", pure=False, retries=RETRIES
        ): task
        for task in tasks
    }
    by_key = {f.key: t for f, t in futures.items()}
    pending = as_completed(list(futures))
    try:
        while not pending.is_empty():
            ready = pending.next_batch(block=False) if pending.has_ready() else []
            for future in ready:
                task = futures[future]
                if future.status == "finished":
                    result = future.result()
                else:
                    # A batch that raised outside run_batch's own handling, or whose
                    # workers kept dying (KilledWorker after RETRIES): its rows say so.
                    try:
                        exc = future.exception()
                        message = _message(exc) if exc is not None else future.status
                    except Exception as err:  # cancelled futures raise on inspection
                        message = _message(err)
                    result = _failed_batch(task, message)
                finish(result)
                if stop_after is not None and outcome.batches >= stop_after:
                    outcome.interrupted = outcome.batches < len(tasks)
                    return
            if not ready:
                progress(_running(client, by_key))
                time.sleep(POLL_S)
            else:
                progress(_running(client, by_key))
    finally:
        client.cancel(list(futures))


def _running(client: Any, by_key: dict[str, BatchTask]) -> int:
    """Variants in batches a worker is processing now."""
    try:
        processing = client.processing()
    except Exception:  # a scheduler that went away: the wait loop will say so
        return 0
    keys = {k for ks in processing.values() for k in ks}
    return sum(len(t.variants) for k, t in by_key.items() if k in keys)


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
    "BatchTask",
    "SweepOutcome",
    "plan_batches",
    "run_batch",
    "run_sweep",
    "structure_signature",
    "worker_setup",
]
