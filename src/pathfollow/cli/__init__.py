"""The ``pathfollow`` command line (design.md, "Command line").

Exit codes: 0 done, 1 the run failed (numerical trouble), 2 invalid input. Errors are one
line on stderr; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import sys

import typer

# Each command lives in its own module and registers itself on import.
from pathfollow.cli import _app, path_cmd, robot_cmd, run_cmd  # noqa: F401
from pathfollow.cli._app import app


def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the app, turning pathfollow's errors into exit codes."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    if debug:
        args.remove("--debug")
    _app.STATE["debug"] = debug
    try:
        app(args=args, prog_name="pathfollow", standalone_mode=False)
    except SystemExit as exc:  # typer/click exit paths
        raise SystemExit(exc.code) from None
    except BaseException as exc:
        raise SystemExit(_app.report(exc, debug)) from None
    raise SystemExit(0)


__all__ = ["app", "main", "typer"]
