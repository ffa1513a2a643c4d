"""The robot drawing, the GIF and the snapshot."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image, ImageChops
from viz_synthetic import HALF_TRACK, LINK3, MOUNT_H, R_WHEEL, SyntheticRun, end_effector, truncate

from pathfollow.viz import animation as an


def _gif_frames(path: Path) -> list[Image.Image]:
    frames = []
    with Image.open(path) as im:
        assert im.format == "GIF"
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(im.convert("RGB"))
    return frames


def test_robot_tip_is_the_end_effector(synthetic_run: SyntheticRun) -> None:
    q = synthetic_run.traj["q"]
    for k in (0, 500, 2000, len(q) - 1):
        parts = an.robot_parts(q[k])
        np.testing.assert_allclose(parts.link3[1], end_effector(q[k]), atol=1e-12)
        np.testing.assert_allclose(parts.link3[1], synthetic_run.traj["p"][k], atol=1e-12)
        foot, mount, carriage = parts.column
        # Links 1-2 are vertical: M at height h, the carriage q2 above it.
        np.testing.assert_allclose(foot[:2], mount[:2])
        np.testing.assert_allclose(carriage[:2], mount[:2])
        assert mount[2] == pytest.approx(MOUNT_H)
        assert carriage[2] - mount[2] == pytest.approx(q[k, 4])
        assert np.linalg.norm(parts.link3[1] - carriage) == pytest.approx(LINK3)


def test_wheels_sit_on_the_axle(synthetic_run: SyntheticRun) -> None:
    q = synthetic_run.traj["q"][1234]
    parts = an.robot_parts(q)
    centres = parts.wheels.mean(axis=1)
    np.testing.assert_allclose(centres[:, 2], R_WHEEL, atol=1e-12)
    axle = centres[1] - centres[0]
    assert np.linalg.norm(axle) == pytest.approx(2 * HALF_TRACK)
    # The axle is perpendicular to the heading theta.
    assert axle[:2] @ np.array([np.cos(q[2]), np.sin(q[2])]) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(centres.mean(axis=0)[:2], q[:2], atol=1e-12)
    assert np.linalg.norm(parts.wheels[0] - centres[0], axis=1) == pytest.approx(R_WHEEL)


def test_robot_shape_from_params() -> None:
    assert an.RobotShape.from_params(None) == an.RobotShape()
    long = an.RobotShape.from_params({"link3_length": 1.0, "half_track": 0.25})
    assert (long.link3_length, long.half_track, long.wheel_radius) == (1.0, 0.25, 0.1)
    short = an.RobotShape.from_params(SimpleNamespace(R=0.2, b=0.4, l=0.1, h=0.5, l3=0.9))
    assert short == an.RobotShape(
        wheel_radius=0.2, half_track=0.4, mount_offset=0.1, mount_height=0.5, link3_length=0.9
    )


def test_writes_an_animated_gif(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    out = an.write_animation(
        synthetic_run.traj,
        tmp_path / "animation.gif",
        params=synthetic_run.meta["params"],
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
