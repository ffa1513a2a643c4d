"""Progress of a run, reported by the host between compiled calls.

The host drivers call :func:`report` after each segment of the continuous loop and each
chunk of the digital one (no host callbacks inside compiled code, which would keep the
programs out of the persistent cache). What happens with it is set by
:func:`progress_sink`: by default nothing, in the CLI a rich progress bar.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import numpy as np

_SINK: list[Callable[[float], None] | None] = [None]


def report(fraction: float) -> None:
    """Forward a progress fraction in [0, 1] to the current sink (host side)."""
    sink = _SINK[0]
    if sink is not None:
        sink(float(np.asarray(fraction).max()))


@contextlib.contextmanager
def progress_sink(sink: Callable[[float], None] | None) -> Iterator[None]:
    """Within the block, progress fractions of compiled runs go to ``sink``."""
    previous = _SINK[0]
    _SINK[0] = sink
    try:
        yield
    finally:
        _SINK[0] = previous
