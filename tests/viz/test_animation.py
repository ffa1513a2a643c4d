"""The robot drawing, the GIF and the snapshot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageChops
from viz_synthetic import HALF_TRACK, LINK3, MOUNT_H, R_WHEEL, SyntheticRun, end_effector, truncate

from pathfollow.viz import animation as an
from pathfollow.viz.robot_drawing import ROLE_STYLES


def _gif_frames(path: Path) -> list[Image.Image]:
    frames = []
    with Image.open(path) as im:
        assert im.format == "GIF"
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(im.convert("RGB"))
    return frames


def _poses(run: SyntheticRun, ks: list[int]) -> list[an.RobotPose]:
    return an.RobotDrawer(run.meta["model"]).poses(run.traj["q"][ks])


def test_robot_tip_is_the_end_effector(synthetic_run: SyntheticRun) -> None:
    q = synthetic_run.traj["q"]
    ks = [0, 500, 2000, len(q) - 1]
    for k, pose in zip(ks, _poses(synthetic_run, ks), strict=True):
        np.testing.assert_allclose(pose.tip, end_effector(q[k]), atol=1e-12)
        np.testing.assert_allclose(pose.tip, synthetic_run.traj["p"][k], atol=1e-12)
        foot, mount, carriage = pose.skeleton
        # Links 1-2 are vertical: M at height h, the carriage q2 above it.
        np.testing.assert_allclose(foot[:2], mount[:2])
        np.testing.assert_allclose(carriage[:2], mount[:2])
        assert mount[2] == pytest.approx(MOUNT_H)
        assert carriage[2] - mount[2] == pytest.approx(q[k, 4])
        # Link 3 runs from the carriage to the end effector; joints M and carriage marked.
        np.testing.assert_allclose(pose.lines["tool"], [carriage, pose.tip], atol=1e-12)
        assert np.linalg.norm(pose.tip - carriage) == pytest.approx(LINK3)
        np.testing.assert_allclose(pose.markers["link"], [mount, carriage], atol=1e-12)
        np.testing.assert_allclose(pose.top, carriage)
        # The column's foot stands on the box's lid.
        assert foot[2] == pytest.approx(min(R_WHEEL + 0.075, MOUNT_H))


def test_wheels_sit_on_the_axle(synthetic_run: SyntheticRun) -> None:
    q = synthetic_run.traj["q"][1234]
    (pose,) = _poses(synthetic_run, [1234])
    # The box's six faces, then the two wheel discs (right first).
    assert len(pose.polygons) == 8 and pose.face_colors[6:] == [ROLE_STYLES["wheel"].face] * 2
    wheels = np.array(pose.polygons[6:])
    centres = wheels.mean(axis=1)
    np.testing.assert_allclose(centres[:, 2], R_WHEEL, atol=1e-12)
    axle = centres[1] - centres[0]
    assert np.linalg.norm(axle) == pytest.approx(2 * HALF_TRACK)
    # The axle is perpendicular to the heading theta.
    assert axle[:2] @ np.array([np.cos(q[2]), np.sin(q[2])]) == pytest.approx(0.0, abs=1e-12)
    assert axle[:2] @ np.array([-np.sin(q[2]), np.cos(q[2])]) > 0.0
    np.testing.assert_allclose(centres.mean(axis=0)[:2], q[:2], atol=1e-12)
    assert np.linalg.norm(wheels[0] - centres[0], axis=1) == pytest.approx(R_WHEEL)
    # The box stands on the axle, its lid below the mount.
    box = np.concatenate(pose.polygons[:6])
    assert box[:, 2].min() == pytest.approx(R_WHEEL - 0.075)
    assert box[:, 2].max() == pytest.approx(min(R_WHEEL + 0.075, MOUNT_H))


def test_the_drawing_follows_the_parameters() -> None:
    from pathfollow.robot import UnicycleRPRParams, unicycle_rpr

    q = np.array([0.5, -0.2, 0.3, 0.4, 0.1, 0.9])
    params = UnicycleRPRParams(half_track=0.4, link3_length=1.1, mount_height=0.5)
    (pose,) = an.RobotDrawer(unicycle_rpr(params)).poses(q)
    carriage, tip = pose.lines["tool"]
    assert np.linalg.norm(tip - carriage) == pytest.approx(1.1)
    assert carriage[2] == pytest.approx(0.5 + 0.1)
    centres = np.array(pose.polygons[6:]).mean(axis=1)
    assert np.linalg.norm(centres[1] - centres[0]) == pytest.approx(0.8)


def test_writes_an_animated_gif(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    out = an.write_animation(
        synthetic_run.traj,
        tmp_path / "animation.gif",
        model=synthetic_run.meta["model"],
        path_xyz=synthetic_run.meta["path_xyz"],
        fps=10,
        duration_s=2.0,
        scenario_name="synthetic-helix",
    )
    assert out == tmp_path / "animation.gif"
    assert out.stat().st_size < 4_000_000
    frames = _gif_frames(out)
    assert len(frames) == 20
    # The robot moves: the first and last frames differ.
    assert ImageChops.difference(frames[0], frames[-1]).getbbox() is not None
    assert [p.name for p in tmp_path.iterdir()] == ["animation.gif"]


def test_short_run_plays_no_slower_than_real_time(
    tmp_path: Path, synthetic_run: SyntheticRun
) -> None:
    run = truncate(synthetic_run, 1.0)
    out = an.write_animation(run.traj, tmp_path / "a.gif", fps=20, duration_s=12.0)
    assert 10 < len(_gif_frames(out)) <= 21


def test_failed_gif_leaves_the_old_file_intact(
    tmp_path: Path, synthetic_run: SyntheticRun, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "animation.gif"
    target.write_bytes(b"previous complete gif")

    def broken_grab(self: an._BlittedGifWriter, **kwargs: object) -> None:
        raise RuntimeError("renderer crashed")

    monkeypatch.setattr(an._BlittedGifWriter, "grab_frame", broken_grab)
    with pytest.raises(RuntimeError, match="renderer crashed"):
        an.write_animation(synthetic_run.traj, target, fps=5, duration_s=1.0)
    assert target.read_bytes() == b"previous complete gif"
    assert [p.name for p in tmp_path.iterdir()] == ["animation.gif"]


def test_snapshot(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    out = an.write_snapshot(
        synthetic_run.traj,
        tmp_path / "robot-snapshots.png",
        path_xyz=synthetic_run.meta["path_xyz"],
        times=[0.0, 12.0, 25.0, 99.0],  # the last is clipped to the run's end
    )
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 600
    assert out.stat().st_size > 50_000


@pytest.mark.parametrize(("frame", "names"), [("frenet", "TNB"), ("bishop", ("T", "N₁", "N₂"))])
def test_snapshot_and_animation_legends_name_the_frame_that_was_drawn(
    tmp_path: Path, synthetic_run: SyntheticRun, monkeypatch: pytest.MonkeyPatch, frame, names
) -> None:
    # A Bishop run's legend must not call its axes N and B (docs/method.md: S = [T N1 N2]).
    import pathfollow.viz.robot_drawing as rd

    legends: list[list[str]] = []
    real_save = rd.save_figure

    def capture(fig, path, **kwargs):
        legends.append([t.get_text() for t in fig.axes[0].get_legend().get_texts()])
        return real_save(fig, path, **kwargs)

    monkeypatch.setattr(rd, "save_figure", capture)
    an.write_snapshot(synthetic_run.traj, tmp_path / "s.png", frame=frame)
    assert legends[0][-3:] == list(names)

    from matplotlib.axes import Axes

    seen: list[list[str]] = []
    real_axes_legend = Axes.legend

    def axes_legend(self, *args, **kwargs):
        seen.append([h.get_label() for h in kwargs.get("handles", [])])
        return real_axes_legend(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "legend", axes_legend)
    an.write_animation(synthetic_run.traj, tmp_path / "a.gif", fps=2, duration_s=1.0, frame=frame)
    assert seen and seen[0][-3:] == list(names)
