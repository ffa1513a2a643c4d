"""
Controller and simulated robot over DDS
=======================================

``pathfollow serve`` runs the digital controller as a ROS 2 node: joint states and
odometry in, joint efforts out, over Cyclone DDS with ROS 2's topic and type names.
``pathfollow sim-robot`` is a robot at the other end: here paper-k4-mujoco's MuJoCo robot,
simulated in real time at 1 kHz. The two run as separate processes on the loopback
interface (the default: no packet leaves the machine), in a DDS domain of their own, for
three seconds; then the node's run folder tells what it saw, what it sent and when.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

# Each command as a user would type it, in its own process.
PATHFOLLOW = [sys.executable, "-c", "from pathfollow.cli import main; main()"]
domain = str(150 + os.getpid() % 50)  # a domain of its own: other pairs do not meet it
out = Path(tempfile.mkdtemp(prefix="ros-pair-"))
common = ["paper-k4-mujoco", "--domain-id", domain, "--duration", "3"]


def run_pair():
    """The robot, then the node; both logs once both have ended."""
    # The robot's log goes to a file: a pipe read only at the end could fill and stall it.
    with (out / "robot.log").open("w") as log:
        robot = subprocess.Popen([*PATHFOLLOW, "sim-robot", *common, "--out", str(out / "robot")],
                                 stderr=log, text=True)  # fmt: skip
    node = subprocess.Popen([*PATHFOLLOW, "serve", *common, "--out", str(out / "node")],
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    _, node_log = node.communicate(timeout=300)
    robot.wait(timeout=60)
    return node, robot, node_log, (out / "robot.log").read_text()


node, robot, node_log, robot_log = run_pair()
for _ in range(2):
    if not (node.returncode and "run failed: no state for" in node_log):
        break
    # A known intermittent problem (docs/ros2.md, "Known problems"): the node stopped
    # receiving the robot's states mid-run; its watchdog held the robot. Once more:
    print(node_log.strip().splitlines()[-1], "-- running the pair once more")
    node, robot, node_log, robot_log = run_pair()
print(node_log.strip())
print("\n".join(line for line in robot_log.splitlines() if "sim-robot: " in line))
assert node.returncode == 0, "the node failed (its log is above)"
assert robot.returncode == 0, "the simulated robot failed (its log is above)"

# %%
# What the node saw and sent, one row per command.
summary = json.loads((out / "node" / "summary.json").read_text())
with np.load(out / "node" / "trajectory.npz") as data:
    traj = dict(data)
shutil.rmtree(out)
t, err = traj["t"], traj["path_error"]
period = np.diff(traj["received"]) * 1e3
print(f"{summary['commands']} commands in the order {', '.join(summary['command_joints'])}")

fig, axes = plt.subplots(3, 1, figsize=(9, 8), layout="constrained")
axes[0].semilogy(t, np.maximum(err, 1e-9))
axes[0].set_ylabel(r"$\|d - d_d\|$ [m]")
axes[0].set_xlabel("controller time t [s]")
axes[0].set_title("path error of the MuJoCo robot driven over DDS")
axes[1].plot(t[1:], period, lw=0.6, label="state period")
axes[1].plot(t, traj["latency"] * 1e3, lw=0.6, label="state → command latency")
axes[1].plot(t, traj["step_time"] * 1e3, lw=0.6, label="controller step")
axes[1].set_ylabel("[ms]")
axes[1].set_xlabel("controller time t [s]")
axes[1].set_ylim(0, 3)
axes[1].legend(ncols=3)
axes[2].hist(period, bins=np.linspace(0, 3, 61), log=True)
axes[2].axvline(1.5, color="C3", ls="--", label="deadline (1.5 Ts)")
axes[2].set_xlabel("state period [ms]")
axes[2].set_ylabel("count")
axes[2].legend()
plt.show()
