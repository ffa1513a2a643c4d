"""Fixtures of the reliability tests.

``real_runs`` is the only place the closed loop runs for real: two processes simulate the
same short scenario side by side (two cores, one compilation each). Every slow test
shares them.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest
from _relhelp import PLANAR_STRAIGHT, entry_point, popen, write_scenario

RUN_TIMEOUT_S = 900


@pytest.fixture(scope="session")
def real_runs(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """The straight-segment planar scenario, run twice in separate processes.

    Returns
    -------
    SimpleNamespace
        ``scenario`` (the TOML file), ``first`` (result folder with figures),
        ``second`` (result folder of the second process, no figures), ``seconds``
        (wall time of the pair).
    """
    root = tmp_path_factory.mktemp("real-runs")
    scenario = write_scenario(root, PLANAR_STRAIGHT, "planar-straight.toml")
    first, second = root / "first", root / "second"
    t0 = time.perf_counter()
    run = [*entry_point(), "run", str(scenario), "--no-animation", "--out"]
    procs = [popen([*run, str(first)]), popen([*run, str(second), "--no-figures"])]
    for proc in procs:
        out, err = proc.communicate(timeout=RUN_TIMEOUT_S)
        assert proc.returncode == 0, f"real run failed ({proc.returncode}):\n{err}\n{out}"
    return SimpleNamespace(
        scenario=scenario, first=first, second=second, seconds=time.perf_counter() - t0
    )
