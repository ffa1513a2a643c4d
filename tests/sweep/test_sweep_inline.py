"""A small sweep run in this process: rows equal the same variants run alone; failures are
rows; an interrupted sweep resumes without recomputing what it finished."""

from __future__ import annotations

import zipfile

import numpy as np

# The sweep extra, which make test installs: missing, it is an error, not a skip.
import pyarrow.parquet as pq
import pytest

from pathfollow.errors import InputError
from pathfollow.runner import prepare, run_setup
from pathfollow.scenario import scenario_from_mapping
from pathfollow.sweep import sweep_from_mapping
from pathfollow.sweep.execution import run_sweep
from pathfollow.sweep.results import read_rows

pytestmark = pytest.mark.slow

#: 1 s of paper-k4 saved at 200 Hz: cheap, and one compiled batch of 2 serves every test.
SMALL = {
    "name": "small",
    "base": "paper-k4",
    "chunk": 2,
    "overrides": {"simulation": {"t_end": 1.0, "output_rate": 200.0}},
    "axes": {
        "controller.Kk": {"values": [30.0, 60.0]},
        "controller.Kd": {"values": [300.0, 600.0]},
    },
}
COMPARED = ("max_path_error", "final_path_error", "max_velocity_error_after_1s", "min_lambda_Q")


def small_sweep(**changes):
    return sweep_from_mapping({**SMALL, **changes})


@pytest.fixture(scope="module")
def inline_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("inline")
    sweep = small_sweep()
    outcome = run_sweep(sweep, out, scheduler="inline", save_trajectories=True)
    return sweep, outcome, out


def test_rows_equal_single_runs(inline_run):
    sweep, outcome, out = inline_run
    rows = {r["variant"]: r for r in read_rows(out).to_pylist()}
    assert outcome.counts["completed"] == 4 and len(rows) == 4 and outcome.batches == 2
    for v in sweep.variants:
        row = rows[v.id]
        assert row["controller.Kk"] == v.values["controller.Kk"]
        assert row["controller.Kd"] == v.values["controller.Kd"]
        alone = run_setup(prepare(scenario_from_mapping(v.mapping)))
        s = alone.summary
        assert row["status"] == s["status"] == "completed" and row["t_fail"] is None
        for key in COMPARED:
            assert row[key] == pytest.approx(s[key], rel=1e-6, abs=1e-9), key
        for name, peak in zip(s["robot"]["inputs"], s["max_abs_control"], strict=True):
            assert row[f"max_abs_control.{name}"] == pytest.approx(peak, rel=1e-6, abs=1e-9)
        assert row["ts_bound"] == pytest.approx(s["controller"]["sample_time_bound"], rel=1e-12)
        assert row["worker"] == "local" and row["batch_size"] == 2
    # The variants differ: a sweep that ignored its axes would also agree with itself.
    assert len({round(r["max_path_error"], 12) for r in rows.values()}) == 4


def test_dataset_files_and_trajectories(inline_run):
    sweep, _, out = inline_run
    files = sorted((out / "rows").glob("*"))
    assert len(files) == 2 and all(f.name.startswith("part-") for f in files)
    # The folder reads as one dataset with pyarrow alone.
    assert pq.read_table(out / "rows").num_rows == 4
    for v in sweep.variants:
        path = out / "trajectories" / f"{v.id}.npz"
        with zipfile.ZipFile(path) as z:
            assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in z.infolist())
        data = np.load(path)
        assert data["t"][-1] == pytest.approx(1.0) and data["q"].shape[1] == 6
    import json

    record = json.loads((out / "sweep.json").read_text())
    assert record["status"] == "completed" and record["variants"] == 4
    assert record["counts"]["completed"] == 4 and record["wall_time_s"] > 0


def test_failures_are_rows(tmp_path):
    # A tiny max_path_error makes the continuous loop "diverge" in the approach; a q0 of the
    # wrong length passes the schema but not prepare: its batch's rows say "failed".
    sweep = small_sweep(
        overrides={"simulation": {"t_end": 1.0, "output_rate": 200.0, "max_path_error": 1e-4}},
        axes={"robot.q0": {"values": [[0.0, 0.0, 1.5707963267948966, 0.7853981633974483, 1.0,
                                       1.5707963267948966], [0.0, 0.0, 1.57, 0.78, 1.0]]}},
    )  # fmt: skip
    outcome = run_sweep(sweep, tmp_path, scheduler="inline")
    rows = {r["index"]: r for r in read_rows(tmp_path).to_pylist()}
    assert outcome.counts == {"completed": 0, "diverged": 1, "solver-failed": 0, "failed": 1}
    diverged, failed = rows[0], rows[1]
    assert diverged["status"] == "diverged" and 0 < diverged["t_fail"] < 1.0
    assert "diverged" in diverged["message"]
    assert failed["status"] == "failed" and "robot.q0" in failed["message"]
    assert failed["max_path_error"] is None
    assert rows[0]["robot.q0"][3] == pytest.approx(0.7853981633974483)


def test_interrupted_sweep_resumes_without_recomputing(tmp_path):
    sweep = small_sweep()
    first = run_sweep(sweep, tmp_path, scheduler="inline", stop_after=1)
    assert first.interrupted and first.batches == 1 and len(first.computed) == 2
    import json

    assert json.loads((tmp_path / "sweep.json").read_text())["status"] == "interrupted"
    # What was written reads back, and stays as it was through the resumed run.
    (part,) = (tmp_path / "rows").glob("part-*.parquet")
    before = part.read_bytes()
    assert read_rows(tmp_path).num_rows == 2
    with pytest.raises(InputError) as info:
        run_sweep(sweep, tmp_path, scheduler="inline")
    assert info.value.field == "--out"
    second = run_sweep(sweep, tmp_path, scheduler="inline", resume=True)
    assert second.skipped == 2 and not second.interrupted
    assert set(second.computed).isdisjoint(first.computed)
    assert set(second.computed) | set(first.computed) == {v.id for v in sweep.variants}
    assert part.read_bytes() == before
    ids = read_rows(tmp_path).column("variant").to_pylist()
    assert sorted(ids) == sorted(v.id for v in sweep.variants)
    # Resuming a finished sweep runs nothing.
    third = run_sweep(sweep, tmp_path, scheduler="inline", resume=True)
    assert third.computed == [] and third.skipped == 4
