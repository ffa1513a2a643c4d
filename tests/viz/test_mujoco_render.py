"""MuJoCo's own renderer, headless: a short MuJoCo run drawn to a GIF, or the fallback.

:func:`render_mujoco_animation` needs an OpenGL backend (EGL or OSMesa) that renders off
screen. Where one works the GIF is checked frame by frame (not blank, the path drawn);
where none does, the fallback is what is checked (None, nothing written, the reason given),
so the test never skips. ``MUJOCO_GL=disable`` checks the fallback on every machine.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from pathfollow.robot import unicycle_rpr
from pathfollow.robot.reduction import reduced_gravity
from pathfollow.sim.mujoco_plant import MujocoPlant
from pathfollow.sim.mujoco_settings import MujocoSettings
from pathfollow.viz import mujoco_render
from pathfollow.viz.mujoco_render import (
    mujoco_gl_backend,
    mujoco_gl_reason,
    render_mujoco_animation,
)

Q0 = np.array([0.0, 0.0, 0.5 * np.pi, 0.25 * np.pi, 1.0, 0.5 * np.pi])


@pytest.fixture(scope="module")
def short_run():
    """0.16 s of the reference robot: gravity compensated, the wheels driven (it turns)."""
    model = unicycle_rpr()
    plant = MujocoPlant(model, MujocoSettings(timestep=5e-4), record=False)
    tau = np.asarray(reduced_gravity(model, jnp.asarray(Q0))) + np.array([0.6, 0.3, 0, 0, 0])
    plant.reset(Q0, np.zeros(5))
    for _ in range(160):
        plant.step(tau, 1e-3)
    times, qpos = plant.qpos_history()
    # A desired path through the end effector's start, ahead of the robot (frame 0 shows it).
    ee = np.asarray(model.guidance_point(jnp.asarray(Q0)))
    s = np.linspace(0.0, 1.0, 50)[:, None]
    path = ee + s * np.array([0.0, 1.0, -0.3])
    return plant, times, qpos, path


def _frames(path) -> list[np.ndarray]:
    with Image.open(path) as gif:
        out = []
        for k in range(gif.n_frames):
            gif.seek(k)
            out.append(np.asarray(gif.convert("RGB"), dtype=float))
    return out


def test_mujoco_render_writes_a_gif_or_says_why_not(short_run, tmp_path):
    plant, times, qpos, path = short_run
    out = tmp_path / "run.gif"
    written = render_mujoco_animation(
        plant, times, qpos, out, fps=25, width=320, height=240, path_xyz=path, title="test"
    )
    backend = mujoco_gl_backend()
    if backend is None:
        # The fallback: nothing written, and each backend's failure said.
        assert written is None and not out.exists()
        reason = mujoco_gl_reason()
        assert "egl" in reason and "osmesa" in reason, reason
        assert not list(tmp_path.iterdir())
        return
    assert written == out and backend in mujoco_gl_reason()
    frames = _frames(out)
    # 0 ... 0.16 s at 25 fps: 0, 0.04, ..., 0.16.
    assert len(frames) == 5
    for f in frames:
        assert f.shape == (240, 320, 3)
        assert f.std() > 10.0  # not blank: floor, robot and text
    # The desired path is drawn (blue, tab:blue) and the robot moves between frames.
    blue = (np.abs(frames[0] - [31, 120, 180]).max(axis=2) < 40).sum()
    assert blue > 30, blue
    assert np.abs(frames[-1] - frames[0]).mean() > 0.05
    # Only the GIF is left behind (the temporary file was renamed).
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]


def test_mujoco_render_falls_back_when_rendering_is_off(short_run, tmp_path, monkeypatch):
    """MUJOCO_GL=disable: no backend, None returned, nothing written, on any machine."""
    plant, times, qpos, _ = short_run
    monkeypatch.setenv("MUJOCO_GL", "disable")
    mujoco_render._probe.cache_clear()
    try:
        assert mujoco_gl_backend() is None
        assert "MUJOCO_GL=disable" in mujoco_gl_reason()
        out = tmp_path / "none.gif"
        assert render_mujoco_animation(plant.build, times, qpos, out) is None
        assert not out.exists()
    finally:
        mujoco_render._probe.cache_clear()  # the next call probes the real machine again


def test_mujoco_render_checks_its_inputs(short_run, tmp_path):
    plant, times, qpos, _ = short_run
    with pytest.raises(ValueError, match=r"qpos \(K, 12\)"):
        render_mujoco_animation(plant, times, qpos[:, :5], tmp_path / "x.gif")
    with pytest.raises(ValueError, match="increasing"):
        render_mujoco_animation(plant, times[::-1], qpos, tmp_path / "x.gif")
