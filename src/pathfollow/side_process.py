"""Independent stages of a long command on the other core: a second process beside this one.

Every compiled closed loop runs on one core (:func:`pathfollow._jax.use_one_core`: on
a 2-core machine XLA:CPU's hand-offs between cores cost about as much as the work), so
a command that runs several independent studies one after another leaves the other
cores idle. :class:`SideProcess` runs some of them in one helper process (started with
``spawn``, confined to a core of its own, sharing the compilation cache) while the main
process goes on. With a single usable core, or ``PATHFOLLOW_SIDE_PROCESS=0``, the stages
run in this process instead, in the order their results are asked for, as before.

Each stage is a module-level function whose arguments and result pickle; results are the
same as in-process, bit for bit (same programs, one core each).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable
from typing import Any


def _start_helper(cores: list[int], cache: str | None) -> None:
    """Initializer of the helper: its own core, the main process's JAX set-up."""
    # Ctrl-C goes to the whole process group; the main process decides and ends us.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(OSError, AttributeError):
        os.sched_setaffinity(0, set(cores))
    from pathfollow._jax import configure

    configure(one_core=True, compilation_cache=cache or False)


class _Deferred:
    def __init__(self, fn: Callable[..., Any], args: tuple) -> None:
        self._fn, self._args = fn, args

    def get(self) -> Any:
        return self._fn(*self._args)


class SideProcess:
    """A context manager: ``submit(fn, *args)`` now, ``.get()`` the result later.

    Leaving the block ends the helper (terminating it if a stage is still running, e.g.
    after an error or an interruption in the main process).
    """

    def __init__(self) -> None:
        self._pool = None
        self.parallel = False

    def __enter__(self) -> SideProcess:
        import jax

        from pathfollow._jax import allowed_cores

        here = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
        others = sorted(allowed_cores() - set(here))
        if os.environ.get("PATHFOLLOW_SIDE_PROCESS", "1") == "0" or not others:
            return self
        cache = jax.config.jax_compilation_cache_dir
        ctx = multiprocessing.get_context("spawn")
        self._pool = ctx.Pool(1, initializer=_start_helper, initargs=(others, cache))
        self.parallel = True
        return self

    def submit(self, fn: Callable[..., Any], *args: Any):
        """Start ``fn(*args)`` in the helper (or defer it); returns an object with ``get()``."""
        if self._pool is None:
            return _Deferred(fn, args)
        return self._pool.apply_async(fn, args)

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._pool is None:
            return
        if exc_type is None:
            self._pool.close()
        else:
            self._pool.terminate()
        self._pool.join()
