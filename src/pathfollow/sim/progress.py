"""Progress of a compiled run, reported from inside the loop to the host.

The compiled loops call :func:`report` through host callbacks (diffrax's progress-meter
machinery for the continuous run, ``jax.debug.callback`` for the digital one). What the
host does with it is set by :func:`progress_sink`: by default nothing, in the CLI a rich
progress bar. The sink is plain Python state, so changing it never recompiles anything.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import diffrax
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


class SinkProgressMeter(diffrax.TextProgressMeter):
    """diffrax progress meter that reports to :func:`report` instead of printing."""

    @staticmethod
    def _init_bar() -> list[float]:
        report(0.0)
        return [0.0]

    @staticmethod
    def _step_bar(bar: list[float], progress: float) -> None:
        bar[0] = float(np.asarray(progress).max())
        report(bar[0])

    @staticmethod
    def _close_bar(bar: list[float]) -> None:
        report(1.0)
