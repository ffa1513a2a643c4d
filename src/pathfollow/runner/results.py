"""Writing a run's result folder (docs/results.md): every file atomically, ``summary.json``
last with the SHA-256 of the others; the partial trajectory of an interrupted run.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from pathfollow.errors import PathfollowError
from pathfollow.run_folder import save_scenario
from pathfollow.runner.artefacts import _animation, _figures
from pathfollow.runner.assembly import Setup
from pathfollow.runner.execution import RunResult
from pathfollow.sim.io import write_json_atomic, write_npz_atomic, write_trajectory_csv
from pathfollow.sim.solution import RawSolution


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_results(
    result: RunResult,
    out_dir: str | os.PathLike[str],
    figures: bool = True,
    animation: bool = True,
    csv: bool = False,
) -> list[Path]:
    """Write the result folder (docs/results.md); ``summary.json`` last, every file atomically.

    ``figures``, ``animation`` and ``csv`` add the PNG figures, ``animation.gif`` and
    ``trajectory.csv`` (the trajectory as text: about 1 s per 40 000 samples, hence
    asked for) to ``trajectory.npz`` and ``summary.json``. The resolved scenario is saved
    as :data:`~pathfollow.run_folder.SCENARIO_FILE` (a URDF robot's file copied beside
    it), so that the folder describes its run (:mod:`pathfollow.run_folder`).

    Each file is written to a temporary name beside it and renamed into place, so an
    interrupted run (exception, Ctrl-C, SIGKILL) leaves every file either as it was or
    complete in its new version, never half-written. ``summary.json`` comes last and lists
    the files of this run with their SHA-256 (``files``), so a reader can tell whether
    the folder mixes two runs. A failed run writes ``trajectory.partial.npz`` and a summary
    with ``completed = false`` and leaves an earlier complete ``trajectory.npz`` untouched.

    Raises
    ------
    PathfollowError
        The folder cannot be written (disk full, permissions changed during the run).
    """
    out = Path(out_dir)
    written: list[Path] = []
    traj = result.trajectory
    try:
        out.mkdir(parents=True, exist_ok=True)
        scenario = getattr(result.setup, "scenario", None)
        if scenario is not None:
            # What the report rebuilds the run from: never a built-in of the same name.
            written += save_scenario(scenario, out)
        if result.completed:
            written.append(write_npz_atomic(out / "trajectory.npz", traj))
            if csv:
                written.append(
                    write_trajectory_csv(
                        out / "trajectory.csv", traj, labels=result.setup.controller.model.labels
                    )
                )
            plant = getattr(result.setup, "plant", None)
            records = plant.records() if plant is not None else {}
            if records:
                written.append(write_npz_atomic(out / "plant_contacts.npz", records))
            if figures:
                written += _figures(result, out / "figures")
            if animation:
                written += _animation(result, out / "animation.gif")
        else:
            written.append(write_npz_atomic(out / "trajectory.partial.npz", traj))
            if figures and len(traj["t"]) > 10:
                written += _figures(result, out / "figures-partial")
        files = {
            Path(os.path.relpath(p, out)).as_posix(): {
                "bytes": p.stat().st_size,
                "sha256": _sha256(p),
            }
            for p in map(Path, written)
        }
        written.append(write_json_atomic(out / "summary.json", {**result.summary, "files": files}))
    except OSError as exc:
        # One line naming the file, not a traceback: e.g. the disk filled up mid-run.
        where = exc.filename or out
        raise PathfollowError(
            f"cannot write the results to '{out}' ({where}: {exc.strerror or exc}); "
            "files already there are complete, earlier or new versions"
        ) from exc
    return written


def write_partial(raw: RawSolution, setup: Setup, folder: Path) -> Path:
    """Save the states an interrupted run reached as ``trajectory.partial.npz``.

    Only what the loop itself computed: ``t``, ``q``, ``z``, ``path_param`` (and for the
    digital controller ``controls``, ``zdot_ref``) up to the last finite sample; the
    derived outputs would need another compiled evaluation, which an interrupted process
    should not start.
    """
    finite = np.all(np.isfinite(raw.ys), axis=1)
    n = int(np.argmin(finite)) if not finite.all() else finite.size
    n_q, n_z = setup.controller.model.n_q, setup.controller.model.n_z
    arrays = {
        "t": raw.ts[:n],
        "q": raw.ys[:n, :n_q],
        "z": raw.ys[:n, n_q : n_q + n_z],
        "path_param": raw.ys[:n, n_q + n_z],
    }
    if raw.controls is not None:
        arrays["controls"] = raw.controls[:n]
        arrays["zdot_ref"] = raw.zdot_ref[:n]
    folder.mkdir(parents=True, exist_ok=True)
    return write_npz_atomic(folder / "trajectory.partial.npz", arrays)
