"""Files and figures of robots other than the reference one: sizes and names from the model.

The reference robot keeps exactly the names it always had (CSV headers, figure labels);
robots with other sizes get one column, curve and legend entry per entry of their ``q``,
``z`` and ``u``, and the generic drawer draws them from their frames and shapes.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import pytest
from fake_robots import BareChainRobot, ChainRobot, trajectory
from PIL import Image

from _compiles import CompileCounter
from pathfollow.robot import unicycle_rpr
from pathfollow.sim.io import csv_columns, write_trajectory_csv
from pathfollow.viz.animation import write_animation
from pathfollow.viz.error_plots import plot_errors, plot_reference
from pathfollow.viz.input_plots import plot_controls, plot_controls_knots
from pathfollow.viz.robot_drawing import RobotDrawer
from pathfollow.viz.run_figures import RUN_FIGURE_NAMES, write_run_figures

#: The first two lines of the reference robot's trajectory.csv before the labels came from
#: the model (pathfollow 0.1.0, ``pathfollow run paper-k4``).
REFERENCE_CSV_HEAD = (
    "# units: s,-,m,m,rad,rad,m,rad,rad/s,rad/s,rad/s,m/s,rad/s,rad/s,rad/s,rad/s,m/s,rad/s,"
    "N m,N m,N m,N,N m,m,m,m,m,m,m,m,m,m,m,m,m,1/m,1/m\n"
    "t,path_param,q_x,q_y,q_theta,q_q1,q_q2,q_q3,z_omega_R,z_omega_L,z_q1dot,z_q2dot,z_q3dot,"
    "z_ref_omega_R,z_ref_omega_L,z_ref_q1dot,z_ref_q2dot,z_ref_q3dot,controls_tau_R,"
    "controls_tau_L,controls_tau_1,controls_f_2,controls_tau_3,d_1,d_2,d_3,d_des_1,d_des_2,"
    "d_des_3,p_x,p_y,p_z,r_x,r_y,r_z,curvature,torsion\n"
)


@pytest.fixture(scope="module", params=[4, 8], ids=["n_m=4", "n_m=8"])
def chain(request: pytest.FixtureRequest) -> ChainRobot:
    """A wrist-sized arm (n_z = 6) and a TIAGo-sized one (n_z = 10), one prismatic lift."""
    return ChainRobot(n_m=request.param)


def _head(path: Path) -> str:
    with open(path, encoding="utf-8") as fh:
        return fh.readline() + fh.readline()


def test_the_reference_robot_keeps_its_names() -> None:
    lab = unicycle_rpr().labels
    assert lab.q == ("x", "y", "theta", "q1", "q2", "q3")
    assert lab.q_units == ("m", "m", "rad", "rad", "m", "rad")
    assert lab.z == ("omega_R", "omega_L", "q1dot", "q2dot", "q3dot")
    assert lab.z_units == ("rad/s", "rad/s", "rad/s", "m/s", "rad/s")
    assert lab.u == ("tau_R", "tau_L", "tau_1", "f_2", "tau_3")
    assert lab.u_units == ("N m", "N m", "N m", "N", "N m")
    assert lab.q_tex == ("x", "y", r"\theta", "q_1", "q_2", "q_3")
    assert lab.z_tex == (r"\omega_R", r"\omega_L", r"\dot q_1", r"\dot q_2", r"\dot q_3")
    assert lab.u_tex == (r"\tau_R", r"\tau_L", r"\tau_1", "f_2", r"\tau_3")
    assert unicycle_rpr(closed_form=False).labels == lab


def test_the_reference_csv_header_is_unchanged(tmp_path: Path) -> None:
    model = unicycle_rpr()
    traj = trajectory(model, n=5)
    out = write_trajectory_csv(tmp_path / "trajectory.csv", traj, labels=model.labels)
    assert _head(out) == REFERENCE_CSV_HEAD


def test_csv_columns_come_from_the_model(tmp_path: Path, chain: ChainRobot) -> None:
    traj = trajectory(chain, n=7)
    out = write_trajectory_csv(tmp_path / "trajectory.csv", traj, labels=chain.labels)
    units, names = (line.split(",") for line in _head(out).splitlines())
    joints = chain.joint_names
    assert names[2 : 5 + len(joints)] == ["q_x", "q_y", "q_theta", *(f"q_{j}" for j in joints)]
    assert [n for n in names if n.startswith("controls_")] == [
        "controls_tau_R",
        "controls_tau_L",
        *(f"controls_{'f' if j == 'lift' else 'tau'}_{j}" for j in joints),
    ]
    assert len(names) == len(units) == 2 + chain.n_q + 3 * chain.n_z + 12 + 2
    lift = names.index("z_liftdot")
    assert units[lift] == "m/s" and units[lift - 1] == "rad/s"
    data = np.loadtxt(out, delimiter=",", skiprows=2)
    np.testing.assert_array_equal(data[:, names.index("z_ref_pitch_1dot")], traj["z_ref"][:, 4])
    # Without labels the robot's columns are numbered; labels of the wrong size fail.
    assert csv_columns(None, {"q": 3})["q"] == (("",), ("1", "2", "3"))
    with pytest.raises(ValueError, match="'q'"):
        write_trajectory_csv(tmp_path / "bad.csv", traj, labels=unicycle_rpr().labels)


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


@pytest.mark.slow
def test_figures_have_a_curve_per_entry(tmp_path: Path, chain: ChainRobot) -> None:
    traj = trajectory(chain)
    knots = [4.0, 8.0]
    n_eta, n_m, n_z = chain.n_eta, chain.n_m, chain.n_z
    lab = chain.labels

    fig = plot_reference(traj, model=chain, knot_times=knots)
    assert len(fig.axes) == 3
    _, ax_w, ax_j = fig.axes
    assert len(_legend_texts(ax_w)) == n_eta
    arm = _legend_texts(ax_j)
    assert len(arm) == n_m and lab.z_tex[-1] in arm[-1]
    assert ax_j.get_ylabel() == f"$z_{{ref,3..{n_z}}}$ [rad/s; m/s]"

    fig = plot_errors(traj, model=chain)
    assert len(_legend_texts(fig.axes[3])) == n_z

    fig = plot_controls(traj, model=chain, knot_times=knots)
    ax_t, ax_f = fig.axes  # torques, and the lift's force: two panels
    assert len(_legend_texts(ax_t)) == n_z - 1 + 1  # the torques and the knot marker
    assert _legend_texts(ax_f)[0] == f"$u_{{{4}}} = {lab.u_tex[3]}$"
    assert ax_t.get_ylabel() == "torque [N·m]" and ax_f.get_ylabel() == "force [N]"
    # Many entries get a second legend column rather than a legend taller than the panel.
    assert ax_t.get_legend()._ncols == (2 if n_z - 1 > 8 else 1)

    fig = plot_controls_knots(traj, model=chain, knot_times=knots)
    assert len(fig.axes) == 2 * len(knots)
    assert len(fig.legends[0].get_texts()) == n_z + 1

    written = write_run_figures(traj, tmp_path, knot_times=knots, model=chain)
    assert [p.name for p in written] == [*RUN_FIGURE_NAMES, "robot-snapshots.png"]
    for path in written:
        with Image.open(path) as im:
            assert im.format == "PNG" and im.size[0] > 500


def test_a_robot_without_prismatic_joints_has_one_input_panel() -> None:
    robot = ChainRobot(n_m=3, lift=False)
    traj = trajectory(robot)
    fig = plot_controls(traj, model=robot)
    (ax,) = fig.axes
    assert ax.get_title(loc="left") == "(a) wheels and revolute joints"
    assert len(plot_controls_knots(traj, model=robot, knot_times=[5.0]).axes) == 1


def test_the_figures_refuse_a_trajectory_of_another_robot(chain: ChainRobot) -> None:
    traj = trajectory(chain)
    with pytest.raises(ValueError, match=r"'q'.*n_q"):
        plot_controls(traj)  # the reference robot's sizes by default


def test_the_drawer_follows_the_frames(chain: ChainRobot) -> None:
    traj = trajectory(chain, n=9)
    q = traj["q"]
    drawer = RobotDrawer(chain)
    poses = drawer.poses(q)
    frames = np.asarray(jax.vmap(chain.frame_transforms)(q))
    n_links = chain.n_m - 2  # pitch joints
    for k, pose in enumerate(poses):
        np.testing.assert_allclose(pose.tip, traj["p"][k], atol=1e-12)
        # One chain from the shoulder (frame 1) to the end effector: the platform's body
        # stands for its segment from the floor.
        np.testing.assert_allclose(pose.skeleton, frames[k, 1:, :3, 3], atol=1e-12)
        assert np.allclose(pose.top, pose.tip)
        # Box (6), two tubes (22 each), the shoulder's three discs, the lift's box (6).
        assert len(pose.polygons) == 6 + 2 * 22 + 3 + 6 == len(pose.face_colors)
        assert len(pose.markers["link"]) == n_links
        tool = pose.lines["tool"]
        assert tool.shape == (2, 3) and np.allclose(tool[1], pose.tip)
        # The link lines: one segment per link, NaN rows between them.
        assert np.isnan(pose.lines["link"][:, 0]).sum() == n_links - 2
    points = drawer.points(q)
    assert np.all(points.min(axis=0) <= traj["p"].min(axis=0))
    assert points[:, 2].min() == pytest.approx(0.0, abs=1e-12)


def test_the_drawer_compiles_once_for_any_number_of_poses(chain: ChainRobot) -> None:
    """A figure's few poses and an animation's many go through one compiled program (rows
    in blocks), each pose as if drawn alone."""
    q = trajectory(chain, n=600)["q"]
    drawer = RobotDrawer(chain)
    alone = drawer.poses(q[-1:])
    counter = CompileCounter()
    many = drawer.poses(q)
    assert counter.count == 0 and len(many) == 600
    np.testing.assert_array_equal(many[-1].tip, alone[0].tip)
    np.testing.assert_array_equal(many[-1].skeleton, alone[0].skeleton)


def test_a_robot_without_shapes_is_its_skeleton() -> None:
    robot = BareChainRobot(n_m=4)
    q = trajectory(robot, n=3)["q"]
    (pose,) = RobotDrawer(robot).poses(q[1])
    frames = np.asarray(robot.frame_transforms(q[1]))
    # Every body's frame, from the platform on the floor up the chain.
    np.testing.assert_allclose(pose.skeleton, frames[:, :3, 3], atol=1e-12)
    assert pose.polygons == [] and pose.lines == {} and pose.markers == {}


@pytest.mark.slow
def test_snapshot_and_animation_of_other_robots(tmp_path: Path, chain: ChainRobot) -> None:
    for robot in (chain, BareChainRobot(n_m=chain.n_m)):
        traj = trajectory(robot)
        out = write_animation(traj, tmp_path / "a.gif", model=robot, fps=5, duration_s=2.0)
        with Image.open(out) as im:
            assert im.format == "GIF" and im.n_frames == 10
        write_run_figures(traj, tmp_path, knot_times=[5.0], model=robot)
        with Image.open(tmp_path / "robot-snapshots.png") as im:
            assert im.format == "PNG"
