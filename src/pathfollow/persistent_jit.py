"""Compiled programs kept across processes: ``jax.export`` beside the compilation cache.

JAX's persistent compilation cache saves XLA's work, but every new process still traces
the Python code into a program before it can even look the program up (about 5 s for the
continuous closed loop, where diffrax's solver is traced). :func:`persistent_jit` keeps
the traced program too: the first process that builds a program exports it
(``jax.export``, StableHLO with its calling convention) into
``<compilation cache>/exported/``; later processes deserialize it in milliseconds, and
its compilation is then found in the compilation cache.

A program is keyed by everything that decides what tracing would produce: the function,
the structure and the non-array values of its arguments (equinox's ``filter_jit``
split: arrays are inputs, everything else is baked into the program), the shapes and
dtypes of the arrays, the versions of the libraries that trace it, equinox's error mode,
and a fingerprint of pathfollow's own source (an edited law is a new program). Arguments
that cannot be keyed reliably (a non-array value whose ``repr`` holds a memory address)
and programs that cannot be exported are run by ``filter_jit`` as before, in which case
nothing is stored.

Without the compilation cache (:func:`pathfollow.enable_compilation_cache`) nothing is
stored either: the wrapped function is ``equinox.filter_jit`` of itself.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import shutil
import sys
import threading
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

import equinox as eqx
import jax

from pathfollow.sim.io import write_with_atomic

#: Libraries whose version changes what a program traces to.
_TRACING_LIBRARIES = ("jax", "jaxlib", "equinox", "diffrax", "lineax", "optimistix")
_LOCK = threading.Lock()


@functools.cache
def _environment_fingerprint() -> str:
    """Library versions and pathfollow's source, hashed once per process."""
    h = hashlib.sha256()
    for name in _TRACING_LIBRARIES:
        try:
            h.update(f"{name}={metadata.version(name)};".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{name}=none;".encode())
    package = Path(__file__).resolve().parent
    for path in sorted(package.rglob("*.py")):
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _store_directory() -> Path | None:
    """``<compilation cache>/exported/<fingerprint>``, or None when the cache is off.

    One folder per environment fingerprint: a new one (another pathfollow, an edited
    source, new libraries) replaces the others, whose programs no process of this
    installation can use any more.
    """
    cache = jax.config.jax_compilation_cache_dir
    return _fingerprint_folder(Path(cache) / "exported") if cache else None


def _fingerprint_folder(root: Path) -> Path:
    here = root / _environment_fingerprint()[:16]
    if not here.is_dir():
        with contextlib.suppress(OSError):
            here.mkdir(parents=True, exist_ok=True)
            for other in root.iterdir():
                if other != here and other.is_dir():
                    shutil.rmtree(other, ignore_errors=True)
    return here


def _spec(leaf: Any) -> jax.ShapeDtypeStruct:
    aval = jax.typeof(leaf) if isinstance(leaf, jax.Array) else None
    weak = bool(getattr(aval, "weak_type", False))
    return jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, weak_type=weak)


def _key(fn: Callable, static: Any, specs: list[jax.ShapeDtypeStruct]) -> str | None:
    """The program's name in the store, or None when ``static`` cannot be keyed."""
    leaves, treedef = jax.tree_util.tree_flatten(static)
    text = "|".join(
        [
            f"{fn.__module__}.{fn.__qualname__}",
            str(treedef),
            *(f"{type(v).__qualname__}:{v!r}" for v in leaves),
            *(f"{s.shape}{s.dtype}{int(s.weak_type)}" for s in specs),
            f"x64={jax.config.jax_enable_x64}",
            f"eqx_on_error={os.environ.get('EQX_ON_ERROR', '')}",
        ]
    )
    key = hashlib.sha256(text.encode()).hexdigest()[:32]
    _log_program(fn, key, text)
    if " at 0x" in text:
        # A function or object keyed by its address: the same value in the next process
        # would get another name, and another with the same address could collide.
        return None
    return key


