"""The benchmarks' regression check (benchmarks/regression.py) fails a 2x slower solve."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_SPEC = importlib.util.spec_from_file_location(
    "bench_regression", Path(__file__).resolve().parents[1] / "benchmarks" / "regression.py"
)
regression = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(regression)

MACHINE = {"cpu_model": "Test CPU", "date": "2026-12-18", "git_commit": "abc", "git_dirty": False}


def test_record_then_check_within_and_over_the_limit(tmp_path):
    path = tmp_path / "baseline.json"
    ratio, message, failed = regression.check(1.0, MACHINE, path)
    assert ratio is None and not failed and "--record-baseline" in message
    regression.record(1.5, MACHINE, path)
    ratio, message, failed = regression.check(2.9, MACHINE, path)
    assert not failed and abs(ratio - 2.9 / 1.5) < 1e-12
    ratio, message, failed = regression.check(3.1, MACHINE, path)
    assert failed and message.startswith("REGRESSION") and "1.50 s" in message
    other = {**MACHINE, "cpu_model": "Another CPU"}
    assert regression.check(10.0, other, path)[2] is False  # no baseline for that CPU
