"""No result is ever half-written: temp + rename, summary.json last, clean interrupts.

A killed process can leave a hidden ``.<name>.<random>.tmp`` behind (nothing can remove
it), but a file under its final name is always complete: the earlier version or the new
one. SIGKILL is tested at several moments of a write loop that goes through
``runner.write_results`` with large arrays (so the kills land inside writes) and of the
real CLI writing figures; Ctrl-C must exit 130 with one line and leave no temp file.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _relhelp import (
    BASE,
    assert_one_line_error,
    loop_version,
    popen,
    run_cli,
    temp_files,
    write_scenario,
)
from PIL import Image

from pathfollow import runner
from pathfollow.cli import run_cmd
from pathfollow.errors import PathfollowError
from pathfollow.sim import io as sim_io

HERE = Path(__file__).parent
FINAL = ("trajectory.npz", "trajectory.csv", "summary.json")
LOOP_SAMPLES = 10_000
TEMP_NAME = re.compile(r"\.(.+)\.[^.]+\.tmp$")


# --------------------------------------------------------------------- in-process


@pytest.mark.parametrize("exc_type", [ValueError, KeyboardInterrupt])
def test_failed_write_keeps_the_old_file_and_no_temp(tmp_path: Path, exc_type: type) -> None:
    target = tmp_path / "result.bin"
    target.write_bytes(b"old, complete")

    def writer(fh):
        fh.write(b"new but")
        raise exc_type("stop half-way")

    with pytest.raises(exc_type):
        sim_io.write_with_atomic(target, writer)
    assert target.read_bytes() == b"old, complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.bin"]


def test_result_files_are_readable_by_others(tmp_path: Path) -> None:
    written = runner.write_results(
        loop_version(1, 20), tmp_path, figures=False, animation=False, csv=True
    )
    assert {p.name for p in written} == set(FINAL)
    for p in written:
        assert p.stat().st_mode & 0o777 == 0o644, p


def test_summary_is_written_last_and_lists_the_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    renamed: list[str] = []
    real_replace = os.replace

    def record(src, dst):
        renamed.append(Path(dst).name)
        real_replace(src, dst)

    monkeypatch.setattr(sim_io.os, "replace", record)
    runner.write_results(loop_version(3, 50), tmp_path, figures=False, animation=False, csv=True)
    assert renamed[-1] == "summary.json" and sorted(renamed) == sorted(FINAL)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for name, info in summary["files"].items():
        data = (tmp_path / name).read_bytes()
        assert info == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    assert set(summary["files"]) == {"trajectory.npz", "trajectory.csv"}


def test_write_error_is_one_pathfollow_error_and_leaves_no_temp(tmp_path: Path) -> None:
    runner.write_results(loop_version(1, 20), tmp_path, figures=False, animation=False, csv=True)
    old_summary = (tmp_path / "summary.json").read_bytes()
    (tmp_path / "trajectory.csv").unlink()
    (tmp_path / "trajectory.csv").mkdir()  # the rename onto it must fail
    with pytest.raises(PathfollowError) as exc:
        runner.write_results(
            loop_version(2, 20), tmp_path, figures=False, animation=False, csv=True
        )
    assert "trajectory.csv" in str(exc.value) and "\n" not in str(exc.value)
    assert temp_files(tmp_path) == []
    assert (tmp_path / "summary.json").read_bytes() == old_summary  # not reached
    with np.load(tmp_path / "trajectory.npz") as f:
        assert f["t"][0] == 2.0  # written before the failure: complete, new


def test_sigint_in_process_exits_130_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def prepare(scenario: object) -> None:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)  # the handler raises long before this ends
        raise AssertionError("the signal did not interrupt")

    monkeypatch.setattr(runner.pipeline, "prepare", prepare)
    before = signal.getsignal(signal.SIGINT)
    # Whatever started pytest (a background job ignores SIGINT), give main() the default.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        file = write_scenario(tmp_path, BASE)
        code, _, err = run_cli(["run", str(file), "--out", str(tmp_path / "out")], capsys)
        # main() puts the handler back as it found it.
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)
    assert code == 130
    assert "interrupted" in assert_one_line_error(err, "SIGINT")
    assert not (tmp_path / "out").exists()


class _SignalInDel:
    """Takes a SIGINT inside ``__del__``, where Python ignores what its handler raises."""

    def __del__(self) -> None:
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(100_000):  # the handler runs between these bytecodes
            pass


def _lose_a_sigint() -> None:
    _SignalInDel()  # collected at once: the handler's Interrupted is "ignored"


@pytest.mark.parametrize(
    ("asks_again", "debug"),
    [(True, False), (False, False), (True, True)],
    ids=["next-file", "end-of-command", "debug"],
)
def test_a_sigint_whose_raise_python_ignored_still_interrupts(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    asks_again: bool,
    debug: bool,
) -> None:
    # As seen in CI: the signal landed in a garbage-collector callback of jaxlib's, the
    # raise was dropped ("Exception ignored in ...") and the run finished with exit 0.
    written = tmp_path / "next.txt"

    def run_scenario(*args: object, **kwargs: object) -> SimpleNamespace:
        _lose_a_sigint()
        if asks_again:
            sim_io.write_text_atomic(written, "a result file after the signal\n")
        return SimpleNamespace(result=SimpleNamespace(summary={}), out=tmp_path / "out")

    monkeypatch.setattr(runner, "run_scenario", run_scenario)
    monkeypatch.setattr(run_cmd, "summary_table", lambda summary, out: "")
    before = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        file = write_scenario(tmp_path, BASE)
        argv = ["run", str(file), "--out", str(tmp_path / "out"), *(["--debug"] * debug)]
        code, _, err = run_cli(argv, capsys)
    finally:
        signal.signal(signal.SIGINT, before)
    assert code == 130, err
    assert not written.exists() and temp_files(tmp_path) == []
    if debug:
        # The dropped raise, shown as Python shows it: the case this test is about.
        assert "Exception ignored" in err and "Interrupted: SIGINT" in err
    else:
        assert "interrupted" in assert_one_line_error(err, "SIGINT")


_SIGTERM_SELF = """
import os, signal, sys, time
import pathfollow
pathfollow.configure()
from pathfollow import runner
from pathfollow.cli import main

