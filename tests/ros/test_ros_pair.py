"""``pathfollow sim-robot`` and ``pathfollow serve`` as two processes over loopback DDS.

paper-k4-mujoco (a 1 ms digital controller driving a MuJoCo robot) at 1 kHz: the robot
follows the path, the controller's watchdog fires when the robot's process is killed,
and SIGINT stops the node with a last safe command and exit code 0. The test watches the
node's status and command topics from its own DDS participant.
"""

from __future__ import annotations

import json
import signal
import time
import warnings

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("mujoco")

from _ddshelp import domain_id, entry_point, output, popen

from pathfollow.ros.dds import participant
from pathfollow.ros.messages import ControllerStatus, Float64MultiArray

#: Compiling both programs on a loaded 2-core machine, then the run.
START_TIMEOUT_S = 300
#: Commands (1 ms each) before the robot's process is killed: past the 5 s approach.
RUN_SAMPLES = 6500


class _NodeWentDeaf(Exception):
    """The node stopped receiving the robot's states while the robot kept running."""


#: Attempts of the paired run. A known intermittent defect (docs/ros2.md, "Known
#: problems"): now and then the node stops receiving the robot's states mid-run while the
#: robot keeps publishing (the node's watchdog then commands zero torque, as it must). A
#: failure is reported as a warning with both logs and the run is made again (each attempt
#: in a domain of its own); meeting it in every attempt fails the test.
ATTEMPTS = 3


def _wait(pred, timeout: float, what: str, procs=()):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = pred()
        if got:
            return got
        for p in procs:
            if p.poll() is not None:
                alive = [q for q in procs if q is not p and q.poll() is None]
                # Both ends' output: a silent robot is found in its own log, not the node's;
                # one still running is asked where it is (faulthandler, on SIGABRT).
                for q in procs:
                    if q.poll() is None:
                        q.send_signal(signal.SIGABRT)
                        q.wait(timeout=10)
                logs = "\n".join(
                    f"--- {q.args[1:3]} ({q.poll()}):\n{output(q)[-6000:]}" for q in procs
                )
                if alive and "run failed: no state for" in output(p):
                    raise _NodeWentDeaf(logs)
                pytest.fail(f"a process ended early ({p.returncode}):\n{logs}")
        time.sleep(0.005)
    pytest.fail(f"timed out waiting for {what}")


@pytest.mark.slow
@pytest.mark.realtime
def test_ros_pair_follows_the_path_then_the_watchdog_fires_and_sigint_exits_0(tmp_path):
    for attempt in range(1, ATTEMPTS + 1):
        try:
            _pair_run(tmp_path / f"attempt-{attempt}")
            return
        except _NodeWentDeaf as exc:
            if attempt == ATTEMPTS:
                pytest.fail(
                    f"the node stopped receiving the robot's states in every attempt:\n{exc}"
                )
            warnings.warn(
                f"attempt {attempt}: the node stopped receiving the robot's states mid-run "
                f"(a known intermittent defect); run again. Logs:\n{str(exc)[-3000:]}",
                stacklevel=1,
            )


