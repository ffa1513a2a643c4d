"""Test-session set-up: float64 JAX and the persistent compilation cache."""

from __future__ import annotations

from pathfollow import _jax

# Compiled closed loops are reused across test modules and across test sessions.
_jax.enable_compilation_cache()