def prepare(scenario):
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(5)

runner.pipeline.prepare = prepare
main(["run", sys.argv[1], "--out", sys.argv[2]])
"""


@pytest.mark.slow
def test_sigterm_exits_143_with_one_line(tmp_path: Path) -> None:
    # In a subprocess: without pathfollow's handler, SIGTERM would end pytest itself.
    file = write_scenario(tmp_path, BASE)
    proc = popen([sys.executable, "-c", _SIGTERM_SELF, str(file), str(tmp_path / "out")])
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "interrupted" in assert_one_line_error(err, "SIGTERM")
    assert not (tmp_path / "out").exists()


def test_keyboard_interrupt_inside_a_command_is_not_exit_0(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # typer turns a KeyboardInterrupt into a *returned* 130 when not standalone; main()
    # must still exit 130 and say so (it once exited 0 silently).
    def prepare(scenario: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(runner.pipeline, "prepare", prepare)
    file = write_scenario(tmp_path, BASE)
    code, _, err = run_cli(["run", str(file), "--out", str(tmp_path / "out")], capsys)
    assert code == 130
    assert "interrupted" in assert_one_line_error(err)


# --------------------------------------------------------------------- SIGKILL loop


def _marker_of(folder: Path, name: str) -> int:
    """The version of a final file; parsing it fails if the file is incomplete."""
    path = folder / name
    if name == "trajectory.npz":
        with np.load(path) as f:
            arrays = {k: f[k] for k in f.files}
        assert arrays["q"].shape == (LOOP_SAMPLES, 6)
        return int(arrays["t"][0])
    if name == "trajectory.csv":
        lines = path.read_text().splitlines()
        assert len(lines) == LOOP_SAMPLES + 2
        return int(float(lines[2].split(",")[0]))
    return int(json.loads(path.read_text())["marker"])


class _Versions:
    """Expected bytes of every file of loop version k (written in-process, cached)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.cache: dict[int, dict[str, bytes]] = {}

    def __call__(self, marker: int) -> dict[str, bytes]:
        if marker not in self.cache:
            folder = self.root / f"v{marker}"
            runner.write_results(
                loop_version(marker, LOOP_SAMPLES), folder, figures=False, animation=False, csv=True
            )
            self.cache[marker] = {n: (folder / n).read_bytes() for n in FINAL}
        return self.cache[marker]


def _wait_for(predicate: Callable[[], bool], timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.0002)
    return False


def _tmp_of(folder: Path, name: str) -> Callable[[], bool]:
    prefix = f".{name}."

    def seen() -> bool:
        try:
            return any(e.startswith(prefix) and e.endswith(".tmp") for e in os.listdir(folder))
        except FileNotFoundError:
            return False

    return seen


#: When to kill the write loop: at a temp file of a given result, or some time after the
#: first temp file of any result appeared.
KILL_MOMENTS = [
    ("tmp", "trajectory.npz"),
    ("tmp", "trajectory.csv"),
    ("tmp", "summary.json"),
    ("delay", 0.3),
    ("delay", 1.7),
]