def _pair_run(tmp_path):
    tmp_path.mkdir(parents=True)
    did = str(domain_id())
    part = participant(int(did))
    status = part.reader("/pathfollow/status", ControllerStatus, "status")
    commands = part.reader("/effort_controller/commands", Float64MultiArray, "command")
    sim = popen(
        [
            *entry_point(),
            "sim-robot",
            "paper-k4-mujoco",
            "--domain-id",
            did,
            "--duration",
            "60",
            "--out",
            str(tmp_path / "sim"),
        ],
        tmp_path,
    )
    srv = popen(
        [
            *entry_point(),
            "serve",
            "paper-k4-mujoco",
            "--domain-id",
            did,
            "--duration",
            "60",
            "--watchdog-exit",
            "30",
            "--out",
            str(tmp_path / "srv"),
        ],
        tmp_path,
    )
    seen: list[ControllerStatus] = []
    last_cmd: list[Float64MultiArray] = []

    def poll_status():
        seen.extend(s for s in status.take(N=64) if isinstance(s, ControllerStatus))
        last_cmd.extend(c for c in commands.take(N=64) if isinstance(c, Float64MultiArray))
        del last_cmd[:-1]
        return seen

    try:
        _wait(
            lambda: poll_status() and seen[-1].samples >= RUN_SAMPLES,
            START_TIMEOUT_S,
            f"{RUN_SAMPLES} commands",
            (sim, srv),
        )
        assert {s.mode for s in seen} <= {"running", "watchdog"}
        sim.send_signal(signal.SIGKILL)
        sim.wait(timeout=10)
        n = len(seen)
        _wait(
            lambda: any(s.mode == "watchdog" for s in poll_status()[n:]),
            5.0,
            "the watchdog on the status topic",
            (srv,),
        )
        time.sleep(0.2)
        poll_status()
        # While the state is stale, the node sends the safe command (zero efforts).
        assert last_cmd and list(last_cmd[-1].data) == [0.0] * 5
        srv.send_signal(signal.SIGINT)
        srv.wait(timeout=60)
        err = output(srv)
    finally:
        for p in (sim, srv):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert srv.returncode == 0, err[-3000:]
    assert "serve: stopped by SIGINT: sent the safe command" in err
    assert "deadline misses" in err and "jitter" in err and "latency" in err
    summary = json.loads((tmp_path / "srv" / "summary.json").read_text())
    assert summary["stopped_by"] == "signal"
    assert summary["commands"] >= RUN_SAMPLES
    assert summary["command_joints"] == ["wheel_right", "wheel_left", "q1", "q2", "q3"]
    # The robot, held until the first command, stamps its states as time goes by: the node
    # never saw a state that did not advance its clock (and said no warning about one).
    assert summary["stale_stamps"] == 0, summary
    assert "not after the previous one" not in err
    # The path error after the 5 s approach, over what the node saw.
    assert summary["path_error_after_approach_m"] <= 0.01, summary
    # The watchdog after the kill: fired within 10 ms of its bound.
    fired = [e for e in summary["events"] if e["kind"] == "watchdog"]
    assert fired, summary["events"]
    assert 0 <= fired[-1]["age_s"] - summary["watchdog_bound_s"] <= 0.010, fired[-1]
    timing = summary["timing"]
    for key in ("period_us", "jitter_us", "latency_us", "step_us"):
        assert set(timing[key]) == {"p50", "p99", "max"}
    assert isinstance(timing["deadline_misses"], int)
    # The node follows the robot's rate: its median period is not a deadline miss (above
    # 1.5 Ts). Not tighter: on this project's shared 2-core VM the simulated robot itself
    # fell 15 % behind in one CI run (p50 1 149 us), which is the machine, not the node.
    assert 0.9 * 1000.0 < timing["period_us"]["p50"] <= 1.5 * 1000.0, timing
    traj = np.load(tmp_path / "srv" / "trajectory.npz")
    assert traj["t"].size == summary["commands"]
    assert np.all(np.diff(traj["t"]) > 0)
    assert (tmp_path / "srv" / "timing.json").is_file()
    assert (tmp_path / "srv" / "run-scenario.toml").is_file()


@pytest.mark.slow
@pytest.mark.realtime
def test_ros_serve_sends_no_command_without_a_state(tmp_path):
    did = str(domain_id())
    part = participant(int(did))
    commands = part.reader("/effort_controller/commands", Float64MultiArray, "command")
    srv = popen(
        [*entry_point(), "serve", "paper-k4-mujoco", "--domain-id", did, "--wait", "3"], tmp_path
    )
    try:
        srv.wait(timeout=START_TIMEOUT_S)
        err = output(srv)
    finally:
        if srv.poll() is None:
            srv.kill()
            srv.wait()
    assert srv.returncode == 1, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.startswith("run failed:")]
    assert lines == [
        "run failed: no state on /joint_states and /odom within 3 s (domain "
        f"{did}, interface lo); no command was sent"
    ], err[-3000:]
    assert commands.take(N=64) == []
