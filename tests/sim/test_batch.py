"""simulate_batch: each variant equals the same run alone; variants are validated."""

from __future__ import annotations

import numpy as np
import pytest

from pathfollow.batch import VARIANT_KEYS, simulate_batch, variant_setup
from pathfollow.errors import InputError
from pathfollow.runner import prepare, run_setup
from pathfollow.scenario import scenario_from_mapping

Q0 = [0.05, -0.03, 1.55, 0.8, 0.95, 1.6]
VARIANTS = [
    {"name": "base"},
    {"name": "gains and offset", "Kd": 300.0, "Kk": [40.0, 50.0, 60.0], "offset": [0, 0.02, 0.02]},
    {"name": "initial state", "q0": Q0, "z0": [0.1, -0.1, 0.0, 0.05, 0.0]},
]


@pytest.fixture(scope="module")
def batch(short_setup):
    return simulate_batch(short_setup, VARIANTS)


@pytest.mark.slow
def test_each_variant_equals_its_single_run(short_setup, batch):
    assert [r.summary["name"] for r in batch] == [v["name"] for v in VARIANTS]
    for i, result in enumerate(batch):
        alone = run_setup(variant_setup(short_setup, VARIANTS[i], i))
        assert result.completed and alone.completed, i
        # Same saved grid, same states to ~1e-9 (vmap may reorder floating-point work).
        assert np.array_equal(result.raw.ts, alone.raw.ts)
        scale = max(1.0, float(np.max(np.abs(alone.raw.ys))))
        assert np.max(np.abs(result.raw.ys - alone.raw.ys)) <= 1e-9 * scale, i
        for key in ("max_path_error", "final_path_error", "max_abs_control"):
            assert result.summary[key] == pytest.approx(alone.summary[key], rel=1e-6, abs=1e-9)


@pytest.mark.slow
def test_variants_really_differ(batch):
    """Guards the test above: a batch that ignored its variants would also 'agree'."""
    base, gains, start = (r.raw.ys for r in batch)
    assert np.max(np.abs(gains - base)) > 1e-4
    assert np.max(np.abs(start - base)) > 1e-3
    assert np.allclose(batch[2].raw.ys[0, :6], Q0)


def test_new_q0_moves_the_reference_start_like_prepare(short_setup):
    data = short_setup.scenario.model_dump()
    data["robot"]["q0"] = Q0
    alone = prepare(scenario_from_mapping(data))
    varied = variant_setup(short_setup, {"q0": Q0})
    # Compiled here, op by op in prepare(): equal to rounding.
    np.testing.assert_allclose(
        np.asarray(varied.controller.reference.d0),
        np.asarray(alone.controller.reference.d0),
        rtol=0,
        atol=1e-13,
    )
    assert not np.allclose(
        np.asarray(varied.controller.reference.d0), np.asarray(short_setup.controller.reference.d0)
    )
    assert varied.ts_bound == pytest.approx(alone.ts_bound, rel=1e-12)


def test_scalar_gains_fill_every_axis(short_setup):
    varied = variant_setup(short_setup, {"Kd": 321.0, "Kk": 12.0})
    # The digital bound 2 lambda_min / max(K_d) follows the new K_d.
    assert varied.ts_bound == pytest.approx(short_setup.ts_bound * 500.0 / 321.0, rel=1e-12)
    assert np.array_equal(np.asarray(varied.controller.gains.Kd), np.full(5, 321.0))
    assert np.array_equal(np.asarray(varied.controller.gains.Kk), np.full(3, 12.0))
    # The base set-up is untouched (variants are copies).
    assert np.array_equal(np.asarray(short_setup.controller.gains.Kd), np.full(5, 500.0))


@pytest.mark.parametrize(
    ("variants", "field", "words"),
    [
        ([{}, {"Kp": 3.0}], "variants[1].Kp", "did you mean 'Kk'"),
        ([{"offset": [0.0, 0.1]}], "variants[0].offset", "needs 3 values"),
        ([{"Kd": [500.0, 0.0, 500.0, 500.0, 500.0]}], "variants[0].Kd", "> 0"),
        ([{"Kk": [1.0, 2.0]}], "variants[0].Kk", "needs 1 or 3 values"),
        ([{"q0": [0.0] * 6 + [float("nan")]}], "variants[0].q0", "needs 6 values"),
        ([{"z0": [0.0, 0.0, float("inf"), 0.0, 0.0]}], "variants[0].z0", "finite"),
        ([{"z0": "fast"}], "variants[0].z0", "number"),
        ([{"name": 3}], "variants[0].name", "string"),
        ([[("Kd", 1.0)]], "variants[0]", "mapping"),
        ([], "variants", "at least one"),
    ],
)
def test_invalid_variants_name_the_field(short_setup, variants, field, words):
    with pytest.raises(InputError) as err:
        simulate_batch(short_setup, variants)
    assert err.value.field == field
    assert words in str(err.value)


def test_variant_keys_are_documented():
    assert set(VARIANT_KEYS) == {"name", "Kk", "Kd", "offset", "q0", "z0"}
