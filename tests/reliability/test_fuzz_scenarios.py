"""Generated scenario files (random keys, types, shapes, values, bytes) never crash.

A valid scenario would start a minutes-long simulation, so these tests stop right before
it: the API test calls ``load_scenario`` + ``runner.prepare`` (validation and set-up);
the CLI test runs ``pathfollow run`` with ``runner.run_setup`` replaced by a stub that
fails with a :class:`NumericalError` (exit 1).
"""

from __future__ import annotations

import contextlib
import io
import math
import tempfile
from pathlib import Path
from typing import Any

import pytest
from _relhelp import BASE, DELETE, PLANAR_STRAIGHT, mutate, toml_dumps
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from pathfollow import runner
from pathfollow.cli import main
from pathfollow.errors import InputError, NumericalError
from pathfollow.scenario import load_scenario

SECTIONS = ("path", "robot", "robot.params", "reference", "reference.approach", "controller")
KNOWN_KEYS = (
    "name", "description", "path", "path.control_points", "path.degree", "path.domain",
    "path.knots", "path.frame", "path.height", "path.bishop_normal", "robot", "robot.model",
    "robot.params", "robot.params.wheel_radius", "robot.params.platform_mass",
    "robot.params.link3_length", "robot.params.gravity", "robot.q0", "robot.z0",
    "reference", "reference.udot", "reference.approach", "reference.approach.kind",
    "reference.approach.duration", "reference.offset", "controller", "controller.Kk",
    "controller.Kd", "controller.zdot_ref", "controller.sample_time", "controller.damping",
    "simulation", "simulation.output_rate", "simulation.rtol", "simulation.atol",
    "simulation.solver", "simulation.max_steps", "simulation.t_end", "simulation.plant_step",
    "simulation.max_path_error",
)  # fmt: skip
WORDS = ("frenet", "planar", "bishop", "exact", "backward-difference", "quintic",
         "exponential", "unicycle-rpr", "kvaerno5", "tsit5", "paper-k3")  # fmt: skip

keys = st.one_of(
    st.sampled_from(KNOWN_KEYS),
    st.tuples(st.sampled_from(SECTIONS), st.text(min_size=1, max_size=8)).map(".".join),
    st.text(min_size=1, max_size=8).filter(lambda k: "." not in k),
)
numbers = st.one_of(
    st.integers(-3, 20),
    st.integers(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 0.05, 200.0]),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=6), st.sampled_from(WORDS))
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=9),
        st.dictionaries(st.text(min_size=1, max_size=6), inner, max_size=3),
    ),
    max_leaves=14,
)
points = st.lists(
    st.lists(st.one_of(st.floats(-10, 10), numbers), min_size=1, max_size=4),
    max_size=10,
)
changes = st.lists(
    st.tuples(keys, st.one_of(st.just(DELETE), values, points)), min_size=1, max_size=4
)
#: Plausible changes: numeric fields set to values near their valid ranges (edges and
#: combinations included), which reach prepare's cross-field checks and often pass them.
positive = st.floats(1e-6, 1e4)
plausible_values = {
    "path.degree": st.integers(0, 8),
    "path.height": st.floats(-2, 2),
    "robot.params.wheel_radius": st.floats(-0.1, 1),
    "robot.params.platform_mass": positive,
    "robot.params.link3_length": st.floats(0, 3),
    "robot.params.gravity": st.floats(-1, 20),
    "reference.udot": st.floats(1e-12, 5),
    "reference.approach.duration": st.floats(0, 10),
    "reference.offset": st.lists(st.floats(-1, 1), min_size=2, max_size=4),
    "controller.Kk": st.one_of(positive, st.lists(positive, min_size=1, max_size=4)),
    "controller.Kd": st.one_of(positive, st.lists(positive, min_size=4, max_size=6)),
    "controller.damping": st.floats(-1, 10),
    "controller.sample_time": st.sampled_from([0.0, 1e-4, 1e-3, 5e-3, 0.01]),
    "simulation.output_rate": st.floats(1, 5000),
    "simulation.rtol": st.floats(1e-14, 1.5),
    "simulation.atol": st.floats(1e-14, 1e-2),
    "simulation.t_end": st.floats(1e-4, 5),
    "simulation.plant_step": st.floats(1e-9, 1e-2),
    "simulation.max_path_error": st.floats(0, 20),
    "robot.q0": st.lists(st.floats(-4, 4), min_size=5, max_size=7),
}
mild_changes = st.lists(
    st.sampled_from(sorted(plausible_values)).flatmap(
        lambda key: plausible_values[key].map(lambda v, key=key: (key, v))
    ),
    min_size=1,
    max_size=3,
)
bases = st.sampled_from([BASE, PLANAR_STRAIGHT])


def _render(base_and_changes: tuple[dict[str, Any], list[tuple[str, Any]]]) -> bytes:
    base, chg = base_and_changes
    return toml_dumps(mutate(base, *chg)).encode("utf-8")


mutated = st.tuples(bases, changes).map(_render)
documents = st.one_of(
    mutated,
    mutated,
    st.tuples(bases, mild_changes).map(_render),
    st.tuples(bases, mild_changes).map(_render),
    st.binary(max_size=200),
    st.text(max_size=200).map(lambda s: s.encode("utf-8")),
)


def fuzz(max_examples: int) -> settings:
    """Settings of the fuzz tests: no deadline (set-up compiles JAX code once)."""
    return settings(
        max_examples=max_examples,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow],
    )


def _write(folder: str, content: bytes) -> Path:
    file = Path(folder) / "fuzz.toml"
    file.write_bytes(content)
    return file


@pytest.mark.slow
@fuzz(100)
@given(documents)
def test_load_and_prepare_succeed_or_raise_input_error(content: bytes) -> None:
    with tempfile.TemporaryDirectory() as folder:
        file = _write(folder, content)
        try:
            setup = runner.prepare(load_scenario(file))
        except InputError as exc:
            event(f"InputError on {exc.field.split('[')[0]}")
            assert exc.field, f"an InputError without a field: {exc}"
            assert "\n" not in str(exc), f"a multi-line message: {exc!r}"
            return
        event("accepted")
        # Accepted: the set-up must be something a run can start from.
        assert math.isfinite(setup.options.t_end) and setup.options.t_end > 0
        assert setup.q0.shape == (6,) and setup.z0.shape == (5,)


def _stub_simulate(setup: Any) -> Any:
    raise NumericalError("stub: the fuzz test stops before simulating", t=0.0)


@fuzz(40)
@given(documents)
def test_cli_never_crashes(content: bytes) -> None:
    with (
        tempfile.TemporaryDirectory() as folder,
        pytest.MonkeyPatch.context() as mp,
    ):
        mp.setattr(runner.pipeline, "run_setup", _stub_simulate)
        file = _write(folder, content)
        out = Path(folder) / "out"
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                main(["run", str(file), "--out", str(out), "--no-figures", "--no-animation"])
            except SystemExit as exc:
                code = exc.code
        text = err.getvalue()
        assert code in (1, 2), text  # 1: reached the (stub) simulation; 2: invalid input
        assert "Traceback" not in text and "internal error" not in text, text
        lines = [ln for ln in text.splitlines() if ln.strip()]
        assert len(lines) == 1, text
        event(f"exit {code}")
        if code == 1:
            assert "stub" in lines[0]
        else:
            assert lines[0].startswith("error: ")
            assert not out.exists()
