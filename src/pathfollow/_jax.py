"""JAX set-up for pathfollow, applied only on request: :func:`configure`.

Importing pathfollow changes nothing in JAX, XLA or equinox: a host program with a GPU,
or another JAX user in the same process, keeps its own settings. Programs that run
pathfollow's simulations call :func:`pathfollow.configure` once, first; the console
command, the test suite and the benchmarks do.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from pathlib import Path

from pathfollow.errors import InputError, PathfollowError

# XLA reads its flags when the CPU backend starts, i.e. at the first computation.
_XLA_FLAGS = (
    # XLA:CPU's multi-threaded Eigen pool can wedge when a large vmapped computation is
    # materialised (every worker parked in WaitForWork, the caller blocked for ever; seen
    # here on jaxlib 0.10.2 in the trajectory evaluation, and reported upstream by others).
    "--xla_cpu_multi_thread_eigen=false",
    # The closed loop is hundreds of tiny fused kernels per evaluation; jaxlib 0.10's new
    # fusion emitters make each of them costlier: with the classic emitter the law
    # evaluates 2.5x faster and the paper-k4 solve takes 40 % less time, the results
    # agreeing to rounding (benchmarks/README.md, section 11).
    "--xla_cpu_use_fusion_emitters=false",
)
_ON_ERROR_VALUES = ("raise", "nan", "off", "breakpoint")


def configure(
    *,
    cpu_only: bool = True,
    one_core: bool | int = False,
    compilation_cache: bool | str | os.PathLike[str] = False,
    async_dispatch: bool = False,
    on_error: str | None = None,
) -> None:
    """Set up JAX (and equinox) the way pathfollow's simulations need; call it first.

    Turns on float64 (the controller's errors live near 1e-10; in float32 they would be
    rounding noise), keeps XLA:CPU off its multi-threaded Eigen pool (which can hang in
    large vmapped evaluations) and on its classic fusion emitter (2.5x faster on the
    closed loop's many tiny kernels; an ``XLA_FLAGS`` value of the host's own for either
    flag is kept), and by default selects synchronous dispatch on the CPU
    and the CPU platform only. Calling it again with the same arguments changes nothing.

    Parameters
    ----------
    cpu_only
        Run JAX on the CPU (``jax_platforms = "cpu"``, or ``$JAX_PLATFORMS`` when set).
        False leaves the platform choice to JAX (and to the host program).
    one_core
        Confine the process to one CPU core (:func:`use_one_core`): True for the core it
        runs on now, an int to pick one of the allowed cores (parallel test workers).
        Only worth it in a process that does nothing but pathfollow's runs.
    compilation_cache
        Turn on JAX's persistent compilation cache (:func:`enable_compilation_cache`):
        True for the default folder, or a folder.
    async_dispatch
        JAX's asynchronous CPU dispatch. Off by default: the compiled loops are long
        single computations, so nothing is lost, and it removes the dispatch thread from
        the runtime hang described above.
    on_error
        What equinox's runtime checks (inside diffrax) do when they fail: ``"nan"``,
        ``"raise"``, ``"off"`` or ``"breakpoint"``; default ``$EQX_ON_ERROR`` if set,
        else ``"nan"``. Under ``"raise"`` the checks become host callbacks, and JAX never
        writes a program with host callbacks to the persistent cache, so the closed loop
        would recompile in every process; pathfollow validates its inputs before they
        reach a compiled loop, and a failed internal check turning the output into NaN
        is reported as a diverged run.

    Warns
    -----
    RuntimeWarning
        When JAX's backend has already started (something was computed) and a setting
        that XLA reads at start-up would have to change: the XLA flag, the platform,
        the dispatch mode or the core affinity then take effect only in a new process
        (the environment is still updated, for child processes). Also when equinox was
        imported before and ``on_error`` cannot be applied to it (see Notes).

    Raises
    ------
    InputError
        ``on_error`` is not one of the values above.

    Notes
    -----
    Float64 applies to arrays created afterwards; arrays made before keep their dtype.
    Equinox reads ``EQX_ON_ERROR`` when it is imported (``import pathfollow`` alone does
    not import it). If it was imported before, the value is also written into equinox's
    module state (``equinox._errors.EQX_ON_ERROR``, read whenever a check is traced);
    functions traced before keep their old behaviour, and ``"breakpoint"`` needs the
    variable set before equinox is imported. Programs that need certainty set
    ``EQX_ON_ERROR`` in the environment, or call this before importing equinox.
    """
    if on_error is not None and on_error not in _ON_ERROR_VALUES:
        raise InputError(
            "on_error", f"must be one of {', '.join(_ON_ERROR_VALUES)}; got {on_error!r}"
        )
    started = _backend_started()
    late: list[str] = []

    for flag in _XLA_FLAGS:
        flags = os.environ.get("XLA_FLAGS", "")
        # A value the user set for the same flag is theirs to keep.
        if not any(f.split("=")[0] == flag.split("=")[0] for f in flags.split()):
            os.environ["XLA_FLAGS"] = f"{flags} {flag}".strip()
            late.append(f"XLA_FLAGS {flag}")

    effective = on_error or os.environ.get("EQX_ON_ERROR") or "nan"
    os.environ["EQX_ON_ERROR"] = effective
    _equinox_on_error(effective)

    import jax

    jax.config.update("jax_enable_x64", True)
    if jax.config.read("jax_cpu_enable_async_dispatch") != async_dispatch:
        jax.config.update("jax_cpu_enable_async_dispatch", async_dispatch)
        late.append(f"jax_cpu_enable_async_dispatch={async_dispatch}")
    if cpu_only:
        platforms = os.environ.get("JAX_PLATFORMS") or "cpu"
        if jax.config.jax_platforms != platforms:
            jax.config.update("jax_platforms", platforms)
            late.append(f"jax_platforms={platforms}")
    if one_core is not False and _can_confine():
        if started:
            # A pool sized for every core, squeezed onto one, is slower than either.
            late.append("one_core (not applied)")
        else:
            use_one_core(None if one_core is True else int(one_core))
    if started and late:
        warnings.warn(
            "pathfollow.configure() was called after JAX's backend started, so "
            f"{', '.join(late)} cannot take effect in this process; call it before the "
            "first JAX computation",
            RuntimeWarning,
            stacklevel=2,
        )
    if compilation_cache is not False:
        enable_compilation_cache(None if compilation_cache is True else compilation_cache)


def require_x64() -> None:
    """Refuse to compute in float32: raise unless :func:`configure` turned float64 on.

    Raises
    ------
    PathfollowError
        JAX's float64 is off.
    """
    import jax

    if not jax.config.jax_enable_x64:
        raise PathfollowError("call pathfollow.configure() first (JAX float64 is off)")


def _backend_started() -> bool:
    """Whether JAX has started a backend (XLA has read its flags) in this process."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except (ImportError, AttributeError):  # private API: if it moves, do not guess
        return False


