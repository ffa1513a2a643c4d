"""Every run is bounded before it starts and can be stopped while it runs.

* work out of proportion (a mistyped sample time, a huge geometry table) is a one-line
  error naming the field, before any work;
* SIGINT and SIGTERM stop a running digital or continuous loop within a second or two,
  with a partial trajectory of valid samples and the exit code 128 + signal;
* a run that completes with torques far beyond physical says so.
"""

from __future__ import annotations

import copy
import json
import re
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _relhelp import BASE, PAPER_POINTS, assert_one_line_error, entry_point, popen, write_scenario

LONG_DIGITAL = {
    **copy.deepcopy(BASE),
    "name": "long-digital",
    "path": {"control_points": PAPER_POINTS, "degree": 4, "domain": [0.0, 20.0]},
    # 4 * 10^6 controller samples: minutes of work, valid.
    "controller": {"Kk": 50.0, "Kd": 500.0, "sample_time": 1e-5},
    "simulation": {"output_rate": 1000.0, "t_end": 40.0},
}


def _run(args: list[str], timeout: float = 300) -> tuple[int, str, str, float]:
    t0 = time.perf_counter()
    proc = popen([*entry_point(), *args])
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err, time.perf_counter() - t0


@pytest.mark.slow
def test_a_mistyped_sample_time_is_rejected_before_any_work(tmp_path: Path):
    data = copy.deepcopy(LONG_DIGITAL)
    data["controller"]["sample_time"] = 1e-9  # meant 1e-4: 4 * 10^10 samples
    scenario = write_scenario(tmp_path, data)
    code, _, err, seconds = _run(["run", str(scenario), "--out", str(tmp_path / "out")])
    assert code == 2
    line = assert_one_line_error(err, "controller.sample_time")
    assert "simulation.max_samples" in line
    assert seconds < 30 and not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_huge_geometry_table_is_rejected_at_once(tmp_path: Path):
    code, _, err, _ = _run(["path", "paper-k4", "--samples", "1000000000", "--out", str(tmp_path)])
    assert code == 2
    assert_one_line_error(err, "--samples")
    assert not any(tmp_path.iterdir())


def _interrupt(
    tmp_path: Path, data: dict, signum: int, after: float | None
) -> tuple[int, str, Path]:
    """Start a run, signal it, return its exit code, stderr and partial trajectory.

    ``after``: seconds to wait before the signal; None: until the run's first progress
    line (its program compiled or loaded, a first segment or chunk simulated).
    """
    scenario = write_scenario(tmp_path, data)
    out = tmp_path / "out"
    proc = popen([*entry_point(), "run", str(scenario), "--out", str(out), "--no-figures"])
    lines: list[str] = []
    simulating = threading.Event()

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if "s simulated" in line:
                simulating.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if after is None:
        assert simulating.wait(timeout=600), "no progress line: " + "".join(lines)
    else:
        time.sleep(after)
    assert proc.poll() is None, "the run ended before it was interrupted"
    t0 = time.perf_counter()
    proc.send_signal(signum)
    proc.wait(timeout=60)
    assert time.perf_counter() - t0 < 2.0, "the signal took effect only after 2 s"
    reader.join(timeout=10)
    return proc.returncode, "".join(lines), out / "trajectory.partial.npz"


def _check_partial(path: Path, err: str) -> np.lib.npyio.NpzFile:
    assert path.exists(), err
    arrays = np.load(path)
    for key in ("t", "q", "z", "path_param"):
        assert np.all(np.isfinite(arrays[key])), key
    n = arrays["t"].size
    assert all(arrays[k].shape[0] == n for k in arrays)
    assert "interrupted" in err and "Traceback" not in err
    return arrays


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_long_digital_run_stops_on_a_signal(tmp_path: Path, signum, code):
    # At its first progress line the run has simulated a chunk: the signal finds it running.
    got, err, partial = _interrupt(tmp_path, LONG_DIGITAL, signum, after=None)
    assert got == code, err
    arrays = _check_partial(partial, err)
    # Samples were computed before the signal, and they are kept.
    assert arrays["t"].size > 0 and "controls" in arrays
    # It names the time it reached: the start of the saved interval under way.
    reached = float(re.search(r"interrupted at t = ([-+0-9.e]+) s", err).group(1))
    assert reached == pytest.approx(arrays["t"][-1] + 1e-3, abs=1e-9)


@pytest.mark.slow
def test_a_continuous_run_stops_on_sigint(tmp_path: Path):
    data = copy.deepcopy(LONG_DIGITAL)
    data["controller"]["sample_time"] = 0.0
    # The path crossed in 1000 s (~10^5 solver steps, half a minute or more of solving),
    # so that with a warm compilation cache the signal still finds it simulating.
    data["reference"]["udot"] = 0.02
    data["simulation"] = {"output_rate": 100.0, "t_end": 1000.0}
    got, err, partial = _interrupt(tmp_path, data, signal.SIGINT, after=8.0)
    # Whether it was still compiling (an empty cache) or already integrating: it stops.
    assert got == 130, err
    _check_partial(partial, err)


@pytest.mark.slow
def test_an_implausible_result_is_flagged(tmp_path: Path):
    data = copy.deepcopy(BASE)
    data["controller"]["Kd"] = 1e12
    # The paper's step start: the initial velocity error times K_d is what explodes (a soft
    # start begins with z = z_ref and asks for nothing implausible).
    data["reference"]["udot_ramp"] = 0.0
    scenario = write_scenario(tmp_path, data)
    code, _, err, _ = _run(["run", str(scenario), "--out", str(tmp_path / "o"), "--no-figures",
                            "--no-animation"])  # fmt: skip
    assert code == 0, err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert len(summary["warnings"]) == 1 and "implausible" in summary["warnings"][0]
    assert "controls[0]" in summary["warnings"][0]
    assert [ln for ln in err.splitlines() if "warning: implausible" in ln]


def test_plausible_runs_have_no_warnings():
    from pathfollow.runner import implausible

    t = np.linspace(0, 1, 11)
    traj = {"t": t, "controls": np.ones((11, 5)) * 950.0, "z": np.ones((11, 5))}
    assert implausible(traj) == []
    traj["controls"][4, 3] = -2e6
    (warning,) = implausible(traj)
    assert "controls[3]" in warning and "t = 0.4 s" in warning
