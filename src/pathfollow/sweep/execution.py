"""Running a sweep (:func:`run_sweep`): variants grouped into vmapped batches, each batch
one Dask task, and the rows written as the batches finish.

Variants that share a compiled structure (they differ only in arrays: gains, masses,
payload, offset, initial state) go into one batch of at most ``chunk`` variants, run by
:func:`pathfollow.batch.simulate_setups` (one vmapped solve for the continuous
controller); variants that differ in structure (continuous against digital, another
``t_end`` or sample time) go to different batches. The client groups by a cheap
signature of the scenario mappings (:mod:`pathfollow.sweep.batches`); the worker
prepares each variant and splits a batch again if the prepared set-ups still differ
(:mod:`pathfollow.sweep.worker`), so a wrong guess costs a second compilation, never a
wrong result.

The client writes each batch's rows as they arrive (:mod:`pathfollow.sweep.results`).
Without a scheduler address a :class:`distributed.LocalCluster` is started with one
single-threaded worker process per core (:mod:`pathfollow.sweep.cluster`); each worker
process calls :func:`pathfollow.configure` (float64, one core of its own, the persistent
compilation cache) before its first JAX computation
(:func:`~pathfollow.sweep.worker.worker_setup`). The folder is checked before anything
is written (:mod:`pathfollow.sweep.resume`).
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from pathfollow.errors import InputError, Interrupted
from pathfollow.sweep.batches import BatchTask, _Subset, make_task, plan_groups
from pathfollow.sweep.cluster import RETRIES, check_scheduler, check_workers, dask_client
from pathfollow.sweep.results import (
    STATUSES,
    read_rows,
    row_schema,
    set_aside,
    write_rows,
    write_sweep_json,
    write_trajectory,
)
from pathfollow.sweep.resume import check_out
from pathfollow.sweep.variants import Sweep
from pathfollow.sweep.worker import _failed_batch, _message, run_batch

#: Seconds between progress updates while waiting for batches.
POLL_S = 0.25
#: Most batches submitted and not yet written: the client builds a batch's scenario
#: mappings when it submits it, so its memory does not grow with the sweep.
IN_FLIGHT = 64

#: ``on_event(kind, data)``: ``"start"`` (``total``, ``skipped``, ``batches``),
#: ``"dashboard"`` (``address``), ``"progress"`` (``done``, ``running``, ``failed``,
#: ``total``), ``"batch"`` (``batch``, ``rows``), ``"warning"`` (``message``: a damaged
#: row file set aside on ``--resume``).
EventSink = Callable[[str, dict[str, Any]], None]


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


def _counts(out: Path) -> dict[str, int]:
    table = read_rows(out)
    counts = dict.fromkeys(STATUSES, 0)
    if table.num_rows:
        for status in table.column("status").to_pylist():
            counts[status] = counts.get(status, 0) + 1
    return counts


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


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

    Everything that can be refused is checked before anything is written: the flags, the
    folder (:func:`~pathfollow.sweep.resume.check_out`), the base scenario, and the cluster
    (a scheduler is reached, or the local cluster started, before ``sweep.json`` exists).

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
        LocalCluster size (at most the cores); default one per core.
    chunk
        Most variants in one batch; default the sweep file's ``chunk``.
    resume
        Skip variants whose rows exist in ``out``; without it, ``out`` must hold none.
        Unreadable row files are moved to ``out/damaged/`` and their variants run again
        (a ``"warning"`` event names each).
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
        A bad ``scheduler``, ``workers`` or ``chunk``; ``out`` holds rows and ``resume``
        is off, or holds another sweep; the base scenario cannot be prepared.
    PathfollowError
        The scheduler cannot be reached (nothing is written then).
    """
    from pathfollow.runner import prepare
    from pathfollow.sweep.analysis import sweep_summary

    t0 = time.perf_counter()
    sink = on_event or (lambda kind, data: None)
    check_scheduler(scheduler)
    check_workers(workers, scheduler)
    size = chunk or sweep.spec.chunk
    if size < 1:
        raise InputError("--chunk", f"must be >= 1, got {size}")
    folder = Path(out)
    found = check_out(folder, resume, sweep)
    done_ids = np.array(sorted(int(v, 16) for v in found["done"]), dtype=np.uint64)
    todo = np.flatnonzero(~np.isin(sweep.variants.ids, done_ids)) if resume else None
    pending = _Subset(sweep.variants, todo)
    # The base's robot names the peak-control columns; a sweep never changes the robot.
    base_setup = prepare(sweep.base)
    inputs = tuple(base_setup.controller.model.labels.u)
    schema = row_schema({k: sweep.variants.axis_values(k) for k in sweep.axes}, inputs)
    plan = plan_groups(pending, size)
    outcome = SweepOutcome(folder, len(sweep.variants), len(sweep.variants) - len(pending))
    record: dict[str, Any] = {
        "sweep": sweep.definition(),
        "fingerprint": sweep.fingerprint(),
        "name": sweep.spec.name,
        "axes": list(sweep.axes),
        # The report labels the peak-control columns from these, not by finding the base.
        "inputs": list(inputs),
        "input_units": list(base_setup.controller.model.labels.u_units),
        "variants": len(sweep.variants),
        "duplicates_dropped": sweep.duplicates,
        "skipped_existing": outcome.skipped,
        "batches": len(plan),
        "chunk": size,
        "scheduler": scheduler or "local",
        "workers": workers,
        "started": _now(),
        "status": "running",
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "base_ts_bound": base_setup.ts_bound,
    }
    previous = found["previous"]
    if resume and previous is not None:
        # A record left "running" is a sweep that was killed (SIGKILL, a crash, power).
        was = previous.get("status")
        record["resumed"] = {
            "status": "interrupted" if was == "running" else was,
            "killed": was == "running",
            "started": previous.get("started"),
        }

    def make(ident: str, positions: Sequence[int]) -> BatchTask:
        return make_task(ident, pending, positions, inputs, save_trajectories)

    with contextlib.ExitStack() as stack:
        # The cluster first: a scheduler that cannot be reached leaves no sweep.json.
        client = dashboard = None
        if scheduler != "inline" and plan:
            client, dashboard = stack.enter_context(dask_client(scheduler, workers))
        for path, reason in found["damaged"].items():
            text = f"{path} cannot be read ({reason}); moved to damaged/, its variants run again"
            sink("warning", {"message": text})
        set_aside(folder, found["damaged"])
        folder.mkdir(parents=True, exist_ok=True)
        write_sweep_json(folder, record)
        try:
            start = {"total": len(pending), "skipped": outcome.skipped, "batches": len(plan)}
            sink("start", start | {"previous": record.get("resumed", {}).get("status")})
            args = (plan, make, record, sink, stop_after, outcome, folder, schema)
            _execute(client, dashboard, *args)
        except BaseException as exc:
            record |= {"status": "interrupted", "finished": _now()}
            if not isinstance(exc, KeyboardInterrupt | Interrupted):
                record["error"] = _message(exc)
            record["wall_time_s"] = time.perf_counter() - t0
            with contextlib.suppress(Exception):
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


