"""Stages in a second process on another core (pathfollow.side_process)."""

from __future__ import annotations

import os

import pytest

from pathfollow._jax import allowed_cores
from pathfollow.side_process import SideProcess

CORES = len(allowed_cores())


def where() -> tuple[int, frozenset[int]]:
    return os.getpid(), frozenset(os.sched_getaffinity(0))


def fail(message: str) -> None:
    raise ValueError(message)


@pytest.mark.slow
def test_a_stage_runs_in_another_process_on_another_core():
    here = frozenset(os.sched_getaffinity(0))
    with SideProcess() as side:
        job = side.submit(where)
        pid, cores = job.get()
    # The test session confines each process to one core (tests/conftest.py), as the CLI.
    assert side.parallel == (CORES > 1 and len(here) == 1)
    if side.parallel:
        assert pid != os.getpid()
        assert cores and not cores & here
    else:
        assert pid == os.getpid()


@pytest.mark.slow
def test_errors_reach_the_caller_and_the_switch_keeps_stages_here(monkeypatch):
    with pytest.raises(ValueError, match="from the stage"), SideProcess() as side:
        side.submit(fail, "from the stage").get()
    monkeypatch.setenv("PATHFOLLOW_SIDE_PROCESS", "0")
    calls: list[int] = []
    with SideProcess() as side:
        job = side.submit(calls.append, 1)
        assert not side.parallel and calls == []  # deferred until asked for
        job.get()
    assert calls == [1]


def test_parallel_test_workers_take_cores_of_their_own():
    # tests/conftest.py: each pytest-xdist worker confines itself to its own core, not to
    # the one core of the controlling process it was started from.
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if os.environ.get("PATHFOLLOW_ONE_CORE") == "0":
        return  # confinement switched off: nothing to check
    if not worker.startswith("gw") or (os.cpu_count() or 1) < 2:
        assert len(os.sched_getaffinity(0)) == 1 or CORES == 1
        return
    cores = sorted(allowed_cores())
    assert len(cores) >= 2
    assert os.sched_getaffinity(0) == {cores[int(worker[2:]) % len(cores)]}
