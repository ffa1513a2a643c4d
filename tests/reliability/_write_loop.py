"""Harness of the SIGKILL test: write the same result folder over and over, until killed.

Usage: ``python _write_loop.py OUT N``. Version k = 1, 2, 3, ... of the results (N samples,
``t[0] == k``) goes through :func:`pathfollow.runner.write_results`, exactly as a run's.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pathfollow

sys.path.insert(0, str(Path(__file__).parent))
pathfollow.configure()  # before pathfollow's modules import equinox

from _relhelp import loop_version  # noqa: E402

from pathfollow.runner import write_results  # noqa: E402


def main() -> None:
    """Write versions 1, 2, 3, ... into ``sys.argv[1]`` forever."""
    out, n = Path(sys.argv[1]), int(sys.argv[2])
    marker = 1
    while True:
        write_results(loop_version(marker, n), out, figures=False, animation=False, csv=True)
        marker += 1


if __name__ == "__main__":
    main()
