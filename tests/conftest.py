"""Test-session set-up: pathfollow's JAX configuration and the persistent compilation cache."""

from __future__ import annotations

import os

import pathfollow
from pathfollow._jax import widen_affinity

# As the console command does: float64 on the CPU, and one core so XLA:CPU's pool has one
# worker (see pathfollow._jax.use_one_core); pytest-xdist workers (gw0, gw1, ...) take one
# core each. Compiled closed loops are reused across test modules and test sessions.
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if _worker.startswith("gw"):
    # The controlling pytest process confined itself (below) before starting the workers,
    # which inherit its one core: widen first, so that each worker takes a core of its own.
    widen_affinity()
pathfollow.configure(
    one_core=int(_worker[2:]) if _worker.startswith("gw") else True, compilation_cache=True
)


def pytest_collection_modifyitems(config, items):
    """Slow (closed-loop) modules first, so parallel workers do not end with one long file."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
