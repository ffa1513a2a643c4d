"""Helpers of the DDS tests: a domain id no other test (or test run) shares."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

_NEXT = [0]


def domain_id() -> int:
    """A DDS domain id unique to this call within the process, spread by the pid so that
    two test runs on the machine at the same time do not meet (100..227)."""
    _NEXT[0] += 1
    return 100 + (os.getpid() * 7 + _NEXT[0]) % 128


def popen(args: list[str], log_dir: Path) -> subprocess.Popen[str]:
    """Start a pathfollow command with CPU-only JAX, its output into a file.

    A file, not a pipe: a pipe nobody reads while the process runs fills at 64 kB and then
    blocks the process mid-sample (a real-time loop would stop for no reason of its own);
    :func:`output` reads the file at any time, also after a kill. No ``preexec_fn``
    (unlike the reliability tests' helper): with one, the child is forked through Python's
    fork hooks, which JAX (already running in the test process) warns about. The commands
    here take SIGINT and SIGTERM over themselves.
    """
    # PYTHONFAULTHANDLER: a process that hangs can be made to print where (SIGABRT).
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1", "PYTHONFAULTHANDLER": "1"}
    fd, name = tempfile.mkstemp(prefix=f"{Path(args[-1]).name}-", suffix=".log", dir=log_dir)
    os.close(fd)
    path = Path(name)
    with path.open("w") as log:
        proc = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    proc.log_path = path  # type: ignore[attr-defined]
    return proc


def output(proc: subprocess.Popen[str]) -> str:
    """Everything ``proc`` (started by :func:`popen`) printed so far, stdout and stderr."""
    return proc.log_path.read_text(errors="replace")  # type: ignore[attr-defined]


def entry_point() -> list[str]:
    """The installed ``pathfollow`` console script (or the module, if not installed)."""
    script = Path(sys.executable).parent / "pathfollow"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from pathfollow.cli import main; main()"]
