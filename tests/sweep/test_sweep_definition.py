"""Sweep files: grid and random expansion, stable variant ids, grouping, validation errors."""

from __future__ import annotations

import numpy as np
import pytest

from pathfollow.errors import InputError
from pathfollow.sweep import builtin_sweeps, load_sweep, sweep_from_mapping
from pathfollow.sweep.batches import plan_batches, structure_signature

SHORT = {"simulation": {"t_end": 1.0, "output_rate": 200.0}}


def _sweep(axes: dict, **extra):
    return sweep_from_mapping({"name": "t", "base": "paper-k4", "overrides": SHORT, "axes": axes,
                               **extra})  # fmt: skip


def test_grid_is_the_full_product_in_file_order():
    s = _sweep(
        {
            "controller.Kk": {"values": [10.0, 20.0, 30.0]},
            "controller.Kd": {"linspace": [100.0, 300.0, 3]},
            "reference.offset": {"linspace": [[0, 0, 0], [0, 0.1, 0.1], 2]},
        }
    )
    assert len(s.variants) == 3 * 3 * 2
    assert s.axes == ("controller.Kk", "controller.Kd", "reference.offset")
    first, last = s.variants[0].values, s.variants[-1].values
    assert first == {"controller.Kk": 10.0, "controller.Kd": 100.0, "reference.offset": [0, 0, 0]}
    assert last["controller.Kk"] == 30.0 and last["controller.Kd"] == 300.0
    assert last["reference.offset"] == pytest.approx([0, 0.1, 0.1])
    # The second grid value of Kd is the linspace midpoint; each variant is a full scenario.
    assert s.variants[1].values["controller.Kd"] == 100.0
    assert s.variants[2].values["controller.Kd"] == pytest.approx(200.0)
    v = s.variants[5]
    assert v.mapping["controller"]["Kd"] == v.values["controller.Kd"]
    assert v.mapping["simulation"]["t_end"] == 1.0
    assert v.mapping["name"] == f"t-{v.id}"


def test_logspace_is_geometric():
    s = _sweep({"controller.Kk": {"logspace": [1.0, 100.0, 3]}})
    assert [v.values["controller.Kk"] for v in s.variants] == pytest.approx([1.0, 10.0, 100.0])


def test_random_axes_are_sampled_jointly_and_reproducibly():
    axes = {
        "controller.Kd": {"values": [300.0, 600.0]},
        "plant.payload.mass": {"distribution": "uniform", "low": 0.0, "high": 2.0, "n": 5},
        "plant.params.link3_mass": {
            "distribution": "loguniform", "low": 1.0, "high": 3.0, "n": 5, "seed": 7
        },
        "controller.Kk": {"distribution": "normal", "mean": 50.0, "std": 1.0, "n": 5},
    }  # fmt: skip
    s = _sweep(axes)
    assert len(s.variants) == 2 * 5  # grid product x the random rows
    masses = [v.values["plant.payload.mass"] for v in s.variants]
    # Row i of the random axes goes with every grid point.
    assert masses[:5] == masses[5:]
    assert all(0.0 <= m <= 2.0 for m in masses)
    assert all(1.0 <= v.values["plant.params.link3_mass"] <= 3.0 for v in s.variants)
    # Same file, same samples; a plant table was created on a base that has none.
    again = _sweep(axes)
    assert [v.id for v in again.variants] == [v.id for v in s.variants]
    assert s.variants[0].mapping["plant"]["payload"]["mass"] == masses[0]
    # Two axes with one seed do not draw one sequence (the key enters the stream).
    same_seed = _sweep(
        {
            "plant.payload.mass": {"distribution": "uniform", "low": 0.0, "high": 1.0, "n": 4},
            "reference.udot": {"distribution": "uniform", "low": 0.0, "high": 1.0, "n": 4},
        }
    )
    a = [v.values["plant.payload.mass"] for v in same_seed.variants]
    b = [v.values["reference.udot"] for v in same_seed.variants]
    assert not np.allclose(a, b)


