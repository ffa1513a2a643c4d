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

# Equinox's runtime checks (inside diffrax) become host callbacks under the default
# "raise", and JAX never writes a program with host callbacks to the persistent cache: the
# closed loop would recompile in every process. Our inputs are validated before they reach
# a compiled loop, so a failed internal check turning its output into NaN (reported as a
# diverged run) is enough. Read by equinox at import, hence set here, first.
os.environ.setdefault("EQX_ON_ERROR", "nan")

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


def use_one_core(index: int | None = None) -> bool:
    """Confine this process to one CPU core, before JAX starts its CPU backend.

    The closed loop is a long chain of tiny kernels. XLA:CPU sizes its worker pool by the
    cores the process may use and hands the kernels between the workers; on a 2-core
    machine the cross-core hand-offs cost about as much as the work. Confined to one core
    (so the pool has one worker), the paper-k4 solve takes about half the wall time and
    varies far less (benchmarks/README.md). Must run before the first JAX computation;
    ``PATHFOLLOW_ONE_CORE=0`` leaves the affinity alone.

    Parameters
    ----------
    index
        Which of the allowed cores (modulo their number), for processes started side by
        side (test workers); default: the core the process is running on now.

    Returns
    -------
    bool
        True if the affinity was changed.
    """
    if os.environ.get("PATHFOLLOW_ONE_CORE", "1") == "0" or not hasattr(os, "sched_setaffinity"):
        return False
    cpus = os.sched_getaffinity(0)
    if len(cpus) <= 1:
        return False
    core = sorted(cpus)[index % len(cpus)] if index is not None else _current_cpu(cpus)
    os.sched_setaffinity(0, {core})
    return True


def _current_cpu(allowed: set[int]) -> int:
    """The core the kernel's scheduler has us on now (so parallel runs spread out)."""
    try:
        # Field 39 of /proc/self/stat; the command name (field 2) may contain spaces.
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        cpu = int(fields[36])
    except (OSError, IndexError, ValueError):
        return min(allowed)
    return cpu if cpu in allowed else min(allowed)