def _log_program(fn: Callable, key: str, text: str) -> None:
    """Append which program a process asked for to ``$PATHFOLLOW_PROGRAM_LOG`` (if set).

    A diagnostic of compilation sharing: one line per program key and asking test or
    command, and the key's full text beside it (``<log>.keys/<key>``), so that two keys
    of one function can be compared.
    """
    log = os.environ.get("PATHFOLLOW_PROGRAM_LOG")
    if not log:
        return
    who = os.environ.get("PYTEST_CURRENT_TEST", " ".join(sys.argv)).split(" (")[0]
    keys = Path(f"{log}.keys")
    with contextlib.suppress(OSError):
        keys.mkdir(parents=True, exist_ok=True)
        (keys / key).write_text(text)
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"{fn.__name__} {key} {who}\n")


def _load_or_export(
    fn: Callable, static: Any, treedef: Any, specs: list[jax.ShapeDtypeStruct], path: Path
) -> Callable | None:
    """The exported program as a jitted call over the flat array inputs."""
    exported = None
    if path.is_file():
        try:
            exported = jax.export.deserialize(bytearray(path.read_bytes()))
        except Exception:
            path.unlink(missing_ok=True)
    if exported is None:

        def flat(*arrays):
            args = eqx.combine(jax.tree_util.tree_unflatten(treedef, arrays), static)
            return fn(*args)

        try:
            exported = jax.export.export(jax.jit(flat))(*specs)
            data = exported.serialize()
        except Exception:
            return None
        # A read-only or full cache: the program still runs, unstored.
        with contextlib.suppress(OSError):
            write_with_atomic(path, lambda fh: fh.write(bytes(data)))

    def call(*arrays):
        return exported.call(*arrays)

    # Named after the function, as filter_jit's program was: XLA's cache entries and
    # compile logs then say what they hold (jit__segment_impl-..., not jit_call-...).
    call.__name__ = call.__qualname__ = fn.__name__
    # Inputs placed on one device whatever they come as: without it, a call with fresh
    # (uncommitted) arrays and the next with the previous call's (committed) outputs are
    # two programs to XLA, and a loop of chunks compiled its chunk twice.
    return jax.jit(call, in_shardings=jax.sharding.SingleDeviceSharding(jax.devices()[0]))


def persistent_jit(fn: Callable) -> Callable:
    """``equinox.filter_jit(fn)`` whose traced program is kept across processes.

    ``fn`` takes positional arguments only (pytrees of arrays and static values) and
    returns a pytree of arrays made of tuples, lists and dicts. Results are those of
    ``filter_jit`` bit for bit: the stored program is the one tracing produces.
    """
    fallback = eqx.filter_jit(fn)
    calls: dict[Any, Callable | None] = {}

    @functools.wraps(fn)
    def wrapped(*args):
        directory = _store_directory()
        if directory is None:
            return fallback(*args)
        dynamic, static = eqx.partition(args, eqx.is_array)
        arrays, treedef = jax.tree_util.tree_flatten(dynamic)
        specs = [_spec(a) for a in arrays]
        try:
            memo = (treedef, jax.tree_util.tree_structure(static), tuple(jax.tree.leaves(static)),
                    tuple(specs), directory)  # fmt: skip
            hash(memo)
            key = None  # computed only when the program is not in the memo
        except TypeError:  # unhashable static values: the key (their repr) stands in
            key = _key(fn, static, specs)
            memo = (key, directory)
        if memo not in calls:
            key = key or _key(fn, static, specs)
            call = None
            if key is not None:
                name = f"{fn.__name__.strip('_')}-{key}.jaxexport"
                with _LOCK:
                    call = _load_or_export(fn, static, treedef, specs, directory / name)
            calls[memo] = call
        call = calls[memo]
        if call is None:
            return fallback(*args)
        return call(*arrays)

    return wrapped
