"""The same scenario gives bit-identical results in two separate processes.

The first process compiles the closed loop, the second runs the program it stored.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest


@pytest.mark.slow
def test_two_processes_write_bit_identical_trajectories(real_runs: SimpleNamespace) -> None:
    first, second = real_runs.first, real_runs.second
    a = (first / "trajectory.npz").read_bytes()
    b = (second / "trajectory.npz").read_bytes()
    with np.load(first / "trajectory.npz") as f:
        assert f["t"].size >= 10 and np.all(np.isfinite(f["q"]))  # a real, non-empty run
    assert a == b
    assert (first / "trajectory.csv").read_bytes() == (second / "trajectory.csv").read_bytes()
    s1 = json.loads((first / "summary.json").read_text())
    s2 = json.loads((second / "summary.json").read_text())
    assert s1["files"]["trajectory.npz"] == s2["files"]["trajectory.npz"]
    timing = {"wall_time_s", "compile_time_s", "files"}
    assert {k: v for k, v in s1.items() if k not in timing} == {
        k: v for k, v in s2.items() if k not in timing
    }