def test_variant_ids_are_stable_and_follow_the_values():
    s1 = _sweep({"controller.Kd": {"values": [300.0, 600.0]}})
    s2 = _sweep({"controller.Kd": {"values": [600.0, 300.0, 300.0]}})
    assert s1.variants[0].id == s2.variants[1].id
    assert s1.variants[0].id != s1.variants[1].id
    assert len(s2.variants) == 2 and s2.duplicates == 1
    # The base's other values are part of the id: another t_end is another variant.
    longer = sweep_from_mapping(
        {"base": "paper-k4", "overrides": {"simulation": {"t_end": 2.0}},
         "axes": {"controller.Kd": {"values": [300.0]}}}
    )  # fmt: skip
    assert longer.variants[0].id != s1.variants[0].id


def test_structure_groups_and_chunks():
    s = _sweep(
        {
            "controller.sample_time": {"values": [0.0, 1e-4, 2e-4]},
            "controller.Kd": {"values": [100.0, 200.0, 300.0, 400.0, 500.0]},
        }
    )
    tasks = plan_batches(s.variants, chunk=2, inputs=["a"])
    # Three sample times (continuous, two digital) never share a batch; 5 gains -> 2+2+1.
    assert len(tasks) == 9
    for t in tasks:
        assert len({v["values"]["controller.sample_time"] for v in t.variants}) == 1
    assert sorted(len(t.variants) for t in tasks) == [1, 1, 1, 2, 2, 2, 2, 2, 2]
    assert sum(len(t.variants) for t in tasks) == len(s.variants)
    # Gains, masses and payloads are arrays of one program; t_end is not.
    gains = _sweep(
        {"controller.Kd": {"values": [1.0, 2.0]}, "plant.payload.mass": {"values": [0.0, 1.0]}}
    )
    assert len({structure_signature(v) for v in gains.variants}) == 1
    horizon = _sweep({"simulation.t_end": {"values": [1.0, 2.0]}})
    assert len({structure_signature(v) for v in horizon.variants}) == 2


@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        ({"axes": {"controller.Kx": {"values": [1.0]}}}, "axes.controller.Kx", "unknown key"),
        ({"axes": {"controller.Kd": {"values": [-5.0]}}}, "axes.controller.Kd", "> 0"),
        ({"axes": {"controller.sample_time": {"values": [-1e-4]}}},
         "axes.controller.sample_time", ">= 0"),
        ({"axes": {"controller.Kd": {"values": [1.0], "linspace": [1, 2, 3]}}},
         "axes.controller.Kd", "exactly one"),
        ({"axes": {"controller.Kd": {"linspace": [1.0, 2.0]}}}, "axes.controller.Kd", "[a, b, n]"),
        ({"axes": {"controller.Kd": {"logspace": [0.0, 2.0, 3]}}}, "axes.controller.Kd", "> 0"),
        ({"axes": {"controller.Kd": {"distribution": "uniform", "low": 1.0, "n": 3}}},
         "axes.controller.Kd", "needs low and high"),
        ({"axes": {"controller.Kd": {"distribution": "gauss", "n": 3}}},
         "axes.controller.Kd.distribution", ""),
        ({"axes": {"controller.Kd": {"values": [1.0], "n": 3}}}, "axes.controller.Kd.n",
         "not used"),
        ({"axes": {"controller.Kd": {"distribution": "uniform", "low": 1.0, "high": 2.0, "n": 3},
                   "controller.Kk": {"distribution": "uniform", "low": 1.0, "high": 2.0, "n": 4}}},
         "axes.controller.Kk.n", "one n"),
        ({"axes": {"controller.Kd.x": {"values": [1.0]}}}, "axes.controller.Kd.x", "not a table"),
        ({"axes": {"name": {"values": ["a"]}}}, "axes.name", "cannot vary"),
        ({"axes": {}}, "axes", "at least one"),
        ({"axis": {}}, "axis", "did you mean 'axes'"),
        ({"base": "paper-k5", "axes": {"controller.Kd": {"values": [1.0]}}}, "base", "paper-k"),
        ({"overrides": {"controller": {"Kd": "big"}}, "axes": {"controller.Kk": {"values": [1.0]}}},
         "overrides (controller.Kd)", "number"),
    ],
)  # fmt: skip
def test_errors_name_the_field(data, field, words):
    data = {"base": "paper-k4", **data}
    with pytest.raises(InputError) as info:
        sweep_from_mapping(data)
    assert info.value.field == field, str(info.value)
    assert words in str(info.value)


