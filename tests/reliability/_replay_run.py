"""Harness of the interruption tests: the real ``pathfollow`` CLI without the compile.

Usage: ``python _replay_run.py SOURCE -- ARGS...``. Runs ``pathfollow.cli.main(ARGS)``
with :func:`pathfollow.runner.run_setup` replaced, where ``run_scenario`` looks it up
(:mod:`pathfollow.runner.pipeline`), by a replay of the finished run in SOURCE (its
trajectory with ``d`` shifted by 1 m, so the new files differ from the old ones).
Everything else (validation, set-up, result and figure writing, signal handling, exit
codes) is the real code path; only the minutes-long compilation is skipped.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import pathfollow

pathfollow.configure()  # before pathfollow's modules import equinox

from pathfollow import runner  # noqa: E402
from pathfollow.cli import main  # noqa: E402


def replayed_trajectory(source: Path) -> dict[str, np.ndarray]:
    """The trajectory the replay writes: SOURCE's with ``d`` shifted by 1."""
    with np.load(source / "trajectory.npz") as f:
        traj = {k: f[k] for k in f.files}
    traj["d"] = traj["d"] + 1.0
    return traj


def _replay(source: Path) -> Any:
    traj = replayed_trajectory(source)
    summary = json.loads((source / "summary.json").read_text())
    summary.pop("files", None)
    summary["replayed"] = True

    def simulate(setup: runner.Setup) -> runner.RunResult:
        return runner.RunResult(setup, traj, summary, None)  # type: ignore[arg-type]

    return simulate


if __name__ == "__main__":
    sep = sys.argv.index("--")
    runner.pipeline.run_setup = _replay(Path(sys.argv[1]))
    main(sys.argv[sep + 1 :])
