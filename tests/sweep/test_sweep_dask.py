"""Sweeps on a real Dask cluster: a scheduler and two workers as separate processes.

The rows that come back through ``pathfollow sweep --scheduler`` equal the in-process
ones; a worker killed in the middle of a batch costs nothing but time (Dask runs the batch
again on the other worker and every row arrives).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

# The sweep extra (pip install 'pathfollow[sweep]').
import distributed
import pyarrow  # noqa: F401
import pytest
from tests.sweep.test_sweep_inline import SMALL

from pathfollow.sweep import sweep_from_mapping
from pathfollow.sweep.execution import run_sweep
from pathfollow.sweep.results import read_rows

pytestmark = pytest.mark.slow

NUMBERS = ("max_path_error", "final_path_error", "max_abs_control.tau_R", "min_lambda_Q",
           "max_abs_control.f_2", "solver_steps")  # fmt: skip


def _all_cores() -> None:
    # pytest confines itself to one core (tests/conftest.py); the cluster's processes get
    # every core back, so the two workers can pin themselves to different ones.
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, range(os.cpu_count() or 1))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0"}
    logs = [open(folder / f"{n}.log", "wb") for n in ("scheduler", "w0", "w1")]  # noqa: SIM115
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--port",
                "0",
                "--host",
                "127.0.0.1",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            env=env,
            stdout=logs[0],
            stderr=subprocess.STDOUT,
            preexec_fn=_all_cores,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for i in (0, 1):
            # No nanny: a killed worker stays dead (a nanny would restart it). The name is
            # the core the worker pins itself to.
            procs.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "distributed.cli.dask_worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--name",
                        str(i),
                    ],
                    env=env,
                    stdout=logs[i + 1],
                    stderr=subprocess.STDOUT,
                    preexec_fn=_all_cores,
                )
            )
        client = distributed.Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)
        workers = {addr: next(p for p in procs if p.pid == pid) for addr, pid in pids.items()}
        yield address, client, workers
        client.close()
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        for f in logs:
            f.close()


@pytest.fixture(scope="module")
def inline_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("inline-ref")
    run_sweep(sweep_from_mapping(SMALL), out, scheduler="inline")
    return {r["variant"]: r for r in read_rows(out).to_pylist()}


def test_cli_on_a_scheduler_matches_in_process(cluster, inline_rows, tmp_path):
    from pathfollow.cli import main

    address, client, _ = cluster
    sweep_file = tmp_path / "small.toml"
    sweep_file.write_text(
        'name = "small"\nbase = "paper-k4"\nchunk = 2\n'
        "[overrides.simulation]\nt_end = 1.0\noutput_rate = 200.0\n"
        '[axes."controller.Kk"]\nvalues = [30.0, 60.0]\n'
        '[axes."controller.Kd"]\nvalues = [300.0, 600.0]\n',
        encoding="utf-8",
    )
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(sweep_file), "--out", str(out), "--scheduler", address])
    assert info.value.code == 0
    rows = {r["variant"]: r for r in read_rows(out).to_pylist()}
    assert rows.keys() == inline_rows.keys()
    for vid, row in rows.items():
        ref = inline_rows[vid]
        assert row["status"] == ref["status"] == "completed"
        assert row["worker"] in cluster[2]
        for key in NUMBERS:
            assert row[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
    # The workers configured JAX as pathfollow needs: float64, one core each.
    x64 = client.run(lambda: __import__("jax").config.jax_enable_x64)
    assert all(x64.values())
    cores = client.run(lambda: sorted(os.sched_getaffinity(0)))
    if (os.cpu_count() or 1) > 1 and os.environ.get("PATHFOLLOW_ONE_CORE", "1") != "0":
        assert all(len(c) == 1 for c in cores.values())
        assert len({c[0] for c in cores.values()}) == 2, cores


def test_a_killed_worker_costs_no_rows(cluster, tmp_path):
    address, client, workers = cluster
    data = {**SMALL, "axes": {"controller.Kk": {"values": [30.0, 40.0, 50.0, 60.0]},
                              "controller.Kd": {"values": [300.0, 600.0]}}}  # fmt: skip
    sweep = sweep_from_mapping(data)
    result: dict = {}

    def run() -> None:
        try:
            result["outcome"] = run_sweep(sweep, tmp_path, scheduler=address)
        except BaseException as exc:  # reported by the assertion below
            result["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    victim, batch = None, None
    deadline = time.monotonic() + 120
    while victim is None and time.monotonic() < deadline and thread.is_alive():
        for addr, keys in client.processing().items():
            keys = [k for k in keys if str(k).startswith("pathfollow-sweep-")]
            if keys:
                victim, batch = addr, str(keys[0]).removeprefix("pathfollow-sweep-")
                break
        else:
            time.sleep(0.02)
    assert victim is not None, "no batch ever started"
    workers[victim].send_signal(signal.SIGKILL)
    thread.join(timeout=150)
    assert not thread.is_alive(), "the sweep did not finish after a worker died"
    assert "error" not in result, result.get("error")
    outcome = result["outcome"]
    rows = read_rows(tmp_path).to_pylist()
    assert outcome.counts["completed"] == len(sweep.variants) == len(rows) == 8
    assert sorted(r["variant"] for r in rows) == sorted(v.id for v in sweep.variants)
    survivor = next(a for a in workers if a != victim)
    # The batch that was running on the dead worker was run again by the other one.
    assert {r["worker"] for r in rows if r["batch"] == batch} == {survivor}
    assert workers[victim].poll() is not None