@pytest.mark.slow
def test_sigkill_while_writing_leaves_every_file_complete(tmp_path: Path) -> None:
    versions = _Versions(tmp_path / "expected")
    out = tmp_path / "out"
    runner.write_results(
        loop_version(0, LOOP_SAMPLES), out, figures=False, animation=False, csv=True
    )
    assert all(_marker_of(out, n) == 0 for n in FINAL)
    left_behind, seen_markers = 0, set()
    for kind, arg in KILL_MOMENTS:
        proc = popen([sys.executable, str(HERE / "_write_loop.py"), str(out), str(LOOP_SAMPLES)])
        try:
            if kind == "tmp":
                # The summary's write is short: it may slip between two polls, then the
                # kill lands elsewhere, which is tested just the same.
                _wait_for(_tmp_of(out, str(arg)), timeout=60)
            else:
                assert _wait_for(lambda: bool(temp_files(out)), timeout=60)
                time.sleep(float(arg))
        finally:
            proc.kill()
            proc.wait(timeout=30)
        assert proc.returncode == -signal.SIGKILL, proc.stderr.read()
        tmps = temp_files(out)
        left_behind += bool(tmps)
        for name in sorted(p.name for p in out.iterdir()):
            if name in FINAL:
                continue
            match = TEMP_NAME.match(name)
            assert match and match.group(1) in FINAL, f"unexpected file {name}"
        for name in FINAL:
            marker = _marker_of(out, name)  # raises if half-written
            seen_markers.add(marker)
            assert (out / name).read_bytes() == versions(marker)[name], (kind, arg, name)
        for p in tmps:  # as a user would, before the next kill
            p.unlink()
    # The kills did land inside writes: otherwise this test would prove nothing.
    assert left_behind >= 2, "no kill caught a write in progress"
    assert len(seen_markers) >= 2


# --------------------------------------------------------------------- real CLI, slow


def _replay(source: Path, out: Path, scenario: Path) -> object:
    args = [str(HERE / "_replay_run.py"), str(source), "--", "run", str(scenario)]
    return popen([sys.executable, *args, "--out", str(out), "--no-animation", "--csv"])


def _check_complete(out: Path, first: Path) -> dict[str, str]:
    """Every final file under ``out`` is the first run's version or the replay's, whole.

    Returns
    -------
    dict
        ``relative name -> "old" | "new"``.
    """
    from _replay_run import replayed_trajectory

    new_traj = replayed_trajectory(first)
    state = {}
    for path in sorted(out.rglob("*")):
        if not path.is_file():
            continue
        rel = path.relative_to(out).as_posix()
        if TEMP_NAME.match(path.name):
            continue
        old = (first / rel).read_bytes()
        data = path.read_bytes()
        if data == old:
            state[rel] = "old"
            continue
        state[rel] = "new"
        if path.suffix == ".npz":
            with np.load(path) as f:
                for k, v in new_traj.items():
                    np.testing.assert_array_equal(f[k], v)
        elif path.suffix == ".json":
            assert json.loads(data)["replayed"] is True
        elif path.suffix == ".csv":
            assert len(data.splitlines()) == len(old.splitlines())
        elif path.suffix == ".png":
            with Image.open(path) as im:
                im.verify()
        elif path.suffix == ".html":
            # report.html, written after summary.json: whole when it ends its document.
            assert data.rstrip().endswith(b"</html>")
        else:
            raise AssertionError(f"unexpected file {rel}")
    assert set(state) == _rel_files(first), "a result file went missing"
    return state


def _rel_files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_real_cli_killed_or_interrupted_while_writing(
    real_runs: SimpleNamespace, tmp_path: Path
) -> None:
    """Three replays into copies of the first run's folder, side by side.

    ``kill``: SIGKILL while a figure is being written; ``interrupt``: SIGINT then;
    ``alone``: left to finish, which shows the harness writes a whole folder when nobody
    interrupts it (the other two would prove little otherwise).
    """
    first = real_runs.first
    assert (first / "figures").is_dir() and any((first / "figures").glob("*.png"))
    outs = {label: tmp_path / label for label in ("kill", "interrupt", "alone")}
    for out in outs.values():
        shutil.copytree(first, out)
    procs = {k: _replay(first, out, real_runs.scenario) for k, out in outs.items()}
    pending = {"kill", "interrupt"}
    deadline = time.monotonic() + 600
    while pending and time.monotonic() < deadline:
        for k in list(pending):
            if temp_files(outs[k] / "figures"):
                if k == "interrupt":
                    procs[k].send_signal(signal.SIGINT)
                else:
                    procs[k].kill()
                pending.discard(k)
            elif procs[k].poll() is not None:
                pending.discard(k)
        time.sleep(0.0005)
    results = {k: (p.communicate(timeout=300), p.returncode) for k, p in procs.items()}

    (_, err), code = results["alone"]
    assert code == 0, err
    state = _check_complete(outs["alone"], first)
    assert set(state.values()) >= {"new"} and state["summary.json"] == "new"
    assert state["trajectory.npz"] == "new" and temp_files(outs["alone"]) == []

    (_, err), code = results["kill"]
    assert code == -signal.SIGKILL, f"exited {code} before the kill\n{err}"
    state = _check_complete(outs["kill"], first)
    # Killed among the figures: the trajectory was already replaced, the summary not yet.
    assert state["trajectory.npz"] == "new" and state["summary.json"] == "old"

    (_, err), code = results["interrupt"]
    assert code == 130, err
    assert "interrupted" in assert_one_line_error(err, "SIGINT")
    assert temp_files(outs["interrupt"]) == [], "Ctrl-C left a temporary file"
    state = _check_complete(outs["interrupt"], first)
    assert state["trajectory.npz"] == "new" and state["summary.json"] == "old"
