"""JAX set-up shared by the whole package: float64 everywhere, a persistent compile cache."""

from __future__ import annotations

import os
from pathlib import Path

# XLA:CPU's multi-threaded Eigen pool can wedge when a large vmapped computation is
# materialised (every worker parked in WaitForWork, the caller blocked for ever; seen here
# on jaxlib 0.10.2 in the trajectory evaluation, and reported upstream by others). The
# flag must be in place before the CPU backend starts, i.e. before the first computation.
_FLAG = "--xla_cpu_multi_thread_eigen=false"
if _FLAG not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _FLAG).strip()

import jax  # noqa: E402

# Float64 must be on before any array is created: the controller's errors live near 1e-10.
jax.config.update("jax_enable_x64", True)
# Synchronous CPU execution: the compiled loops are long single computations, so nothing
# is lost, and it removes the dispatch thread from the runtime hang described above.
jax.config.update("jax_cpu_enable_async_dispatch", False)
jax.config.update("jax_platforms", os.environ.get("JAX_PLATFORMS", "cpu") or "cpu")


def enable_compilation_cache(directory: str | os.PathLike[str] | None = None) -> Path:
    """Turn on JAX's persistent compilation cache so a second process skips compilation.

    Parameters
    ----------
    directory
        Where compiled executables are kept. Default: ``$PATHFOLLOW_CACHE`` or
        ``~/.cache/pathfollow/jax``.

    Returns
    -------
    Path
        The cache directory in use.
    """
    path = Path(
        directory
        or os.environ.get("PATHFOLLOW_CACHE")
        or Path.home() / ".cache" / "pathfollow" / "jax"
    )
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
