"""Run a long compiled call so that SIGINT and SIGTERM still take effect within a second.

Python runs signal handlers in the main thread between bytecodes; while the main thread
is inside a C++ call (XLA compiling a closed loop for tens of seconds, or running a long
chunk of it) a handler waits until the call returns. :func:`call` runs the work in a
helper thread and waits for it in short slices, so the main thread can take the signal
at once. The work itself is not cancelled (XLA cannot be), so a caller that stops on the
signal must end the process soon after (the CLI does, after saving what it has).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

from pathfollow.errors import Interrupted

T = TypeVar("T")

#: Signals a handler turned into :class:`Interrupted` that nobody has taken in hand yet.
_PENDING: list[int] = []


def note_signal(signum: int) -> None:
    """Record a signal whose handler is about to raise :class:`Interrupted`.

    The raise can be lost: Python ignores exceptions raised while it runs a garbage
    collector or ``__del__`` callback (it prints "Exception ignored in ..."), and a run
    would then go on as if nothing happened. Until :func:`taken` is called, the next
    :func:`raise_if_signalled` raises it again.
    """
    _PENDING.append(signum)


def taken() -> None:
    """The interruption reached code that handles it (writes a partial, reports it)."""
    _PENDING.clear()


def raise_if_signalled() -> None:
    """Raise :class:`Interrupted` for a signal whose first raise was lost.

    Called where a run can stop cleanly: before each compiled call and each result file.
    """
    if _PENDING:
        raise Interrupted(_PENDING[0])


#: How often the waiting main thread wakes up to let a signal handler run (s).
POLL_S = 0.05


def call(fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)``, interruptible by signal handlers of the main thread.

    Off the main thread (a worker of a thread pool) it is a plain call.
    """
    raise_if_signalled()
    if threading.current_thread() is not threading.main_thread():
        return fn(*args)
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["out"] = fn(*args)
        except BaseException as exc:  # re-raised in the caller's thread
            box["err"] = exc

    worker = threading.Thread(target=target, name="pathfollow-compiled-call", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(POLL_S)
    if "err" in box:
        raise box["err"]
    return box["out"]
