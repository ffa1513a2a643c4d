"""Test-session set-up: float64 JAX and the persistent compilation cache."""

from __future__ import annotations

import os

from pathfollow import _jax

# As the console command does: one core, so XLA:CPU's pool has one worker (see use_one_core).
# pytest-xdist workers (gw0, gw1, ...) take one core each.
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
_jax.use_one_core(int(_worker[2:]) if _worker.startswith("gw") else None)
# Compiled closed loops are reused across test modules and across test sessions.
_jax.enable_compilation_cache()


def pytest_collection_modifyitems(config, items):
    """Slow (closed-loop) modules first, so parallel workers do not end with one long file."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
