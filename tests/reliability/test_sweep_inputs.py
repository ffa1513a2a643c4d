"""Sweeps held to the scenario file's contract (issue 30).

A bad sweep input (too many variants, too many workers, a malformed or unreachable
scheduler, another sweep's folder) is one line naming the flag or field, before any work
and with nothing left in the output folder; the expansion is arithmetic (no variant is
built to be counted); a folder knows its sweep (``--resume`` of another is refused, a
damaged row file is named and recomputed, a killed sweep is recognised as interrupted).

Only the last test runs a closed loop (one variant, 0.05 s): the others stop before.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest
from _relhelp import assert_one_line_error, listing, run_cli, toml_dumps
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pathfollow.errors import InputError, Interrupted, PathfollowError
from pathfollow.scenario import scenario_from_mapping
from pathfollow.sweep import sweep_from_mapping, variant_ids
from pathfollow.sweep.cluster import default_workers
from pathfollow.sweep.execution import run_sweep
from pathfollow.sweep.results import row_schema, write_rows, write_sweep_json
from pathfollow.sweep.spec import MAX_VARIANTS
from pathfollow.sweep.variant_ids import variant_id

SHORT = {"simulation": {"t_end": 0.05, "output_rate": 200.0}}
SETTINGS = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _data(axes: dict, **extra) -> dict:
    return {"name": "rel", "base": "paper-k4", "overrides": SHORT, "axes": axes, **extra}


def _write_sweep(folder: Path, axes: dict, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(toml_dumps(_data(axes)), encoding="utf-8")
    return path


KD = {"controller.Kd": {"values": [300.0, 600.0]}}


# ------------------------------------------------------------------- expansion and bound


@SETTINGS
@given(
    a=st.integers(2, MAX_VARIANTS),
    b=st.integers(2, MAX_VARIANTS),
    rows=st.integers(1, 1000),
)
def test_too_many_variants_is_one_line_with_the_count_and_the_bound(a, b, rows):
    total = a * b * rows
    if total <= MAX_VARIANTS:
        return
    axes = {
        "controller.Kk": {"linspace": [1.0, 100.0, a]},
        "controller.Kd": {"logspace": [10.0, 1000.0, b]},
        "plant.payload.mass": {"distribution": "uniform", "low": 0.0, "high": 1.0, "n": rows},
    }
    t0 = time.perf_counter()
    with pytest.raises(InputError) as info:
        sweep_from_mapping(_data(axes))
    # Counted from the definition: nothing was built (a 10^6-value axis takes seconds).
    assert time.perf_counter() - t0 < 1.0
    assert info.value.field == "axes"
    assert str(total) in info.value.message and str(MAX_VARIANTS) in info.value.message


def test_a_large_grid_expands_lazily_with_the_ids_of_whole_validation():
    # 2·10^4 variants: arithmetic counting, one validation per axis value, ids assembled.
    axes = {
        "controller.Kk": {"linspace": [1.0, 100.0, 50]},
        "controller.Kd": {"logspace": [10.0, 1000.0, 400]},
    }
    sweep_from_mapping(_data(KD))  # imports and the base scenario, outside the measure
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        s = sweep_from_mapping(_data(axes))
        elapsed = time.perf_counter() - t0
        held, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(s.variants) == 20_000 and s.duplicates == 0
    # Before: every variant validated and kept whole, ~0.6 ms and ~6 kB each (12 s and
    # 110 MB here, three times the time under tracemalloc); now 16 bytes each.
    assert held < 5e6, f"{held / 1e6:.0f} MB held for 2e4 variants"
    assert elapsed < 12.0, f"{elapsed:.1f} s"
    # On demand, each variant is the whole scenario, with the id whole validation gives.
    for i in (0, 1, 399, 400, 14_321, 19_999):
        v = s.variants[i]
        assert v.index == i
        assert v.values["controller.Kd"] == pytest.approx(10.0 * 100.0 ** ((i % 400) / 399))
        assert variant_id(scenario_from_mapping(v.mapping)) == v.id


@SETTINGS
@given(
    kd=st.lists(st.floats(1e-3, 1e6), min_size=1, max_size=5),
    offset=st.lists(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), min_size=1, max_size=3),
)
def test_assembled_ids_equal_whole_validation(monkeypatch, kd, offset):
    axes = {"controller.Kd": {"values": kd}, "reference.offset": {"values": offset}}
    exact = sweep_from_mapping(_data(axes))
    monkeypatch.setattr(variant_ids, "FULL_CHECK", 0)
    fast = sweep_from_mapping(_data(axes))
    assert [v.id for v in fast.variants] == [v.id for v in exact.variants]
    assert fast.duplicates == exact.duplicates


# ---------------------------------------------------------------------------- --workers


@SETTINGS
@given(n=st.integers(1, 10**7))
def test_workers_beyond_the_cores_is_refused_before_any_work(tmp_path, capsys, n):
    cores = default_workers()
    if n <= cores:
        n += cores
    sweep = _write_sweep(tmp_path, KD)
    out = tmp_path / f"out-{n}"
    code, _, err = run_cli(["sweep", str(sweep), "--out", str(out), "--workers", str(n)], capsys)
    assert code == 2
    line = assert_one_line_error(err, "--workers")
    assert str(cores) in line and str(n) in line
    assert not out.exists()


def test_workers_with_a_scheduler_is_refused(tmp_path, capsys):
    sweep = _write_sweep(tmp_path, KD)
    args = ["sweep", str(sweep), "--out", str(tmp_path / "o"), "--workers", "1"]
    code, _, err = run_cli([*args, "--scheduler", "inline"], capsys)
    assert code == 2
    assert_one_line_error(err, "--workers")
    assert not (tmp_path / "o").exists()


# -------------------------------------------------------------------------- --scheduler


@pytest.mark.parametrize(
    "address",
    ["foo", "tcp://", "tcp://host", "tcp://host:port", "tcp://host:0", "tcp://host:70000",
     "http://127.0.0.1:8786", ":8786", "tcp://a b:1", "missing.json", "inline2"],
)  # fmt: skip
def test_a_malformed_scheduler_is_exit_2_and_leaves_nothing(tmp_path, capsys, address):
    sweep = _write_sweep(tmp_path, KD)
    out = tmp_path / "out"
    code, _, err = run_cli(["sweep", str(sweep), "--out", str(out), "--scheduler", address], capsys)
    assert code == 2
    assert_one_line_error(err, "--scheduler")
    assert not out.exists()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_an_unreachable_scheduler_is_exit_1_and_leaves_no_sweep_json(tmp_path, capsys, monkeypatch):
    from pathfollow.sweep import cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
    sweep = _write_sweep(tmp_path, KD)
    out = tmp_path / "out"
    address = f"tcp://127.0.0.1:{_free_port()}"
    code, _, err = run_cli(["sweep", str(sweep), "--out", str(out), "--scheduler", address], capsys)
    assert code == 1
    line = assert_one_line_error(err, "--scheduler")
    assert address in line and "cannot reach" in line
    assert not out.exists() or not listing(out)


def test_local_cluster_listens_on_loopback_only():
    from pathfollow.sweep import cluster

    assert cluster.LOOPBACK == "127.0.0.1"
    source = Path(cluster.__file__).read_text(encoding="utf-8")
    assert 'dashboard_address=f"{LOOPBACK}:0"' in source and "host=LOOPBACK" in source


# ------------------------------------------------------------- the folder knows its sweep


def _fake_folder(folder: Path, sweep, status: str = "completed", pid: int | None = None):
    """A sweep folder as run_sweep leaves it: sweep.json and one row file of ``sweep``."""
    import socket

    v = sweep.variants[0]
    schema = row_schema({k: sweep.variants.axis_values(k) for k in sweep.axes}, ["tau_R"])
    write_rows(folder, "b0", [{**v.values, "variant": v.id, "index": 0, "status": "completed"}],
               schema)  # fmt: skip
    record = {"sweep": sweep.definition(), "fingerprint": sweep.fingerprint(), "status": status,
              "started": "2026-01-01T00:00:00+00:00"}  # fmt: skip
    if pid is not None:
        record |= {"pid": pid, "host": socket.gethostname()}
    write_sweep_json(folder, record)


@pytest.mark.parametrize(
    ("axes", "override", "key"),
    [
        ({"controller.Kd": {"values": [300.0, 700.0]}}, None, "axes.controller.Kd.values[1]"),
        ({"controller.Kk": {"values": [30.0, 60.0]}}, None, "axes.controller.K"),
        (KD, {"simulation": {"t_end": 0.1, "output_rate": 200.0}}, "base.simulation.t_end"),
    ],
)
def test_resume_of_another_sweep_is_refused_naming_the_difference(
    tmp_path, capsys, axes, override, key
):
    folder = tmp_path / "out"
    _fake_folder(folder, sweep_from_mapping(_data(KD)))
    before = listing(folder)
    other = _data(axes) | ({"overrides": override} if override else {})
    path = tmp_path / "other.toml"
    path.write_text(toml_dumps(other), encoding="utf-8")
    args = ["sweep", str(path), "--out", str(folder), "--resume", "--scheduler", "inline"]
    code, _, err = run_cli(args, capsys)
    assert code == 2
    line = assert_one_line_error(err, "--resume")
    assert key in line and "another sweep" in line
    assert listing(folder) == before


def test_rows_without_sweep_json_must_be_this_sweeps(tmp_path):
    folder = tmp_path / "out"
    _fake_folder(folder, sweep_from_mapping(_data({"controller.Kd": {"values": [111.0]}})))
    (folder / "sweep.json").unlink()
    with pytest.raises(InputError) as info:
        run_sweep(sweep_from_mapping(_data(KD)), folder, scheduler="inline", resume=True)
    assert info.value.field == "--resume" and "not in this sweep" in info.value.message


def test_a_damaged_row_file_is_refused_without_resume(tmp_path, capsys):
    folder = tmp_path / "out"
    _fake_folder(folder, sweep_from_mapping(_data(KD)))
    (part,) = (folder / "rows").glob("part-*.parquet")
    part.write_bytes(part.read_bytes()[:40])
    path = _write_sweep(tmp_path, KD)
    code, _, err = run_cli(["sweep", str(path), "--out", str(folder), "--scheduler", "inline"],
                           capsys)  # fmt: skip
    assert code == 2
    assert_one_line_error(err, "--out")
    assert "ArrowInvalid" not in err


def test_a_sweep_still_running_in_the_folder_is_refused(tmp_path):
    folder = tmp_path / "out"
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        _fake_folder(folder, sweep_from_mapping(_data(KD)), status="running", pid=alive.pid)
        with pytest.raises(InputError) as info:
            run_sweep(sweep_from_mapping(_data(KD)), folder, scheduler="inline", resume=True)
        assert f"pid {alive.pid}" in info.value.message
    finally:
        alive.kill()
        alive.wait()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_marks_the_sweep_interrupted(tmp_path, signum):
    def on_event(kind, data):
        if kind == "start":
            raise Interrupted(signum)

    with pytest.raises(Interrupted):
        run_sweep(sweep_from_mapping(_data(KD)), tmp_path, scheduler="inline", on_event=on_event)
    record = json.loads((tmp_path / "sweep.json").read_text())
    assert record["status"] == "interrupted" and "finished" in record


def test_an_error_after_the_bar_started_is_one_line(tmp_path, capsys, monkeypatch):
    from pathfollow.sweep import execution

    def broken(task):
        raise PathfollowError("cannot write the rows: disk full")

    monkeypatch.setattr(execution, "run_batch", broken)
    path = _write_sweep(tmp_path, KD)
    out = tmp_path / "out"
    code, _, err = run_cli(["sweep", str(path), "--out", str(out), "--scheduler", "inline"], capsys)
    assert code == 1
    line = assert_one_line_error(err)
    assert line.startswith("run failed:") and "disk full" in line
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"


# ------------------------------------------------------------------------ one real variant


@pytest.mark.slow
def test_a_killed_sweep_with_a_damaged_row_file_resumes_and_recomputes(tmp_path, capsys):
    path = _write_sweep(tmp_path, {"controller.Kd": {"values": [500.0]}})
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "--scheduler", "inline"]
    code, _, err = run_cli(args, capsys)
    assert code == 0, err
    (part,) = (out / "rows").glob("part-*.parquet")
    good = part.read_bytes()
    part.write_bytes(good[: len(good) // 2])
    # As SIGKILL leaves it: "running", by a process that is gone.
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    record = json.loads((out / "sweep.json").read_text())
    write_sweep_json(out, record | {"status": "running", "pid": gone.pid})
    code, stdout, err = run_cli([*args, "--resume"], capsys)
    assert code == 0, err
    # Besides the finished bar, one line: the damaged file by name, and what happens to it.
    lines = [ln for ln in err.splitlines() if ln.strip() and "variants ·" not in ln]
    assert len(lines) == 1 and lines[0].startswith("warning:") and part.name in lines[0], err
    assert "cannot be read" in lines[0] and "run again" in lines[0]
    assert "interrupted" in stdout
    record = json.loads((out / "sweep.json").read_text())
    assert record["status"] == "completed" and record["computed_now"] == 1
    assert record["resumed"] == {"status": "interrupted", "killed": True,
                                 "started": record["resumed"]["started"]}  # fmt: skip
    assert (out / "damaged" / part.name).is_file()
    import pyarrow.parquet as pq

    assert pq.read_table(out / "rows").num_rows == 1
