"""``report.html`` of any folder (:func:`write_report`): a run's or a sweep's page, by
what the folder holds."""

from __future__ import annotations

import os
from pathlib import Path

from pathfollow import run_folder
from pathfollow.errors import InputError
from pathfollow.run_folder import SCENARIO_FILE
from pathfollow.viz.html_report.common import folder_kind
from pathfollow.viz.html_report.run_page import write_run_report
from pathfollow.viz.html_report.sweep_page import write_sweep_report


def write_report(folder: str | os.PathLike[str]) -> Path:
    """Write ``folder/report.html`` for a run folder or a sweep folder.

    Raises
    ------
    InputError
        ``folder`` is neither a run folder nor a sweep folder, or a run folder with a file
        missing (it names the file), or a run folder :func:`write_run_report` refuses
        (field ``DIR``).
    """
    kind = folder_kind(folder)
    if kind == "run":
        return write_run_report(folder)
    if kind == "sweep":
        return write_sweep_report(folder)
    f = Path(folder)
    what = "does not exist" if not f.exists() else "is not a folder" if not f.is_dir() else None
    run_files = ("summary.json", "trajectory.npz", "trajectory.partial.npz")
    if what is None and any((f / name).is_file() for name in (*run_files, SCENARIO_FILE)):
        # A run folder with a file missing: the reader names which one, and the fix.
        summary = run_folder.read_summary(f)
        run_folder.read_trajectory(f, summary)
    raise InputError(
        "DIR",
        f"'{f}' {what}"
        if what
        else f"'{f}' is neither a run folder (summary.json with trajectory.npz, from "
        "'pathfollow run') nor a sweep folder (sweep.json or rows/*.parquet, from "
        "'pathfollow sweep')",
    )
