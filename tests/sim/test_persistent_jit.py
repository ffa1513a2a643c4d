"""Programs stored across processes (pathfollow.persistent_jit) give filter_jit's results.

A "new process" is a new wrapper of the same function: it has no in-process memo, so it
either finds the stored program or traces again; a counter in the function's Python body
(run only while tracing) tells which.
"""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _compiles import CompileCounter
from pathfollow import persistent_jit as pj
from pathfollow.sim import continuous


class Spring(eqx.Module):
    stiffness: jax.Array
    gain: float  # not an array: baked into the program, so part of its key


TRACES: list[int] = []


def settle(spring: Spring, x: jax.Array, steps: int):
    TRACES.append(1)
    a = jnp.eye(x.size) * spring.stiffness + 0.1

    def body(_, v):
        return v - spring.gain * jnp.linalg.solve(a, v)

    return {"x": jax.lax.fori_loop(0, steps, body, x), "norm": jnp.linalg.norm(x)}


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setattr(pj, "_store_directory", lambda: tmp_path)
    TRACES.clear()
    return tmp_path


def _args(gain=0.5, n=4):
    return Spring(jnp.asarray(2.0), gain), jnp.linspace(1.0, 2.0, n), 7


def _same(a, b):
    return all(
        np.array_equal(np.asarray(x), np.asarray(y))
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )


def test_stored_program_is_reused_by_a_new_process_with_equal_results(store):
    expected = eqx.filter_jit(settle)(*_args())
    first = pj.persistent_jit(settle)
    out = first(*_args())
    assert _same(out, expected)
    assert len(list(store.glob("settle-*.jaxexport"))) == 1
    traced = len(TRACES)
    first(*_args())  # the same process: its memo
    out2 = pj.persistent_jit(settle)(*_args())  # a new process: the store
    assert len(TRACES) == traced
    assert _same(out2, expected)


def test_static_values_and_shapes_key_the_program(store):
    f = pj.persistent_jit(settle)
    f(*_args())
    f(*_args(gain=0.25))
    f(*_args(n=5))
    assert len(list(store.glob("*.jaxexport"))) == 3
    assert _same(f(*_args(gain=0.25)), eqx.filter_jit(settle)(*_args(gain=0.25)))


def test_an_edited_pathfollow_or_new_libraries_get_a_new_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(pj, "_environment_fingerprint", lambda: "a" * 64)
    old = pj._fingerprint_folder(tmp_path)
    (old / "settle-0.jaxexport").write_bytes(b"program")
    assert pj._fingerprint_folder(tmp_path) == old  # the same environment keeps it
    assert (old / "settle-0.jaxexport").is_file()
    monkeypatch.setattr(pj, "_environment_fingerprint", lambda: "b" * 64)
    new = pj._fingerprint_folder(tmp_path)
    assert new != old and new.is_dir() and not old.exists()


def test_a_damaged_store_file_is_rebuilt(store):
    pj.persistent_jit(settle)(*_args())
    (path,) = store.glob("*.jaxexport")
    path.write_bytes(b"not a program")
    out = pj.persistent_jit(settle)(*_args())
    assert _same(out, eqx.filter_jit(settle)(*_args()))
    assert path.read_bytes() != b"not a program"


class Hooked(eqx.Module):
    scale: jax.Array
    hook: object  # a function: its repr is an address, so it cannot be keyed


def scaled(m: Hooked, x):
    return m.hook(m.scale * x)


def test_unkeyable_arguments_and_no_store_fall_back_to_filter_jit(store, monkeypatch):
    m = Hooked(jnp.asarray(3.0), lambda v: v + 1)
    assert float(pj.persistent_jit(scaled)(m, jnp.asarray(2.0))) == 7.0
    assert not list(store.glob("*"))
    monkeypatch.setattr(pj, "_store_directory", lambda: None)
    assert _same(pj.persistent_jit(settle)(*_args()), eqx.filter_jit(settle)(*_args()))
    assert not list(store.glob("*"))


@pytest.mark.slow
def test_the_closed_loop_segment_from_the_store_equals_filter_jit(store, short_setup):
    s = short_setup
    loop = continuous.make_loop(s.plant, s.controller, s.q0, s.disturbances.forces)
    x0 = continuous._to_error(s.controller, continuous._state(s.q0, s.z0, s.u0))
    ts = jnp.linspace(0.0, 0.1, 21)
    structure, tol = continuous._split_settings(s.options.solver)
    args = (loop, x0, jnp.asarray(0.0), jnp.asarray(0.1), ts, jnp.zeros(5), structure, tol)
    stored = pj.persistent_jit(continuous._segment_impl)
    stored(*args)
    out = pj.persistent_jit(continuous._segment_impl)(*args)  # loaded, not traced
    assert len(list(store.glob("segment_impl-*.jaxexport"))) == 1
    assert _same(out, eqx.filter_jit(continuous._segment_impl)(*args))


def test_the_program_log_names_each_program_and_who_asked(store, tmp_path, monkeypatch):
    log = tmp_path / "log" / "programs.txt"
    log.parent.mkdir()
    monkeypatch.setenv("PATHFOLLOW_PROGRAM_LOG", str(log))
    pj.persistent_jit(settle)(*_args(gain=0.5))
    pj.persistent_jit(settle)(*_args(gain=0.25))  # another static value: another program
    lines = [ln.split(" ", 2) for ln in log.read_text().splitlines()]
    assert [ln[0] for ln in lines] == ["settle", "settle"] and lines[0][1] != lines[1][1]
    assert all("test_the_program_log_names_each_program" in ln[2] for ln in lines)
    texts = [(Path(f"{log}.keys") / key).read_text() for _, key, _ in lines]
    assert "float:0.5" in texts[0] and "float:0.25" in texts[1]


def step(x: jax.Array, k: jax.Array):
    return x * 0.5 + 1.0, k + 1


def test_a_chain_of_calls_fed_its_own_outputs_compiles_once(store):
    """A loop of chunks passes each call's (committed) outputs to the next call, where the
    first call had fresh (uncommitted) arrays: one program, not one for each kind."""
    counter = CompileCounter()
    stored = pj.persistent_jit(step)
    x, k = stored(jnp.linspace(0.0, 1.0, 5), jnp.asarray(0, dtype=jnp.int64))
    after_first = counter.count
    for _ in range(3):
        x, k = stored(x, k)
    stored(np.ones(5), np.asarray(0, dtype=np.int64))
    assert after_first >= 1 and counter.count == after_first
    np.testing.assert_array_equal(np.asarray(k), 4)