def _execute(
    client: Any,
    dashboard: str | None,
    plan: Sequence[tuple[str, list[int]]],
    make: Callable[[str, Sequence[int]], BatchTask],
    record: dict[str, Any],
    sink: EventSink,
    stop_after: int | None,
    outcome: SweepOutcome,
    folder: Path,
    schema: Any,
) -> None:
    """Run the planned batches (in this process, or on ``client``) and write each."""
    total = sum(len(part) for _, part in plan)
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
        sink("progress", {**state, "running": running, "total": total})

    if client is None:
        for ident, part in plan:
            progress(len(part))
            finish(run_batch(make(ident, part)))
            progress(0)
            if stop_after is not None and outcome.batches >= stop_after:
                outcome.interrupted = outcome.batches < len(plan)
                break
        return
    outcome.dashboard = dashboard
    record["dashboard"] = dashboard
    record["workers"] = len(client.scheduler_info().get("workers", {}))
    sink("dashboard", {"address": dashboard})
    _run_on_dask(client, plan, make, finish, progress, stop_after, outcome)


def _run_on_dask(
    client: Any,
    plan: Sequence[tuple[str, list[int]]],
    make: Callable[[str, Sequence[int]], BatchTask],
    finish: Callable[[dict[str, Any]], None],
    progress: Callable[[int], None],
    stop_after: int | None,
    outcome: SweepOutcome,
) -> None:
    """Submit the batches (at most :data:`IN_FLIGHT` at a time), write each as it
    completes, report progress meanwhile."""
    from distributed import as_completed

    futures: dict[Any, BatchTask] = {}
    by_key: dict[str, BatchTask] = {}
    pending = as_completed()
    queue = iter(plan)

    def submit_next() -> None:
        item = next(queue, None)
        if item is None:
            return
        task = make(*item)
        future = client.submit(
            run_batch, task, key=f"pathfollow-sweep-{task.id}", pure=False, retries=RETRIES
        )
        futures[future] = by_key[future.key] = task
        pending.add(future)

    for _ in range(IN_FLIGHT):
        submit_next()
    try:
        while not pending.is_empty():
            ready = pending.next_batch(block=False) if pending.has_ready() else []
            for future in ready:
                task = futures.pop(future)
                by_key.pop(future.key, None)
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
                future.release()
                finish(result)
                if stop_after is not None and outcome.batches >= stop_after:
                    outcome.interrupted = outcome.batches < len(plan)
                    return
                submit_next()
            progress(_running(client, by_key))
            if not ready:
                time.sleep(POLL_S)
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


__all__ = [
    "EventSink",
    "SweepOutcome",
    "run_sweep",
]