def test_a_name_that_is_neither_a_builtin_nor_a_file_has_one_wording(tmp_path):
    from pathfollow.scenario import builtin_names, load_scenario

    with pytest.raises(InputError) as info:
        load_sweep(str(tmp_path / "gainz"))
    sweeps = ", ".join(builtin_sweeps())
    assert str(info.value) == (
        f"sweep: '{tmp_path / 'gainz'}' is neither a built-in sweep ({sweeps}) nor an existing file"
    )
    with pytest.raises(InputError) as info:
        load_sweep("gainz")
    assert str(info.value).endswith("nor an existing file; did you mean 'gains'?")
    data = {"base": "paper-k5", "axes": {"controller.Kd": {"values": [1.0]}}}
    with pytest.raises(InputError) as info:
        sweep_from_mapping(data, folder=tmp_path)
    scenarios = ", ".join(builtin_names())
    assert str(info.value) == (
        f"base: 'paper-k5' is neither a built-in scenario ({scenarios}) nor an existing file "
        "(relative to the sweep file's folder); did you mean 'paper-k4'?"
    )
    # The scenario loader's message is the same sentence.
    with pytest.raises(InputError) as scenario_info:
        load_scenario("paper-k5")
    assert str(scenario_info.value) == str(info.value).replace("base:", "scenario:", 1).replace(
        " (relative to the sweep file's folder)", ""
    )


def test_builtin_sweeps(tmp_path):
    from pathfollow.runner import prepare

    assert {"gains", "payload", "sample-time"} <= set(builtin_sweeps())
    gains = load_sweep("gains")
    assert len(gains.variants) == 256 and gains.axes == ("controller.Kk", "controller.Kd")
    assert gains.base.run_duration() == 40.0
    payload = load_sweep("payload")
    assert payload.base.plant is not None and len(payload.variants) == 25
    assert len({structure_signature(v) for v in payload.variants}) == 1
    ts = load_sweep("sample-time")
    values = [v.values["controller.sample_time"] for v in ts.variants]
    bound = prepare(ts.base).ts_bound
    # From well below the bound to above it.
    assert min(values) < 0.25 * bound and max(values) > 1.5 * bound
    # A base file is looked up beside the sweep file.
    (tmp_path / "base.toml").write_text(_paper_k4_text(), encoding="utf-8")
    (tmp_path / "s.toml").write_text(
        'base = "base.toml"\n[axes."controller.Kd"]\nvalues = [100.0]\n', encoding="utf-8"
    )
    s = load_sweep(tmp_path / "s.toml")
    assert s.spec.name == "s" and len(s.variants) == 1


def _paper_k4_text() -> str:
    from importlib import resources

    return (resources.files("pathfollow") / "scenarios" / "paper-k4.toml").read_text("utf-8")


def test_cli_exit_code_2_names_the_field(tmp_path, capsys):
    from pathfollow.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper-k4"\n[axes."controller.Kd"]\nvalues = [0.0]\n', encoding="utf-8")
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(bad), "--out", str(tmp_path / "out"), "--scheduler", "inline"])
    assert info.value.code == 2
    assert "axes.controller.Kd" in capsys.readouterr().err


def test_sample_time_boundary_from_rows():
    from pathfollow.sweep.analysis import sample_time_boundary

    def row(ts, status, err):
        return {"controller.sample_time": ts, "status": status, "ts_bound": 3.4e-4,
                "max_path_error_after_approach": err}  # fmt: skip

    rows = [row(1e-4, "completed", 1e-10), row(3e-4, "completed", 3e-10),
            row(3.5e-4, "completed", 0.2), row(4e-4, "diverged", None),
            row(2e-4, "completed", 2e-10)]  # fmt: skip
    (b,) = sample_time_boundary(rows, ("controller.sample_time",))
    # A completed run with a growing error (0.2 m) is past the boundary.
    assert b["largest_stable_ts"] == 3e-4 and b["smallest_unstable_ts"] == 3.5e-4
    assert b["ratio"] == pytest.approx(3e-4 / 3.4e-4)
    assert b["largest_completed_ts"] == 3.5e-4 and b["completed"] == 4 and b["unstable"] == 1
