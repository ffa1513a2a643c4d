"""The typer application object and the one place errors become exit codes."""

from __future__ import annotations

import sys
import traceback
from typing import Any

import typer

from pathfollow.errors import InputError, NumericalError, PathfollowError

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


def report(exc: BaseException, debug: bool) -> int:
    """Print ``exc`` as one line on stderr and return the exit code it maps to."""
    if debug:
        traceback.print_exception(exc)
    if isinstance(exc, KeyboardInterrupt):
        print("pathfollow: interrupted; earlier results are untouched", file=sys.stderr)
        return 130
    if isinstance(exc, typer.Exit):
        return int(exc.exit_code)
    if type(exc).__name__ == "NoArgsIsHelpError":
        print(_one_line(exc.format_message()), file=sys.stderr)  # type: ignore[attr-defined]
        return EXIT_INVALID
    if isinstance(exc, typer.TyperException):
        # Usage errors: unknown option, missing argument, bad flag value.
        print(f"error: {_one_line(exc.format_message())}", file=sys.stderr)
        return EXIT_INVALID
    if isinstance(exc, typer.Abort):
        print("pathfollow: aborted", file=sys.stderr)
        return 130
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
