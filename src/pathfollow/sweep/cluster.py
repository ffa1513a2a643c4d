"""The Dask side of a sweep: ``--scheduler`` and ``--workers`` checked, and a client of
an existing scheduler or of a new local cluster listening on this machine only
(:func:`dask_client`)."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pathfollow._jax import allowed_cores, widen_affinity
from pathfollow.errors import InputError, PathfollowError

#: Times Dask re-runs a batch whose worker died (the scheduler's ``allowed-failures``)
#: or that raised outside the per-variant handling (the task's ``retries``).
RETRIES = 3
#: Seconds to wait for the Dask scheduler of ``--scheduler`` before the run fails.
CONNECT_TIMEOUT_S = 10.0
#: Address schemes of Dask's communications (``tcp://host:port`` and the like).
SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
#: Where a local cluster's scheduler, workers and dashboard listen: this machine only.
LOOPBACK = "127.0.0.1"


def default_workers() -> int:
    """The number of cores this process may use (at least 1), counted before the
    console's one-core confinement (:func:`pathfollow._jax.allowed_cores`)."""
    return max(1, len(allowed_cores()))


def check_workers(workers: int | None, scheduler: str | None) -> int | None:
    """``--workers``: a local cluster of at most one worker per core.

    More single-threaded JAX workers than cores only share the cores (and each holds its
    own compiled programs and file handles: 10^4 of them exhaust the process's files).

    Raises
    ------
    InputError
        ``--workers``: below 1, above :func:`default_workers`, or given with a scheduler
        (whose cluster has its own workers).
    """
    if workers is None:
        return None
    if scheduler is not None:
        where = "runs in this process" if scheduler == "inline" else "has its own workers"
        raise InputError(
            "--workers", f"sizes a local cluster, but --scheduler {scheduler} {where}; drop one"
        )
    cores = default_workers()
    if workers < 1 or workers > cores:
        raise InputError(
            "--workers",
            f"must be between 1 and {cores} (the cores this process may use), got {workers}; "
            "omit it for one worker per core",
        )
    return workers


def check_scheduler(scheduler: str | None) -> None:
    """``--scheduler``: ``inline``, a scheduler file (``.json``) or ``[scheme://]host:port``.

    Raises
    ------
    InputError
        ``--scheduler``: a missing scheduler file, or text that is no address.
    """
    if scheduler is None or scheduler == "inline":
        return
    if scheduler.endswith(".json"):
        if not Path(scheduler).is_file():
            raise InputError("--scheduler", f"scheduler file '{scheduler}' does not exist")
        return
    scheme, sep, rest = scheduler.rpartition("://")
    host, colon, port = rest.rpartition(":")
    well_formed = (
        (not sep or scheme in SCHEMES)
        and colon
        and host.strip("[]")
        and not any(c.isspace() or c in "/?#@" for c in host)
        and port.isdigit()
        and 0 < int(port) < 65536
    )
    if not well_formed:
        raise InputError(
            "--scheduler",
            f"{scheduler!r} is not a Dask scheduler address (tcp://HOST:PORT), a scheduler "
            "file (.json) or 'inline'; omit it for a local cluster",
        )


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[tuple[Any, str | None]]:
    """A Dask client: of ``scheduler`` (an address or a scheduler file), or of a new
    :class:`distributed.LocalCluster` of ``workers`` single-threaded processes listening
    on :data:`LOOPBACK` only.

    Yields
    ------
    (client, dashboard)
        ``dashboard`` is the dashboard's address, or None when there is none.

    Raises
    ------
    InputError
        A malformed ``scheduler`` or a bad ``workers`` (:func:`check_scheduler`,
        :func:`check_workers`).
    PathfollowError
        The scheduler cannot be reached within :data:`CONNECT_TIMEOUT_S`.
    """
    check_scheduler(scheduler)
    check_workers(workers, scheduler)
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
            widen_affinity()
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host=LOOPBACK,
                dashboard_address=f"{LOOPBACK}:0",
                silence_logs=logging.ERROR,
            )
            client = Client(cluster)
        else:
            timeout = f"{CONNECT_TIMEOUT_S}s"
            try:
                if scheduler.endswith(".json"):
                    client = Client(scheduler_file=scheduler, timeout=timeout)
                else:
                    client = Client(scheduler, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                reason = " ".join(str(exc).split()) or type(exc).__name__
                raise PathfollowError(
                    f"--scheduler: cannot reach the Dask scheduler {scheduler!r} "
                    f"({reason}); start it (dask scheduler), or omit --scheduler for a "
                    "local cluster"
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


__all__ = [
    "CONNECT_TIMEOUT_S",
    "LOOPBACK",
    "RETRIES",
    "check_scheduler",
    "check_workers",
    "dask_client",
    "default_workers",
]
