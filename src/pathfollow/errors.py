"""The one family of errors pathfollow raises on purpose.

Input errors name the offending field, the value and what would be valid; the CLI prints
them as one line and exits 2. Numerical failures say when (t) and where (u) they happened;
the CLI exits 1 and keeps the partial trajectory.
"""

from __future__ import annotations

from collections.abc import Sequence


class PathfollowError(Exception):
    """Base of every error pathfollow raises on purpose."""


class InputError(PathfollowError, ValueError):
    """Invalid input: a scenario field, a CLI flag or a constructor argument.

    Parameters
    ----------
    field
        Dotted name of the offending field, e.g. ``"path.degree"``.
    message
        What is wrong and what would be valid.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)


def not_found_error(
    field: str,
    kind: str,
    name: str,
    builtins: Sequence[str],
    *,
    relative_to: str | None = None,
) -> InputError:
    """The error for a name that is neither a built-in (scenario, sweep) nor a file.

    One wording wherever a name or a file is accepted: ``'NAME' is neither a built-in KIND
    (A, B, ...) nor an existing file [(relative to WHERE)][; did you mean 'A'?]``, the
    suggestion being the closest built-in name, if any is close.

    Parameters
    ----------
    field
        The field the error names (``"scenario"``, ``"base"``, ``"sweep"``).
    kind
        What the built-ins are (``"scenario"``, ``"sweep"``).
    name
        The name as given.
    builtins
        The built-in names, in the order the message lists them.
    relative_to
        Where a relative file name was looked up (``"the sweep file's folder"``).

    Returns
    -------
    InputError
        For the caller to raise.
    """
    import difflib

    near = difflib.get_close_matches(name, list(builtins), n=1)
    hint = f"; did you mean '{near[0]}'?" if near else ""
    where = f" (relative to {relative_to})" if relative_to else ""
    return InputError(
        field,
        f"'{name}' is neither a built-in {kind} ({', '.join(builtins)}) nor an existing "
        f"file{where}{hint}",
    )


class GeometryError(InputError):
    """A path whose geometry the chosen frame cannot handle (e.g. zero curvature under Frenet)."""


class Interrupted(BaseException):
    """A run stopped by SIGINT or SIGTERM (raised by the CLI's signal handlers).

    Not a :class:`KeyboardInterrupt`: typer turns that into a silent ``Exit(130)``, and
    libraries that catch it would hide the interruption. Being a ``BaseException``, it
    still unwinds every ``finally`` (temporary files are removed on the way out).

    Attributes
    ----------
    signum : int
        The signal.
    partial : object or None
        What the simulation had computed (a :class:`pathfollow.sim.solution.RawSolution`
        with status ``"interrupted"``), attached by the loop it interrupted.
    t : float or None
        Simulated time reached.
    saved : str or None
        Where the partial trajectory was written.
    """

    def __init__(self, signum: int) -> None:
        import signal

        self.signum = signum
        self.partial = None
        self.t: float | None = None
        self.saved: str | None = None
        super().__init__(signal.Signals(signum).name)


class NumericalError(PathfollowError, RuntimeError):
    """Numerical trouble during a run, located in time ``t`` and path parameter ``u``."""

    def __init__(self, message: str, t: float | None = None, u: float | None = None) -> None:
        self.t = t
        self.u = u
        where = []
        if t is not None:
            where.append(f"t = {t:.6g} s")
        if u is not None:
            where.append(f"u = {u:.6g}")
        super().__init__(f"{message} (at {', '.join(where)})" if where else message)
