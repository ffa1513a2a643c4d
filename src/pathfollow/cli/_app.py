"""The typer application object and the one place errors become exit codes.

Exit codes (docs/cli.md): 0 done, 1 the run failed, 2 invalid input or usage, 128 + signal
number when interrupted (130 for Ctrl-C, 143 for SIGTERM). Every error is one line on
stderr; ``--debug`` adds the traceback.
"""

from __future__ import annotations

import signal
import sys
import traceback
from typing import Any

import typer

from pathfollow.errors import InputError, Interrupted, NumericalError, PathfollowError

app = typer.Typer(
    name="pathfollow",
    help="Path following of B-spline curves by non-holonomic mobile manipulators.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)

STATE: dict[str, Any] = {"debug": False}

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def interrupted_message(signum: int, exc: Interrupted | None = None) -> str:
    """The one line printed when a run is interrupted by signal ``signum``."""
    name = signal.Signals(signum).name
    where = ""
    if exc is not None and exc.t is not None:
        where = f" at t = {exc.t:.6g} s"
    kept = f"; partial trajectory in {exc.saved}" if exc is not None and exc.saved else ""
    return (
        f"pathfollow: interrupted{where} ({name}){kept}; no result file was left "
        "half-written (each is its earlier version or a complete new one)"
    )


#: Signals the command's handler turned into :class:`Interrupted` (cli/__init__.py).
SIGNALLED: list[int] = []


def report(exc: BaseException, debug: bool) -> int:
    """Print ``exc`` as one line on stderr and return the exit code it maps to."""
    if debug:
        traceback.print_exception(exc)
    if isinstance(exc, Interrupted):
        print(interrupted_message(exc.signum, exc), file=sys.stderr)
        return 128 + exc.signum
    if isinstance(exc, KeyboardInterrupt):
        print(interrupted_message(signal.SIGINT), file=sys.stderr)
        return 128 + signal.SIGINT
    if SIGNALLED and not isinstance(exc, typer.Exit):
        # The signal arrived inside an import of an extension module, which turns any
        # exception raised there into its own (``ImportError: initialization failed``):
        # it is still the interruption, not an internal error.
        print(interrupted_message(SIGNALLED[0]), file=sys.stderr)
        return 128 + SIGNALLED[0]
    if isinstance(exc, typer.Exit):
        return int(exc.exit_code)
    if type(exc).__name__ == "NoArgsIsHelpError":
        # `pathfollow` alone: click printed the help (to stdout) when it built this error.
        # Asking what the tool does is not a mistake, hence exit 0.
        return EXIT_OK
    if isinstance(exc, typer.TyperException):
        # Usage errors: unknown option or command, missing argument, bad flag value.
        print(f"error: {_one_line(exc.format_message())}", file=sys.stderr)
        return EXIT_INVALID
    if isinstance(exc, typer.Abort):
        print("pathfollow: aborted", file=sys.stderr)
        return 128 + signal.SIGINT
    if isinstance(exc, InputError):
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_INVALID
    if isinstance(exc, NumericalError | PathfollowError):
        print(f"run failed: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_FAILED
    print(
        f"internal error: {type(exc).__name__}: {_one_line(str(exc))} "
        "(rerun with --debug for the traceback)",
        file=sys.stderr,
    )
    return EXIT_FAILED