def _equinox_on_error(value: str) -> None:
    """Apply ``value`` to an equinox imported before ``EQX_ON_ERROR`` was set."""
    errors = sys.modules.get("equinox._errors")
    if errors is None:
        return  # equinox will read the environment when it is imported
    current = getattr(errors, "EQX_ON_ERROR", None)
    if current == value:
        return
    if current is None or value == "breakpoint":
        warnings.warn(
            f"equinox was imported before EQX_ON_ERROR={value} was set and cannot be "
            "switched now; set EQX_ON_ERROR in the environment, or call "
            "pathfollow.configure() before importing equinox",
            RuntimeWarning,
            stacklevel=3,
        )
        return
    # Read by equinox each time a runtime check is traced (equinox 0.13).
    errors.EQX_ON_ERROR = value
    config = sys.modules.get("equinox._config")
    if config is not None and hasattr(config, "EQX_ON_ERROR"):
        config.EQX_ON_ERROR = value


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
    import jax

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
    if not _can_confine():
        return False
    cpus = os.sched_getaffinity(0)
    core = sorted(cpus)[index % len(cpus)] if index is not None else _current_cpu(cpus)
    _CORES_BEFORE.setdefault("cores", frozenset(cpus))
    os.sched_setaffinity(0, {core})
    return True


_CORES_BEFORE: dict[str, frozenset[int]] = {}


def widen_affinity() -> None:
    """Undo an inherited one-core confinement (before starting worker processes, or in a
    worker started by a confined process).

    A process confined by :func:`use_one_core` passes its one-core mask to the processes
    it starts, which would all share that core. The kernel intersects the request with
    the cores the cgroup allows, so asking for every core gives back what the process may
    use. ``PATHFOLLOW_ONE_CORE=0`` (no confinement anywhere) leaves the mask alone.
    """
    if hasattr(os, "sched_setaffinity") and os.environ.get("PATHFOLLOW_ONE_CORE", "1") != "0":
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, range(os.cpu_count() or 1))


def allowed_cores() -> frozenset[int]:
    """The cores this process may run on, as before :func:`use_one_core` confined it (so a
    helper process can take the others)."""
    if not hasattr(os, "sched_getaffinity"):
        return frozenset({0})
    return _CORES_BEFORE.get("cores") or frozenset(os.sched_getaffinity(0))


def _can_confine() -> bool:
    """Whether :func:`use_one_core` would change anything (allowed, more than one core)."""
    if os.environ.get("PATHFOLLOW_ONE_CORE", "1") == "0" or not hasattr(os, "sched_setaffinity"):
        return False
    return len(os.sched_getaffinity(0)) > 1


def _current_cpu(allowed: set[int]) -> int:
    """The core the kernel's scheduler has us on now (so parallel runs spread out)."""
    try:
        # Field 39 of /proc/self/stat; the command name (field 2) may contain spaces.
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        cpu = int(fields[36])
    except (OSError, IndexError, ValueError):
        return min(allowed)
    return cpu if cpu in allowed else min(allowed)
