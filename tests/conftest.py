"""Test-session set-up: float64 JAX and the persistent compilation cache."""

from __future__ import annotations

from pathfollow import _jax

# As the console command does: one core, so XLA:CPU's pool has one worker (see use_one_core).
_jax.use_one_core()
# Compiled closed loops are reused across test modules and across test sessions.
_jax.enable_compilation_cache()
