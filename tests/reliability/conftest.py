"""Fixtures of the reliability tests.

``real_runs`` is the only place the closed loop runs for real: two processes simulate the
same short scenario one after the other (the first compiles, the second loads the stored
program). Every slow test shares them, across test workers too: the first worker to ask
runs them, the others wait for its result (a file lock in the run's common temporary
folder, as pytest-xdist recommends for session fixtures).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from _relhelp import PLANAR_STRAIGHT, entry_point, popen, write_scenario

RUN_TIMEOUT_S = 900


def _run_pair(root: Path) -> dict[str, str | float]:
    scenario = write_scenario(root, PLANAR_STRAIGHT, "planar-straight.toml")
    first, second = root / "first", root / "second"
    t0 = time.perf_counter()
    run = [*entry_point(), "run", str(scenario), "--no-animation", "--csv", "--out"]
    for cmd in ([*run, str(first)], [*run, str(second), "--no-figures"]):
        proc = popen(cmd)
        out, err = proc.communicate(timeout=RUN_TIMEOUT_S)
        assert proc.returncode == 0, f"real run failed ({proc.returncode}):\n{err}\n{out}"
    return {
        "scenario": str(scenario),
        "first": str(first),
        "second": str(second),
        "seconds": time.perf_counter() - t0,
    }


@pytest.fixture(scope="session")
def real_runs(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """The straight-segment planar scenario, run twice in separate processes.

    Returns
    -------
    SimpleNamespace
        ``scenario`` (the TOML file), ``first`` (result folder with figures),
        ``second`` (result folder of the second process, no figures), ``seconds``
        (wall time of the pair). Tests must not write into these folders.
    """
    # Under xdist the base temp is per worker (popen-gw0, ...); its parent is the run's.
    common = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        common = common.parent
    root, done = common / "real-runs", common / "real-runs.json"
    with open(common / "real-runs.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.is_file():
            if root.exists():  # a worker that failed half-way: start again
                shutil.rmtree(root)
            root.mkdir()
            done.write_text(json.dumps(_run_pair(root)))
    data = json.loads(done.read_text())
    return SimpleNamespace(
        scenario=Path(data["scenario"]),
        first=Path(data["first"]),
        second=Path(data["second"]),
        seconds=data["seconds"],
    )
